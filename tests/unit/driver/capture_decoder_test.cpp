// CaptureDecoder against the live session: a capture recorded around ReceiverProtocol decodes to
// the same samples and gaps, long radio silences included (the records' host times give the same
// hint as live), and commands cut across host writes are still recognised.
#include "zstar/driver/capture_decoder.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/driver/protocol.hpp"

#include "frames.hpp"
#include "test_util.hpp"

namespace zstar::driver {
namespace {

using namespace std::chrono_literals;

/// Host time of one 30 Hz radio period.
constexpr std::chrono::nanoseconds kPeriod{33'333'333};

struct Events final : ProtocolListener, SampleSink {
    std::vector<Sample> samples;
    std::vector<Gap> gaps;
    void on_state(LinkState, std::string_view) override {}
    void on_sensor(const SensorInfo&) override {}
    void on_sample(const Sample& s) override { samples.push_back(s); }
    void on_gap(const Gap& g) override { gaps.push_back(g); }
};

/// Raw 24-bit timestamp of radio period `index` after 0x100000.
std::uint32_t period_ticks(std::uint64_t index) {
    const auto ticks = 0x100000 + std::llround(static_cast<double>(index) * 8333.333333333333);
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(ticks) & 0xFFFFFFU);
}

/// The live session on a scripted stick, recorded the way Receiver records: every read and
/// every write a record at the host time it happened. Timers fire at the protocol's deadline.
class RecordedSession {
public:
    RecordedSession()
        : protocol_(config_, live, live) {
        protocol_.start(now_);
        pump();
        run_for(300ms);  // drain, handshake, configuration, `X`
    }
    RecordedSession(const RecordedSession&) = delete;
    RecordedSession& operator=(const RecordedSession&) = delete;

    /// 30 frames, a radio silence of `silence` (the host keeps running), then 30 frames again.
    void stream_with_silence(std::chrono::seconds silence) {
        frames(0, 29);
        const auto missing = static_cast<std::uint64_t>(silence.count() * 30);
        run_for(kPeriod * static_cast<std::int64_t>(missing + 1));
        frames(30 + missing, 59 + missing);
    }

    /// Runs the host for `duration`: timers fire as they would, nothing arrives but replies.
    void run_for(std::chrono::nanoseconds duration) {
        const Clock::time_point until = now_ + duration;
        for (int guard = 0; guard < 1'000'000; ++guard) {
            const auto next = protocol_.deadline();
            if (!next || *next > until) {
                now_ = until;
                return;
            }
            now_ = std::max(now_, *next);
            protocol_.on_timer(now_);
            pump();
        }
        ADD_FAILURE() << "the protocol's deadline does not advance";
    }
    /// The host does not run for `duration` (stopped, suspended): no timer, no record.
    void pause(std::chrono::nanoseconds duration) { now_ += duration; }
    /// Frames `first` .. `last` arrive one radio period apart, the first one now.
    void frames(std::uint64_t first, std::uint64_t last) {
        for (std::uint64_t i = first; i <= last; ++i) {
            if (i != first) {
                run_for(kPeriod);
            }
            const std::string f = test::rest_frame(period_ticks(i));
            receive(test::bytes(f));
            pump();
        }
    }

    Events live;
    Capture capture;

private:
    void record(Direction direction, const std::vector<std::uint8_t>& bytes) {
        CaptureRecord r;
        r.direction = direction;
        r.time = std::chrono::duration_cast<std::chrono::nanoseconds>(now_ - start_);
        std::transform(bytes.begin(), bytes.end(), std::back_inserter(r.bytes), [](auto b) {
            return static_cast<std::byte>(b);
        });
        capture.records.push_back(std::move(r));
    }
    void receive(const std::vector<std::uint8_t>& bytes) {
        record(Direction::FromDevice, bytes);
        protocol_.on_bytes(bytes, now_);
    }
    void pump() {
        for (;;) {
            const std::vector<std::uint8_t> out = protocol_.take_output();
            static_cast<void>(protocol_.take_input_flush());
            if (out.empty()) {
                return;
            }
            record(Direction::ToDevice, out);
            const std::vector<std::uint8_t> answer = test::mini_stick(out);
            if (answer.empty()) {
                return;
            }
            receive(answer);
        }
    }

