// Receiver over a ScriptedByteStream: deterministic chunking, disconnects, back-off, recording.
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "zstar/driver/error.hpp"
#include "zstar/driver/receiver.hpp"

#include "asio_util.hpp"
#include "frames.hpp"
#include "scripted_byte_stream.hpp"
#include "test_util.hpp"

namespace zstar::driver {
namespace {

using namespace std::chrono_literals;
using test::ScriptedByteStream;

struct Counter final : ReceiverListener, SampleSink {
    std::size_t samples = 0;
    std::size_t connects = 0;
    std::size_t disconnects = 0;
    std::vector<LinkState> states;
    void on_state(LinkState s, std::string_view) override { states.push_back(s); }
    void on_sensor(const SensorInfo&) override {}
    void on_sample(const Sample&) override { ++samples; }
    void on_gap(const Gap&) override {}
    void on_connected(const std::string&) override { ++connects; }
    void on_disconnected(const std::error_code&, std::string_view) override { ++disconnects; }
};

class ReceiverScriptedTest : public ::testing::Test {
protected:
    void SetUp() override {
        options_.protocol.drain_after_stop = 5ms;
        options_.backoff_initial = 20ms;
        options_.backoff_max = 80ms;
        options_.watch_path = false;
    }
    void make() {
        receiver_ = std::make_unique<Receiver>(io_.get_executor(),
                                               std::make_unique<PathLocator>("/dev/null"),
                                               options_,
                                               listener_,
                                               listener_);
        receiver_->set_stream_opener(
            [this](const std::string&, std::error_code& ec) -> std::unique_ptr<ByteStream> {
                ++opens_;
                if (fail_opens_ > 0) {
                    --fail_opens_;
                    ec = std::make_error_code(std::errc::no_such_file_or_directory);
                    return nullptr;
                }
                auto stream = std::make_unique<ScriptedByteStream>(io_.get_executor());
                stream->set_max_read(max_read_);
                stream->set_responder([this](std::span<const std::uint8_t> in) {
                    auto out = test::mini_stick(in);
                    if (std::find(in.begin(), in.end(), 'X') != in.end()) {
                        for (int k = 0; k < frames_per_session_; ++k) {
                            const auto f =
                                test::rest_frame(static_cast<std::uint32_t>(0x100000 + 8333 * k));
                            out.insert(out.end(), f.begin(), f.end());
                        }
                    }
                    return out;
                });
                current_ = stream.get();
                return stream;
            });
    }

    boost::asio::io_context io_;
    ReceiverOptions options_;
    Counter listener_;
    std::unique_ptr<Receiver> receiver_;
    ScriptedByteStream* current_ = nullptr;
    int opens_ = 0;
    int fail_opens_ = 0;
    int frames_per_session_ = 10;
    std::size_t max_read_ = 4096;
};

TEST_F(ReceiverScriptedTest, StreamsSamplesThroughTheSession) {
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 40; }, 3s));
    EXPECT_EQ(receiver_->state(), LinkState::Streaming);
    EXPECT_EQ(receiver_->framer_stats().bytes_discarded, 0U);
    const std::string written(current_->written().begin(), current_->written().end());
    EXPECT_EQ(written, std::string("xRCnN\x00WKX\x00\x01", 11));
    EXPECT_EQ(current_->discards(), 1U);  // input flushed once after the drain
}

TEST_F(ReceiverScriptedTest, OneByteReadsDecodeTheSame) {
    max_read_ = 1;
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 40; }, 5s));
    EXPECT_EQ(receiver_->framer_stats().bytes_discarded, 0U);
    EXPECT_EQ(receiver_->protocol_stats().timeouts, 0U);
}

TEST_F(ReceiverScriptedTest, EndOfFileMidFrameReconnectsAndStreamsAgain) {
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 40; }, 3s));
    current_->push("[10000080FF");
    current_->push_error(make_error_code(Errc::Disconnected));
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 80; }, 3s));
    EXPECT_EQ(listener_.connects, 2U);
    EXPECT_EQ(listener_.disconnects, 1U);
    EXPECT_EQ(receiver_->stats().disconnects, 1U);
}

