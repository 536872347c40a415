// libFuzzer target: Framer (+ TimestampUnwrapper) on arbitrary bytes, with invariant oracles.
//
// Input layout (see README.md): byte 0 selects the configuration and the mode, the rest is either
// the receiver stream itself (plain mode: one-shot vs. chunked feeding must agree) or a script of
// feed / expect_reply / cancel_reply / reset operations (scripted mode).
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "zstar/driver/frame.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/timestamp.hpp"
#include "zstar/sensors.hpp"

#include "fuzz_check.hpp"

namespace zstar::driver {
namespace {

using fuzz::check;

bool same(const BurstSample& a, const BurstSample& b) {
    return a.counts == b.counts && a.data_status == b.data_status;
}

bool same(const Frame& a, const Frame& b) {
    if (a.index() != b.index()) {
        return false;
    }
    if (const auto* x = std::get_if<BurstFrame>(&a)) {
        const auto& y = std::get<BurstFrame>(b);
        if (x->ticks != y.ticks || x->manage != y.manage || x->sensor != y.sensor ||
            x->mode16 != y.mode16 || x->sample_count != y.sample_count ||
            x->frame_status != y.frame_status) {
            return false;
        }
        for (std::size_t i = 0; i < x->samples.size(); ++i) {
            if (!same(x->samples[i], y.samples[i])) {
                return false;
            }
        }
        return true;
    }
    if (const auto* x = std::get_if<AsyncAnswer>(&a)) {
        const auto& y = std::get<AsyncAnswer>(b);
        return x->command == y.command && x->parsed == y.parsed && x->result == y.result &&
               x->sensor == y.sensor && x->data_size == y.data_size && x->data == y.data;
    }
    if (const auto* x = std::get_if<Reply>(&a)) {
        const auto& y = std::get<Reply>(b);
        return x->size == y.size && x->bytes == y.bytes;
    }
    return std::get<TextReply>(a).text == std::get<TextReply>(b).text;
}

bool same(const FramerStats& a, const FramerStats& b) {
    return a.bytes_in == b.bytes_in && a.bytes_discarded == b.bytes_discarded &&
           a.burst_frames == b.burst_frames && a.async_answers == b.async_answers &&
           a.async_unparsed == b.async_unparsed && a.replies == b.replies && a.texts == b.texts &&
           a.invalid_frames == b.invalid_frames && a.truncated_frames == b.truncated_frames &&
           a.resyncs == b.resyncs;
}

/// Wraps a Framer and checks, for every next(), that the frame is plausible and that the bytes it
/// consumed match its content; keeps one timestamp unwrapper per sensor.
class Checked {
public:
    explicit Checked(const FramerConfig& config)
        : config_(config)
        , framer_(config) {}

    void feed(std::span<const std::uint8_t> bytes) {
        framer_.feed(bytes);
        check(framer_.buffered() <= std::max<std::size_t>(config_.max_buffered_bytes, 68),
              "buffered() above the cap");
        check_accounting();
    }

    void drain() {
        // next() consumes at least one byte per pass or stops, so this is bounded by the input;
        // the extra bound turns a livelock into a reported crash instead of a timeout.
        for (std::size_t guard = 0; guard < 1'000'000; ++guard) {
            const std::uint64_t discarded = framer_.stats().bytes_discarded;
            const std::size_t buffered = framer_.buffered();
            auto frame = framer_.next();
            const std::uint64_t dropped = framer_.stats().bytes_discarded - discarded;
            check(framer_.buffered() <= buffered || frame.has_value(), "next() grew the buffer");
            const std::uint64_t consumed = buffered - framer_.buffered();
            check(consumed >= dropped, "discarded more than consumed");
            if (!frame) {
                check(consumed == dropped, "bytes vanished without a frame");
                check_accounting();
                return;
            }
            check_frame(*frame, consumed - dropped);
            frames_.push_back(std::move(*frame));
            check_accounting();
        }
        check(false, "next() did not stop");
    }

    Framer& framer() { return framer_; }
    const std::vector<Frame>& frames() const { return frames_; }

private:
    void check_accounting() const {
        const auto& s = framer_.stats();
        check(s.bytes_in == emitted_ + s.bytes_discarded + framer_.buffered(),
              "bytes_in != emitted + discarded + buffered");
        check(s.async_unparsed <= s.async_answers, "more unparsed than async answers");
    }