    ReceiverConfig config_;
    Clock::time_point start_{std::chrono::seconds(1000)};
    Clock::time_point now_{start_};
    ReceiverProtocol protocol_;
};

Events decode(const Capture& capture) {
    Events events;
    CaptureDecoder decoder{ReceiverConfig{}};
    decoder.decode(capture, events);
    return events;
}

/// The capture's bytes without their times, as the decoder had them before it read host time.
Events decode_untimed(const Capture& capture) {
    Events events;
    CaptureDecoder decoder{ReceiverConfig{}};
    for (const auto& r : capture.records) {
        const std::span<const std::uint8_t> b(reinterpret_cast<const std::uint8_t*>(r.bytes.data()),
                                              r.bytes.size());
        if (r.direction == Direction::ToDevice) {
            decoder.on_host_bytes(b);
        } else {
            decoder.on_device_bytes(b, events);
        }
    }
    return events;
}

void expect_same(const Events& got, const Events& want) {
    ASSERT_EQ(got.gaps.size(), want.gaps.size());
    for (std::size_t i = 0; i < got.gaps.size(); ++i) {
        EXPECT_EQ(got.gaps[i].sensor, want.gaps[i].sensor) << i;
        EXPECT_EQ(got.gaps[i].lost_frames, want.gaps[i].lost_frames) << i;
        EXPECT_EQ(got.gaps[i].lost_samples, want.gaps[i].lost_samples) << i;
        EXPECT_EQ(got.gaps[i].first_lost_seq, want.gaps[i].first_lost_seq) << i;
        EXPECT_EQ(got.gaps[i].from, want.gaps[i].from) << i;
        EXPECT_EQ(got.gaps[i].to, want.gaps[i].to) << i;
    }
    ASSERT_EQ(got.samples.size(), want.samples.size());
    for (std::size_t i = 0; i < got.samples.size(); ++i) {
        ASSERT_EQ(got.samples[i].seq, want.samples[i].seq) << i;
        ASSERT_EQ(got.samples[i].epoch, want.samples[i].epoch) << i;
        ASSERT_EQ(got.samples[i].device_time, want.samples[i].device_time) << i;
        ASSERT_EQ(got.samples[i].counts, want.samples[i].counts) << i;
    }
}

TEST(CaptureDecoderTest, AWatchedSilenceLongerThanHalfATimerWrapCountsAsLive) {
    // 40 s: more than half the 24-bit wrap (33.5 s), so the device clock alone takes the next
    // frame for a step back; the live session measures the silence with host time.
    RecordedSession s;
    s.stream_with_silence(40s);
    ASSERT_EQ(s.live.gaps.size(), 1U);
    EXPECT_EQ(s.live.gaps[0].lost_frames, 40U * 30);  // 40 s of 30 Hz radio periods
    EXPECT_EQ(s.live.gaps[0].lost_samples, 40U * 30 * 4);
    const Events offline = decode(s.capture);
    expect_same(offline, s.live);
    ASSERT_FALSE(offline.samples.empty());
    EXPECT_EQ(offline.samples.back().seq, s.live.samples.back().seq);
    EXPECT_EQ(offline.samples.size(), 60U * 4);
    // Without the records' times the resume frames would be dropped as steps back.
    EXPECT_TRUE(decode_untimed(s.capture).gaps.empty());
}

TEST(CaptureDecoderTest, AWatchedSilenceLongerThanATimerWrapCountsAsLive) {
    // 70 s: more than a whole wrap (67.1 s); the device clock shows only what is beyond it.
    RecordedSession s;
    s.stream_with_silence(70s);
    ASSERT_EQ(s.live.gaps.size(), 1U);
    EXPECT_EQ(s.live.gaps[0].lost_frames, 70U * 30);
    expect_same(decode(s.capture), s.live);
}

TEST(CaptureDecoderTest, SilencesShorterThanTheWrapDecodeAsWithoutHostTime) {
    // Below a quarter wrap (16.8 s) the hint is not used; up to half a wrap it agrees with the
    // device clock. Either way the times change nothing.
    for (const auto silence : {2s, 10s, 25s}) {
        SCOPED_TRACE(silence.count());
        RecordedSession s;
        s.stream_with_silence(silence);
        ASSERT_EQ(s.live.gaps.size(), 1U);
        EXPECT_EQ(s.live.gaps[0].lost_frames, static_cast<std::uint32_t>(silence.count() * 30));
        const Events offline = decode(s.capture);
        expect_same(offline, s.live);
        expect_same(decode_untimed(s.capture), offline);
    }
}

TEST(CaptureDecoderTest, NoHostTimeWhenTheHostWasAway) {
    // The host did not run for 40 s, and the frames had waited in the buffers: no gap, live or
    // offline, because a pause without records says nothing about radio time.
    RecordedSession late;
    late.frames(0, 29);
    late.pause(40s);
    late.frames(30, 59);
    EXPECT_TRUE(late.live.gaps.empty());
    expect_same(decode(late.capture), late.live);

    // The same pause over a real 40 s radio silence: like the device clock alone, both drop
    // the frames that follow it as steps back (nothing tells them apart from old frames).
    RecordedSession away;
    away.frames(0, 29);
    away.pause(40s + kPeriod);
    away.frames(30 + 1200, 59 + 1200);
    const Events offline = decode(away.capture);
    expect_same(offline, away.live);
    expect_same(decode_untimed(away.capture), offline);
}

TEST(CaptureDecoderTest, ARawFileIsDecodedFromTheDeviceClockAlone) {
    RecordedSession s;
    s.stream_with_silence(40s);
    Capture raw;
    raw.raw = true;
    raw.records.push_back(CaptureRecord{Direction::FromDevice, 0ns, s.capture.device_bytes()});
    CaptureDecoder decoder{ReceiverConfig{}};
    Events events;
    decoder.decode(raw, events);
    EXPECT_TRUE(events.gaps.empty());
    EXPECT_EQ(decoder.decoder_stats().backwards_frames, 30U);
}

std::vector<std::byte> to_bytes(std::string_view s) {
    std::vector<std::byte> out;
    for (const char c : s) {
        out.push_back(static_cast<std::byte>(static_cast<unsigned char>(c)));
    }
    return out;
}

/// A sample as a line, for comparing two decodings.
std::string describe(const Sample& x) {
    return std::to_string(x.sensor) + " " + std::to_string(x.epoch) + " " + std::to_string(x.seq) +
           " " + std::to_string(x.device_time.count()) + " " + std::to_string(x.counts[0]) + " " +
           std::to_string(x.counts[1]) + " " + std::to_string(x.counts[2]) + " " +
           std::to_string(x.buttons) + " " + std::to_string(x.frame_status);
}

TEST(CaptureDecoderTest, ARawFileStreamedDecodesAsTheLoadedFile) {
    // Over 64 KiB (several reads), not a multiple of 4 KiB, with garbage and a lost frame.
    std::string raw;
    for (std::uint64_t i = 0; i < 5000; ++i) {
        if (i == 1234) {
            continue;  // lost
        }
        if (i % 1100 == 5) {
            raw += "garbage";
        }
        raw += test::rest_frame(period_ticks(i), 0, {1, -2, 63});
    }
    raw += "cut";
    ASSERT_GT(raw.size(), std::size_t{3 * 64 * 1024});
    const test::TempDir dir;
    const std::string path = dir.file("hour.raw");
    std::ofstream(path, std::ios::binary)
        .write(raw.data(), static_cast<std::streamsize>(raw.size()));

    CaptureDecoder loaded{ReceiverConfig{}};
    Events whole;
    loaded.decode(Capture::load(path), whole);
    CaptureDecoder streamed{ReceiverConfig{}};
    Events pieces;
    ASSERT_TRUE(streamed.decode_raw_file(path, pieces));

    ASSERT_EQ(pieces.samples.size(), whole.samples.size());
    ASSERT_GT(whole.samples.size(), 11'000U);
    for (std::size_t i = 0; i < whole.samples.size(); ++i) {
        ASSERT_EQ(describe(pieces.samples[i]), describe(whole.samples[i])) << "sample " << i;
    }
    ASSERT_EQ(pieces.gaps.size(), whole.gaps.size());
    EXPECT_EQ(whole.gaps.size(), 1U);
    EXPECT_EQ(streamed.framer_stats().bytes_discarded, loaded.framer_stats().bytes_discarded);
    EXPECT_EQ(streamed.decoder_stats().frames, loaded.decoder_stats().frames);
}

TEST(CaptureDecoderTest, OnlyARegularRawFileIsStreamed) {
    const test::TempDir dir;
    const std::string capture = dir.file("rec.cap");
    std::ofstream(capture, std::ios::binary) << "ZSTARCAP" << test::rest_frame(period_ticks(0));
    const std::string empty = dir.file("empty.raw");
    std::ofstream(empty, std::ios::binary).flush();
    Events events;
    CaptureDecoder decoder{ReceiverConfig{}};
    EXPECT_FALSE(decoder.decode_raw_file(capture, events));  // the magic: Capture::load's
    EXPECT_FALSE(decoder.decode_raw_file(dir.path().string(), events));  // a directory
    EXPECT_FALSE(decoder.decode_raw_file(dir.file("missing"), events));
    EXPECT_TRUE(events.samples.empty());
    EXPECT_TRUE(decoder.decode_raw_file(empty, events));  // an empty raw capture, as load says
    EXPECT_TRUE(events.samples.empty());
}

TEST(CaptureDecoderTest, ACommandCutAcrossHostWritesIsStillRecognised) {
    // `N 01` arrives in two writes: the calibration that `K` reads then belongs to sensor 1.
    Capture capture;
    const auto host = [&](std::string_view b) {
        capture.records.push_back({Direction::ToDevice, 0ns, to_bytes(b)});
    };
    const auto device = [&](std::string_view b) {
        capture.records.push_back({Direction::FromDevice, 0ns, to_bytes(b)});
    };
    host("R");
    device("N");
    host("N");
    host(std::string_view("\x01", 1));
    device(std::string_view("n\x01", 2));
    host("K");
    device(std::string_view("X\x10\x4FY\x10\x4FZ\x10\x4F", 9));  // 0 g = 16, 1 g = 79
    host(std::string_view("X\x00\x02", 3));
    device(std::string_view("x\x00\x02", 3));
    device(test::rest_frame(0x100000, 1, {16, 16, 79}));
    const Events events = decode(capture);
    ASSERT_EQ(events.samples.size(), 4U);
    EXPECT_EQ(events.samples[0].sensor, 1U);
    EXPECT_DOUBLE_EQ(events.samples[0].accel_g[0], 0.0);
    EXPECT_DOUBLE_EQ(events.samples[0].accel_g[2], 1.0);
}

}  // namespace
}  // namespace zstar::driver
