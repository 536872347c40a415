// What the ZSTAR3 receiver sends, decoded: burst frames, async answers, sync replies and text.
#pragma once

#include <array>
#include <bitset>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <variant>

namespace zstar::driver {

/// Samples per burst frame at 120 Hz, the most the protocol carries.
inline constexpr std::size_t kMaxSamplesPerFrame = 4;
/// The receiver timestamp is 24 bits wide; it wraps every 2^24 ticks.
inline constexpr std::uint32_t kTimestampModulo = 1U << 24;
/// One receiver timestamp tick is 4 microseconds.
inline constexpr std::int64_t kTickNanoseconds = 4000;
/// Radio period (30 Hz) in ticks: one burst frame per sensor per period (33.333 ms / 4 us).
inline constexpr double kRadioPeriodTicks = 8333.333333333333;
/// Longest synchronous reply (`v`, 17 bytes).
inline constexpr std::size_t kMaxReplyBytes = 17;

/// One accelerometer sample inside a burst frame, in raw counts.
/// 8-bit mode: the signed byte. 16-bit mode: the signed MSB-first word (left-justified by default:
/// the 8-bit reading sits in the high byte).
struct BurstSample {
    std::array<std::int16_t, 3> counts{};
    std::uint8_t data_status = 0;  ///< per-sample `dd` byte, meaning undocumented
};

/// A `[`...`]` burst frame (docs/receiver-protocol.md section 5).
struct BurstFrame {
    std::uint32_t ticks = 0;        ///< 24-bit receive time, 4 us per tick (not unwrapped)
    std::uint8_t manage = 0;        ///< raw manage byte `mm`
    std::uint8_t sensor = 0;        ///< sensor index, low nibble of `mm`
    bool mode16 = false;            ///< layout, derived from the frame length
    std::uint8_t sample_count = 0;  ///< 1, 2 or 4, derived from the frame length
    std::array<BurstSample, kMaxSamplesPerFrame> samples{};
    std::uint8_t frame_status = 0;  ///< `ss`: g-range, buttons and events of the last sample
};

/// A `{`...`}` extended asynchronous answer (section 6). `parsed` is false when the body did not
/// follow the inferred `{ cmd RR II [DD...] }` layout; the frame was still consumed whole.
struct AsyncAnswer {
    char command = 0;
    bool parsed = false;
    std::uint8_t result = 0;
    std::uint8_t sensor = 0;
    std::uint8_t data_size = 0;
    std::array<std::uint8_t, 8> data{};
};

/// A synchronous reply of the length announced with Framer::expect_reply().
struct Reply {
    std::array<std::uint8_t, kMaxReplyBytes> bytes{};
    std::uint8_t size = 0;
};

/// Free text (from `I`), collected while a text reply is expected.
struct TextReply {
    std::string text;
};

using Frame = std::variant<BurstFrame, AsyncAnswer, Reply, TextReply>;

/// What the framer should accept as the reply to the one outstanding command.
struct ReplySpec {
    std::size_t length = 0;        ///< exact byte count; for text: the most bytes to collect
    std::bitset<256> first_bytes;  ///< allowed first byte values; none set = any byte
    bool text = false;             ///< free text ending at LF (or `length` bytes)

    /// A reply of `length` bytes that starts with one of `leads`.
    static ReplySpec with_lead(std::size_t length, std::initializer_list<std::uint8_t> leads) {
        ReplySpec spec;
        spec.length = length;
        for (auto lead : leads) {
            spec.first_bytes.set(lead);
        }
        return spec;
    }
    /// A reply of `length` bytes whose first byte is data (any value up to `max_first`).
    static ReplySpec data(std::size_t length, std::uint8_t max_first = 0xFF) {
        ReplySpec spec;
        spec.length = length;
        for (unsigned v = 0; v <= max_first; ++v) {
            spec.first_bytes.set(v);
        }
        return spec;
    }
    static ReplySpec free_text(std::size_t max_bytes) {
        ReplySpec spec;
        spec.length = max_bytes;
        spec.text = true;
        return spec;
    }
};

}  // namespace zstar::driver