    void check_frame(const Frame& frame, std::uint64_t size) {
        if (const auto* burst = std::get_if<BurstFrame>(&frame)) {
            check(burst->sample_count == 1 || burst->sample_count == 2 || burst->sample_count == 4,
                  "sample count");
            check(burst->sensor <= 15 && burst->sensor == (burst->manage & 0x0F), "sensor index");
            check(burst->ticks < kTimestampModulo, "ticks above 24 bits");
            check(size == 12U + burst->sample_count * (burst->mode16 ? 14U : 8U), "burst length");
            if (config_.strict_manage_byte) {
                check(((burst->manage & 0x20) != 0) == burst->mode16, "strict: mode bit");
                check((1U << (burst->manage >> 6)) == burst->sample_count, "strict: rate bits");
            }
            if (!burst->mode16) {
                for (std::size_t i = 0; i < burst->sample_count; ++i) {
                    for (auto c : burst->samples[i].counts) {
                        check(c >= -128 && c <= 127, "8-bit count out of range");
                    }
                }
            }
            auto& clock = clocks_[burst->sensor];
            const auto step = clock.step(burst->ticks);
            if (step.kind == TimestampStep::Kind::Next || step.kind == TimestampStep::Kind::Gap) {
                check(step.device_ticks > last_ticks_[burst->sensor], "device time not increasing");
                check(step.frame_index > last_index_[burst->sensor], "frame index not increasing");
                check((step.kind == TimestampStep::Kind::Gap) == (step.lost_frames > 0),
                      "gap without lost frames");
            } else if (step.kind != TimestampStep::Kind::First) {
                check(step.device_ticks == last_ticks_[burst->sensor], "dropped step moved time");
            }
            last_ticks_[burst->sensor] = step.device_ticks;
            last_index_[burst->sensor] = step.frame_index;
        } else if (const auto* async = std::get_if<AsyncAnswer>(&frame)) {
            check(size >= 2 && size <= config_.max_async_bytes, "async length");
            if (async->parsed) {
                check(async->data_size <= 8 && size == 7U + 2U * async->data_size,
                      "parsed async length");
            }
        } else if (const auto* reply = std::get_if<Reply>(&frame)) {
            check(reply->size <= kMaxReplyBytes && size == reply->size, "reply length");
        } else {
            const auto& text = std::get<TextReply>(frame).text;
            check(size == text.size(), "text length");
            for (char c : text) {
                const auto u = static_cast<unsigned char>(c);
                check((u >= 0x20 && u <= 0x7E) || u == '\r' || u == '\n' || u == '\t',
                      "non-text byte in text");
            }
        }
        emitted_ += size;
    }

    FramerConfig config_;
    Framer framer_;
    std::vector<Frame> frames_;
    std::uint64_t emitted_ = 0;
    std::array<TimestampUnwrapper, kMaxSensors> clocks_{};
    std::array<std::uint64_t, kMaxSensors> last_ticks_{};
    std::array<std::uint64_t, kMaxSensors> last_index_{};
};

FramerConfig config_from(std::uint8_t flags, std::size_t size) {
    FramerConfig config;
    config.strict_manage_byte = (flags & 0x01U) == 0;
    const unsigned async = (flags >> 2U) & 0x0FU;
    config.max_async_bytes = async == 0 ? 32 : async * 5;
    // A small cap now and then exercises overflow; else large enough never to overflow.
    config.max_buffered_bytes = (flags & 0x40U) != 0 ? 100 : std::max<std::size_t>(size, 64);
    return config;
}

/// Plain mode: one-shot and chunked feeding must produce identical frames and stats.
void run_plain(std::span<const std::uint8_t> stream, const FramerConfig& config) {
    Checked whole(config);
    whole.feed(stream);
    whole.drain();

    Checked chunked(config);
    std::uint32_t rng = 0x9E3779B9U ^ static_cast<std::uint32_t>(stream.size());
    for (std::size_t pos = 0; pos < stream.size();) {
        rng = rng * 1664525U + 1013904223U;
        const std::size_t n = std::min<std::size_t>(1 + (rng >> 24U) % 70, stream.size() - pos);
        chunked.feed(stream.subspan(pos, n));
        chunked.drain();
        pos += n;
    }
    if (config.max_buffered_bytes >= stream.size()) {
        check(whole.frames().size() == chunked.frames().size(), "chunking changed frame count");
        for (std::size_t i = 0; i < whole.frames().size(); ++i) {
            check(same(whole.frames()[i], chunked.frames()[i]), "chunking changed a frame");
        }
        check(same(whole.framer().stats(), chunked.framer().stats()), "chunking changed stats");
        check(whole.framer().buffered() == chunked.framer().buffered(), "chunking: buffered");
    }
}

/// Scripted mode: each op byte picks feed / expect_reply / cancel_reply / reset.
void run_script(std::span<const std::uint8_t> script, const FramerConfig& config) {
    Checked checked(config);
    std::size_t pos = 0;
    auto take = [&](std::size_t n) {
        const std::size_t k = std::min(n, script.size() - pos);
        auto out = script.subspan(pos, k);
        pos += k;
        return out;
    };
    while (pos < script.size()) {
        const std::uint8_t op = script[pos++];
        switch (op & 0x07U) {
            case 5: {  // expect_reply: length, kind, lead
                const auto args = take(2);
                const std::size_t length = args.empty() ? 0 : args[0] % 24;
                const std::uint8_t lead = args.size() > 1 ? args[1] : 'n';
                const unsigned kind = op >> 3U;
                ReplySpec spec;
                if (kind % 4 == 0) {
                    spec = ReplySpec::with_lead(length, {lead, 'c'});
                } else if (kind % 4 == 1) {
                    spec = ReplySpec::data(length, lead);
                } else if (kind % 4 == 2) {
                    spec = ReplySpec::free_text(length * 4);
                } else {
                    spec.length = length;  // any first byte
                }
                checked.framer().expect_reply(spec);
                break;
            }
            case 6:
                checked.framer().cancel_reply();
                check(!checked.framer().reply_pending(), "cancel left a reply pending");
                break;
            case 7:
                if ((op >> 3U) == 0x1F) {
                    checked.framer().reset();
                    check(checked.framer().buffered() == 0, "reset left bytes");
                }
                break;
            default:
                checked.feed(take((op >> 3U) + 1U));
                break;
        }
        checked.drain();
    }
}

}  // namespace
}  // namespace zstar::driver

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar::driver;
    if (size == 0) {
        return 0;
    }
    const std::span<const std::uint8_t> rest(data + 1, size - 1);
    const FramerConfig config = config_from(data[0], rest.size());
    if ((data[0] & 0x02U) == 0) {
        run_plain(rest, config);
    } else {
        run_script(rest, config);
    }
    return 0;
}
