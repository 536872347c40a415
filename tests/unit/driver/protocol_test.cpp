// ReceiverProtocol: start-up sequence, retries, streaming, gaps, stale, polling (sans-I/O).
#include "zstar/driver/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/driver/error.hpp"

#include "frames.hpp"

namespace zstar::driver::protocol_test {
namespace {

using namespace std::chrono_literals;
using test::bytes;
using test::rest_frame;

struct Recorder final : ProtocolListener, SampleSink {
    std::vector<LinkState> states;
    std::vector<SensorInfo> sensors;
    std::vector<Sample> samples;
    std::vector<Gap> gaps;
    std::vector<AsyncAnswer> asyncs;
    void on_state(LinkState s, std::string_view) override { states.push_back(s); }
    void on_sensor(const SensorInfo& i) override { sensors.push_back(i); }
    void on_sample(const Sample& s) override { samples.push_back(s); }
    void on_gap(const Gap& g) override { gaps.push_back(g); }
    void on_async(const AsyncAnswer& a) override { asyncs.push_back(a); }
};

std::string str(const std::vector<std::uint8_t>& v) {
    return {v.begin(), v.end()};
}

class ProtocolTest : public ::testing::Test {
protected:
    void make(ReceiverConfig config = {}) {
        config_ = config;
        protocol_ = std::make_unique<ReceiverProtocol>(config, rec_, rec_);
    }
    std::string out() { return str(protocol_->take_output()); }
    void feed(std::string_view text) { protocol_->on_bytes(bytes(text), now_); }
    void feed(const std::vector<std::uint8_t>& b) { protocol_->on_bytes(b, now_); }
    void advance(std::chrono::milliseconds d) {
        now_ += d;
        protocol_->on_timer(now_);
    }
    /// Runs the start-up with `mask` connected and answers K with the default calibration.
    void start_up(std::uint16_t mask = 0x0001, bool mode16 = false) {
        protocol_->start(now_);
        ASSERT_EQ(out(), "x");
        advance(200ms);
        EXPECT_TRUE(protocol_->take_input_flush());
        ASSERT_EQ(out(), mode16 ? "r" : "R");
        feed(mode16 ? "z" : "N");
        ASSERT_EQ(out(), "C");
        feed("c");
        ASSERT_EQ(out(), "n");
        feed(std::vector<std::uint8_t>{
            0x00, static_cast<std::uint8_t>(mask >> 8), static_cast<std::uint8_t>(mask & 0xFF)});
        for (unsigned i = 0; i < 16; ++i) {
            if (((mask >> i) & 1U) == 0) {
                continue;
            }
            ASSERT_EQ(out(), std::string("N") + static_cast<char>(i));
            feed(std::string("n") + static_cast<char>(i));
            ASSERT_EQ(out(), "W");
            feed(std::vector<std::uint8_t>{0x02, 0x01, 0x00, 0x03, 0x00});
            ASSERT_EQ(out(), "K");
            if (mode16) {
                feed(bytes(std::string("X\x00\x00\x3F\x00Y\x00\x00\x3F\x00Z\x00\x00\x3F\x00", 15)));
            } else {
                feed(bytes(std::string("X\x00\x3FY\x00\x3FZ\x00\x3F", 9)));
            }
        }
        const std::string expect_x{
            'X', static_cast<char>(mask >> 8), static_cast<char>(mask & 0xFF)};
        ASSERT_EQ(out(), expect_x);
        feed(std::string{'x', static_cast<char>(mask >> 8), static_cast<char>(mask & 0xFF)});
    }