TEST_F(ReceiverScriptedTest, OpenFailuresBackOffAndRecover) {
    fail_opens_ = 4;
    make();
    const auto t0 = std::chrono::steady_clock::now();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 40; }, 3s));
    const auto elapsed = std::chrono::steady_clock::now() - t0;
    EXPECT_EQ(opens_, 5);
    // 20 + 40 + 80 + 80 ms of back-off at least.
    EXPECT_GE(elapsed, 220ms);
    EXPECT_EQ(receiver_->stats().open_attempts, 5U);
}

TEST_F(ReceiverScriptedTest, AbsentDeviceDoesNotSpin) {
    fail_opens_ = 1000000;
    options_.backoff_max = 200ms;
    make();
    receiver_->start();
    test::run_until(
        io_, [] { return false; }, 1000ms);
    // 20, 40, 80, 160, 200, 200, 200 ms ... about 8 attempts in a second, never hundreds.
    EXPECT_LE(receiver_->stats().open_attempts, 10U);
    EXPECT_LE(receiver_->stats().wakeups, 12U);
    EXPECT_EQ(receiver_->state(), LinkState::Absent);
}

TEST_F(ReceiverScriptedTest, StopDuringAReadIsClean) {
    frames_per_session_ = 1;
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 4; }, 3s));
    receiver_->stop();
    const auto samples = listener_.samples;
    io_.restart();
    io_.run_for(50ms);
    EXPECT_EQ(listener_.samples, samples);
    EXPECT_EQ(receiver_->state(), LinkState::Stopped);
}

TEST_F(ReceiverScriptedTest, FramesEveryRadioPeriodNeverWakeTheProtocolTimer) {
    frames_per_session_ = 1;
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return receiver_->state() == LinkState::Streaming; }, 3s));
    // One frame every 33 ms, as the stick sends them. The stale deadline (100 ms after the last
    // frame) moves with each; the timer is moved on a frame's own wake-up before it would fire,
    // where the timer that was only set again when it fired woke the loop every 100 ms (+20 here).
    constexpr std::size_t kFrames = 60;
    boost::asio::steady_timer pacer(io_);
    std::size_t sent = 0;
    const auto before = receiver_->stats().wakeups;
    std::function<void()> next = [&] {
        pacer.expires_after(33ms);
        pacer.async_wait([&](const boost::system::error_code& ec) {
            if (ec) {
                return;
            }
            current_->push(test::rest_frame(static_cast<std::uint32_t>(0x200000 + 8333 * sent)));
            if (++sent < kFrames) {
                next();
            }
        });
    };
    next();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return sent >= kFrames; }, 10s))
        << sent;
    io_.poll();  // the last frame's read
    const auto wakeups = receiver_->stats().wakeups - before;
    EXPECT_EQ(receiver_->state(), LinkState::Streaming);
    EXPECT_GE(wakeups, kFrames);                // one per frame's read
    EXPECT_LE(wakeups, kFrames + kFrames / 5);  // slack for a loaded host's late frames
}

TEST_F(ReceiverScriptedTest, RecordsBothDirectionsToACapture) {
    test::TempDir dir;
    options_.record_path = dir.file("session.cap");
    make();
    receiver_->start();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return listener_.samples >= 40; }, 3s));
    receiver_->stop();
    const Capture cap = Capture::load(options_.record_path);
    EXPECT_FALSE(cap.raw);
    std::string tx;
    std::string rx;
    for (const auto& r : cap.records) {
        auto& target = r.direction == Direction::ToDevice ? tx : rx;
        for (auto b : r.bytes) {
            target.push_back(static_cast<char>(b));
        }
    }
    EXPECT_EQ(tx, std::string("xRCnN\x00WKX\x00\x01", 11));
    EXPECT_NE(rx.find(test::rest_frame(0x100000)), std::string::npos);
    EXPECT_EQ(cap.metadata.at("mode"), "8-bit");
}

}  // namespace
}  // namespace zstar::driver
