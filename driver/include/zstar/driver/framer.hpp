// Sans-I/O frame parser for the byte stream the ZSTAR3 receiver sends.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "zstar/driver/frame.hpp"

namespace zstar::driver {

struct FramerConfig {
    /// Reject burst frames whose manage byte contradicts the layout found from the length
    /// (16-bit bit 5, rate bits 7-6 vs sample count). Off: trust the length alone.
    bool strict_manage_byte = true;
    /// Byte order of 16-bit samples in burst frames (undocumented; the manual's example reads
    /// most significant byte first).
    bool sample_msb_first = true;
    /// Longest `{...}` answer skipped as one unit (delimiters included).
    std::size_t max_async_bytes = 32;
    /// Bytes kept while waiting for a frame to complete; older bytes are discarded (counted).
    std::size_t max_buffered_bytes = 64 * 1024;
};

/// Whether a burst frame's manage byte agrees with the layout its length gives: bit 5 set for
/// 16-bit samples, bits 7-6 the rate code (00: 1 sample per frame, 01: 2, 10: 4; 11 is not
/// defined). What FramerConfig::strict_manage_byte checks, for code that judges frames itself.
[[nodiscard]] bool manage_byte_matches(std::uint8_t manage, bool mode16, unsigned samples) noexcept;

/// Counters; every byte fed ends up in exactly one frame or in bytes_discarded.
struct FramerStats {
    std::uint64_t bytes_in = 0;
    std::uint64_t bytes_discarded = 0;  ///< garbage, truncated or invalid frames
    std::uint64_t burst_frames = 0;
    std::uint64_t async_answers = 0;
    std::uint64_t async_unparsed = 0;  ///< `{...}` consumed whole but not in the inferred layout
    std::uint64_t replies = 0;
    std::uint64_t texts = 0;
    std::uint64_t invalid_frames = 0;  ///< `[` ... `]` with a bad length, alphabet or manage byte
    std::uint64_t truncated_frames =
        0;                      ///< a frame start interrupted by a new `[`/`{` or by garbage
    std::uint64_t resyncs = 0;  ///< times the parser skipped bytes to find a frame start
};

/// Splits receiver bytes into frames. No clock, no I/O, no logging, no exceptions after
/// construction. Every loop is bounded by the bytes fed; the parser never reads past its buffer.
///
/// Usage: feed() what was read, then call next() until it returns nullopt. While a synchronous
/// command is outstanding, announce its reply with expect_reply(); bytes that cannot start the
/// reply are parsed as burst/async frames or discarded.
class Framer {
public:
    explicit Framer(FramerConfig config = {});

    /// Appends bytes to the internal buffer (copied). Never fails; overflow discards oldest bytes.
    void feed(std::span<const std::byte> bytes);
    void feed(std::span<const std::uint8_t> bytes);

    /// The next complete frame, or nullopt when more bytes are needed.
    [[nodiscard]] std::optional<Frame> next() noexcept;

    /// Announces the reply to the command just sent; replaces any previous expectation.
    void expect_reply(const ReplySpec& spec) noexcept;
    /// Drops the expectation (the command timed out). A partially received text reply is
    /// returned by the next call to next() if any text was collected.
    void cancel_reply() noexcept;
    [[nodiscard]] bool reply_pending() const noexcept { return expected_.has_value(); }

    /// Forgets buffered bytes (counted as discarded) and any expectation; stats are kept.
    void reset() noexcept;

    [[nodiscard]] const FramerStats& stats() const noexcept { return stats_; }
    [[nodiscard]] std::size_t buffered() const noexcept { return buffer_.size() - head_; }

private:
    FramerConfig config_;
    FramerStats stats_;
    std::vector<std::uint8_t> buffer_;
    std::size_t head_ = 0;  ///< first unconsumed byte in buffer_
    std::optional<ReplySpec> expected_;

    // Parser state kept between calls so that a frame arriving in pieces is scanned only once.
    enum class Step : std::uint8_t { Emitted, NeedMore, Consumed };
    std::size_t scan_ = 0;      ///< bytes after head_ already checked for the frame at head_
    bool scan_lower_ = false;   ///< lower-case hex seen in the burst frame being scanned
    std::size_t text_len_ = 0;  ///< bytes at head_ already accepted as text reply
    bool flush_text_ = false;   ///< an abandoned partial text reply waits to be returned
    bool skipping_ = false;     ///< inside one run of discarded bytes (one resync)

    Step parse_frame(std::optional<Frame>& out) noexcept;
    Step scan_burst(std::optional<Frame>& out) noexcept;
    Step scan_async(std::optional<Frame>& out) noexcept;
    Step step_reply(std::optional<Frame>& out) noexcept;
    Step step_text(std::optional<Frame>& out) noexcept;
    void emit_text(std::optional<Frame>& out);
    void advance(std::size_t count) noexcept;
    void discard(std::size_t count) noexcept;
    void truncate(std::size_t count) noexcept;
};

}  // namespace zstar::driver