    ReceiverConfig config_;
    Recorder rec_;
    std::unique_ptr<ReceiverProtocol> protocol_;
    Clock::time_point now_{std::chrono::seconds(1000)};
};

TEST_F(ProtocolTest, StartUpSequenceIn8BitModeThenStreams) {
    make();
    start_up();
    ASSERT_EQ(rec_.sensors.size(), 1U);
    EXPECT_TRUE(rec_.sensors[0].calibration.from_device);
    EXPECT_TRUE(rec_.sensors[0].identified);
    EXPECT_EQ(rec_.sensors[0].identification[0], 0x02);
    feed(rest_frame(0x100000, 0, {1, -1, 63}, 0x01));
    ASSERT_EQ(rec_.samples.size(), 4U);
    EXPECT_EQ(protocol_->state(), LinkState::Streaming);
    const Sample& s = rec_.samples[0];
    EXPECT_EQ(s.counts[0], 1);
    EXPECT_EQ(s.counts[1], -1);
    EXPECT_DOUBLE_EQ(s.accel_g[2], 1.0);
    EXPECT_DOUBLE_EQ(s.accel_g[0], 1.0 / 63.0);
    EXPECT_EQ(s.buttons, 0x01);
    EXPECT_EQ(rec_.samples[3].seq, 3U);
    EXPECT_EQ(rec_.samples[0].device_time, 0ns);
    EXPECT_NEAR(static_cast<double>(rec_.samples[1].device_time.count()), 8.3333e6, 1e3);
    EXPECT_FALSE(protocol_->failed());
}

TEST_F(ProtocolTest, StartUpIn16BitModeAcceptsEitherReplyToR) {
    for (const char* reply : {"z", "Z"}) {
        ReceiverConfig config;
        config.mode16 = true;
        make(config);
        protocol_->start(now_);
        ASSERT_EQ(out(), "x");
        advance(200ms);
        ASSERT_EQ(out(), "r");
        feed(reply);
        EXPECT_EQ(out(), "C") << "reply " << reply;
    }
}

TEST_F(ProtocolTest, Decodes16BitFramesWithTheirCalibration) {
    ReceiverConfig config;
    config.mode16 = true;
    make(config);
    start_up(0x0001, true);
    feed(rest_frame(0x200000, 0, {-32, 16, 63}, 0, true));
    ASSERT_EQ(rec_.samples.size(), 4U);
    EXPECT_EQ(rec_.samples[0].counts[0], -32 * 256);
    EXPECT_DOUBLE_EQ(rec_.samples[0].accel_g[2], 1.0);
    EXPECT_DOUBLE_EQ(rec_.samples[0].accel_g[0], -32.0 / 63.0);
    EXPECT_EQ(protocol_->decoder_stats().layout_mismatches, 0U);
}

TEST_F(ProtocolTest, LayoutMismatchIsCountedAndStillScaledRight) {
    make();
    start_up();
    feed(rest_frame(0x200000, 0, {0, 0, 63}, 0, true));  // 16-bit layout in 8-bit mode
    ASSERT_EQ(rec_.samples.size(), 4U);
    EXPECT_DOUBLE_EQ(rec_.samples[0].accel_g[2], 1.0);
    EXPECT_EQ(protocol_->decoder_stats().layout_mismatches, 1U);
}

TEST_F(ProtocolTest, SixteenSensorsAreConfiguredAndStreamed) {
    make();
    start_up(0xFFFF);
    EXPECT_EQ(rec_.sensors.size(), 16U);
    std::string period;
    for (unsigned i = 0; i < 16; ++i) {
        period += rest_frame(0x100000, i, {static_cast<int>(i), 0, 63});
    }
    feed(period);
    ASSERT_EQ(rec_.samples.size(), 64U);
    for (unsigned i = 0; i < 16; ++i) {
        EXPECT_EQ(rec_.samples[i * 4].sensor, i);
        EXPECT_EQ(rec_.samples[i * 4].counts[0], static_cast<int>(i));
    }
}

TEST_F(ProtocolTest, SensorMaskSelectsASubset) {
    ReceiverConfig config;
    config.sensor_mask = 0x0004;
    make(config);
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    static_cast<void>(out());
    feed("N");
    static_cast<void>(out());
    feed("c");
    static_cast<void>(out());
    feed(std::vector<std::uint8_t>{0x00, 0x00, 0x07});
    EXPECT_EQ(out(), std::string("N\x02", 2));
    feed("n\x02");
    EXPECT_EQ(out(), "W");
    feed(std::vector<std::uint8_t>{1, 2, 3, 4, 5});
    EXPECT_EQ(out(), "K");
    feed(bytes(std::string("X\x00\x3FY\x00\x3FZ\x00\x3F", 9)));
    EXPECT_EQ(out(), std::string("X\x00\x04", 3));
    feed(std::string("x\x00\x07", 3));
    feed(rest_frame(0x100000, 0) + rest_frame(0x100000, 2));
    ASSERT_EQ(rec_.samples.size(), 4U);
    EXPECT_EQ(rec_.samples[0].sensor, 2);
    EXPECT_EQ(protocol_->stats().unexpected_sensor_frames, 1U);
}

TEST_F(ProtocolTest, RetriesThenFailsWithTimeout) {
    make();
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    EXPECT_EQ(out(), "R");
    advance(300ms);
    EXPECT_EQ(out(), "R");
    advance(300ms);
    EXPECT_EQ(out(), "R");
    EXPECT_FALSE(protocol_->failed());
    advance(300ms);
    EXPECT_TRUE(protocol_->failed());
    EXPECT_EQ(protocol_->failure(), make_error_code(Errc::Timeout));
    EXPECT_EQ(out(), "");
    EXPECT_EQ(protocol_->stats().retries, 2U);
    EXPECT_FALSE(protocol_->deadline().has_value());
}

TEST_F(ProtocolTest, GarbageBeforeAReplyIsSkipped) {
    make();
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    static_cast<void>(out());
    feed("\x01\x02garbage[0000");
    EXPECT_EQ(out(), "");
    feed("N");
    EXPECT_EQ(out(), "C");
}

TEST_F(ProtocolTest, BytesDuringTheDrainAreIgnored) {
    make();
    protocol_->start(now_);
    static_cast<void>(out());
    feed(rest_frame(0x100000) + "X");
    EXPECT_TRUE(rec_.samples.empty());
    advance(200ms);
    EXPECT_EQ(out(), "R");
}

TEST_F(ProtocolTest, NoSensorKeepsAskingWithoutFailing) {
    make();
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    static_cast<void>(out());
    feed("N");
    static_cast<void>(out());
    feed("c");
    EXPECT_EQ(out(), "n");
    feed(std::vector<std::uint8_t>{0, 0, 0});
    EXPECT_EQ(protocol_->state(), LinkState::NoSensors);
    advance(999ms);
    EXPECT_EQ(out(), "");
    advance(1ms);
    EXPECT_EQ(out(), "n");
    feed(std::vector<std::uint8_t>{0, 0, 1});
    EXPECT_EQ(out(), std::string("N\x00", 2));
    EXPECT_FALSE(protocol_->failed());
}

TEST_F(ProtocolTest, LostFramesBecomeGapsWithSampleCounts) {
    make();
    start_up();
    const std::uint32_t p = 8333;
    feed(rest_frame(0x100000));
    feed(rest_frame(0x100000 + p));
    feed(rest_frame(0x100000 + 5 * p));  // frames 2, 3, 4 lost
    ASSERT_EQ(rec_.gaps.size(), 1U);
    EXPECT_EQ(rec_.gaps[0].lost_frames, 3U);
    EXPECT_EQ(rec_.gaps[0].lost_samples, 12U);
    EXPECT_EQ(rec_.gaps[0].first_lost_seq, 8U);
    EXPECT_EQ(rec_.samples.back().seq, 23U);
    EXPECT_EQ(protocol_->decoder_stats().lost_samples, 12U);
}

TEST_F(ProtocolTest, GoesStaleAndRecoversOnTheNextFrame) {
    make();
    start_up();
    feed(rest_frame(0x100000));
    advance(99ms);
    EXPECT_EQ(protocol_->state(), LinkState::Streaming);
    advance(1ms);
    EXPECT_EQ(protocol_->state(), LinkState::Stale);
    feed(rest_frame(0x100000 + 8333 * 4));
    EXPECT_EQ(protocol_->state(), LinkState::Streaming);
    EXPECT_EQ(rec_.gaps.size(), 1U);
}

TEST_F(ProtocolTest, RearmsBurstWhileStaleAndKeepsAlive) {
    make();
    start_up();
    feed(rest_frame(0x100000));
    advance(100ms);
    EXPECT_EQ(protocol_->state(), LinkState::Stale);
    advance(2900ms);
    EXPECT_EQ(out(), std::string("X\x00\x01", 3));
    feed(std::string("x\x00\x01", 3));
    feed(rest_frame(0x100000 + 8333 * 90));
    EXPECT_EQ(protocol_->state(), LinkState::Streaming);
    // Keepalive `C` while streaming; its reply interleaves with frames.
    for (int i = 0; i < 160; ++i) {
        now_ += 33ms;
        feed(rest_frame(static_cast<std::uint32_t>(0x100000 + 8333 * (91 + i))));
        protocol_->on_timer(now_);
    }
    EXPECT_EQ(out(), "C");
    feed(rest_frame(0x100000 + 8333 * 300) + "c" + rest_frame(0x100000 + 8333 * 301));
    EXPECT_FALSE(protocol_->failed());
    EXPECT_EQ(protocol_->stats().bad_replies, 0U);
}

/// Raw 24-bit timestamp of radio period `index` after 0x100000.
std::uint32_t period_ticks(std::uint64_t index) {
    const auto ticks = 0x100000 + std::llround(static_cast<double>(index) * 8333.333333333333);
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(ticks) & 0xFFFFFFU);
}

/// A receiver that answers every command but sends no frame, for `duration`: the session's
/// timers run as they would (stale, `X` re-armed every 3 s, `C` every 5 s).
void silence(ReceiverProtocol& protocol,
             Clock::time_point& now,
             std::chrono::milliseconds duration) {
    for (auto left = duration; left > 0ms; left -= 250ms) {
        now += std::min<std::chrono::milliseconds>(left, 250ms);
        protocol.on_timer(now);
        const std::string sent = str(protocol.take_output());
        if (sent == std::string("X\x00\x01", 3)) {
            protocol.on_bytes(bytes(std::string("x\x00\x01", 3)), now);
        } else if (sent == "C") {
            protocol.on_bytes(bytes("c"), now);
        } else {
            ASSERT_EQ(sent, "");
        }
        ASSERT_FALSE(protocol.failed());
    }
}

TEST_F(ProtocolTest, ASilenceLongerThanHalfATimerWrapIsAGapOfItsTrueSize) {
    // 40 s without a frame: the 24-bit clock moved on by more than half a wrap (33.55 s), so
    // the device clock alone would take the next frame for a step back and drop it.
    make();
    start_up();
    feed(rest_frame(period_ticks(0)));
    feed(rest_frame(period_ticks(1)));
    silence(*protocol_, now_, 40s);
    EXPECT_EQ(protocol_->state(), LinkState::Stale);
    feed(rest_frame(period_ticks(1201)));
    feed(rest_frame(period_ticks(1202)));
    EXPECT_EQ(protocol_->state(), LinkState::Streaming);
    ASSERT_EQ(rec_.gaps.size(), 1U) << "the silence was not reported";
    EXPECT_EQ(rec_.gaps[0].lost_frames, 1199U);
    EXPECT_EQ(rec_.gaps[0].lost_samples, 1199U * 4);
    EXPECT_EQ(rec_.gaps[0].first_lost_seq, 8U);
    ASSERT_EQ(rec_.samples.size(), 16U);
    EXPECT_EQ(rec_.samples[8].seq, 1201U * 4);
    EXPECT_NEAR(static_cast<double>(rec_.samples[8].device_time.count()) * 1e-9, 1201 / 30.0, 1e-3);
    EXPECT_EQ(protocol_->decoder_stats().backwards_frames, 0U);
}

TEST_F(ProtocolTest, ASilenceLongerThanATimerWrapIsAGapOfItsTrueSize) {
    // 70 s: more than a whole wrap (67.1 s); the raw clock shows only the 2.9 s beyond it.
    make();
    start_up();
    feed(rest_frame(period_ticks(0)));
    silence(*protocol_, now_, 70s);
    feed(rest_frame(period_ticks(2100)));
    ASSERT_EQ(rec_.gaps.size(), 1U);
    EXPECT_EQ(rec_.gaps[0].lost_frames, 2099U);
    EXPECT_EQ(rec_.samples.back().seq, 2100U * 4 + 3);
}

TEST_F(ProtocolTest, FramesReadLateAfterAHostPauseAreNotAGap) {
    // The host did not run for 40 s (stopped, suspended) but the frames waited in the buffers:
    // they follow on from the last one, and the device clock says so.
    make();
    start_up();
    feed(rest_frame(period_ticks(0)));
    now_ += 40s;
    feed(rest_frame(period_ticks(1)) + rest_frame(period_ticks(2)));
    EXPECT_TRUE(rec_.gaps.empty());
    ASSERT_EQ(rec_.samples.size(), 12U);
    EXPECT_EQ(rec_.samples.back().seq, 11U);
}

TEST_F(ProtocolTest, AStepBackIsStillDroppedAfterALongSilence) {
    make();
    start_up();
    feed(rest_frame(period_ticks(10)));
    silence(*protocol_, now_, 20s);
    feed(rest_frame(period_ticks(9)));  // an old frame again, 20 s later
    EXPECT_EQ(protocol_->decoder_stats().backwards_frames, 1U);
    EXPECT_EQ(rec_.samples.size(), 4U);
}

TEST_F(ProtocolTest, FallsBackToPollingWhenBurstsNeverCome) {
    make();
    start_up();
    advance(1000ms);
    EXPECT_EQ(out(), std::string("X\x00\x01", 3));
    feed(std::string("x\x00\x01", 3));
    advance(1000ms);
    EXPECT_EQ(protocol_->state(), LinkState::Polling);
    EXPECT_EQ(out(), std::string("N\x00", 2));
    feed(std::string("n\x00", 2));
    EXPECT_EQ(out(), "v");
    const std::string v{
        'x', 0x01, 0x00, 'y', 0x00, 0x00, 'z', 0x3F, 0x00, 's', 0x01, 't', 0, 0, 'b', 0, 0};
    feed(v);
    ASSERT_EQ(rec_.samples.size(), 1U);
    EXPECT_TRUE(rec_.samples[0].polled);
    EXPECT_DOUBLE_EQ(rec_.samples[0].accel_g[2], 1.0);
    EXPECT_DOUBLE_EQ(rec_.samples[0].accel_g[0], 1.0 / 63.0);
    EXPECT_EQ(rec_.samples[0].buttons, 1);
    advance(8ms);
    EXPECT_EQ(out(), "v");  // one sensor: no refocus
}

TEST_F(ProtocolTest, ButtonBitMapIsConfigurable) {
    ReceiverConfig config;
    config.button_bits = {2, 1, 0};
    make(config);
    start_up();
    feed(rest_frame(0x100000, 0, {0, 0, 63}, 0x04));
    ASSERT_FALSE(rec_.samples.empty());
    EXPECT_EQ(rec_.samples[0].buttons, 0x01);
}

TEST_F(ProtocolTest, AsciiIndexEncodingForFocus) {
    ReceiverConfig config;
    config.index_encoding = IndexEncoding::Ascii;
    make(config);
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    static_cast<void>(out());
    feed("N");
    static_cast<void>(out());
    feed("c");
    static_cast<void>(out());
    feed(std::vector<std::uint8_t>{0x00, 0x08, 0x00});
    EXPECT_EQ(out(), "NB");
}

TEST_F(ProtocolTest, AsyncAnswersReachTheListener) {
    make();
    start_up();
    feed("{g0000}" + rest_frame(0x100000));
    ASSERT_EQ(rec_.asyncs.size(), 1U);
    EXPECT_EQ(rec_.asyncs[0].command, 'g');
    EXPECT_EQ(rec_.samples.size(), 4U);
}

TEST_F(ProtocolTest, DegenerateCalibrationFallsBackToDefault) {
    make();
    protocol_->start(now_);
    static_cast<void>(out());
    advance(200ms);
    static_cast<void>(out());
    feed("N");
    static_cast<void>(out());
    feed("c");
    static_cast<void>(out());
    feed(std::vector<std::uint8_t>{0, 0, 1});
    static_cast<void>(out());
    feed(std::string("n\x00", 2));
    static_cast<void>(out());
    feed(std::vector<std::uint8_t>{1, 2, 3, 4, 5});
    static_cast<void>(out());
    feed(bytes(std::string("X\x10\x10Y\x00\x3FZ\x00\x3F", 9)));
    ASSERT_EQ(rec_.sensors.size(), 1U);
    EXPECT_FALSE(rec_.sensors[0].calibration.from_device);
    EXPECT_EQ(rec_.sensors[0].calibration.one_g[0], 63);
    EXPECT_EQ(protocol_->stats().bad_replies, 1U);
}

TEST_F(ProtocolTest, NeverSendsForbiddenCommandsWhateverItReceives) {
    // Drive the session with pseudo-random device bytes and timer ticks; every command letter
    // written must be one of the allowed ones.
    make();
    std::uint64_t x = 12345;
    auto rnd = [&x] {
        x ^= x << 13U;
        x ^= x >> 7U;
        x ^= x << 17U;
        return x;
    };
    static constexpr char kAlphabet[] = "NcnxXzW[]{}0123456789ABCDEF\x00\x01\xFF";
    std::string written;
    for (int round = 0; round < 200; ++round) {
        protocol_->start(now_);
        for (int i = 0; i < 50 && !protocol_->failed(); ++i) {
            std::vector<std::uint8_t> junk(rnd() % 40);
            for (auto& b : junk) {
                b = static_cast<std::uint8_t>(kAlphabet[rnd() % (sizeof kAlphabet - 1)]);
            }
            feed(junk);
            advance(std::chrono::milliseconds(rnd() % 400));
            written += out();
        }
    }
    const std::string allowed = "xRrCnNWKXv";
    std::size_t i = 0;
    while (i < written.size()) {
        const char c = written[i];
        ASSERT_NE(allowed.find(c), std::string::npos) << "command byte " << static_cast<int>(c);
        ASSERT_FALSE(is_forbidden_command(static_cast<std::uint8_t>(c)));
        i += c == 'N' ? 2 : c == 'X' ? 3 : 1;
    }
}

}  // namespace
}  // namespace zstar::driver::protocol_test
