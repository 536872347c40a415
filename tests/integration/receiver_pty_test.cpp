// Receiver + SerialByteStream against the fake stick on a real pty: start-up in both modes,
// 16 sensors, unplug/replug, faults, termios and exclusivity.
#include <array>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <optional>
#include <span>
#include <string>

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/error.hpp"
#include "zstar/driver/receiver.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/sensors.hpp"

#include "asio_util.hpp"
#include "test_util.hpp"

namespace zstar::receiver_pty_test {
namespace {

using namespace std::chrono_literals;

struct Collector final : driver::ReceiverListener, driver::SampleSink {
    std::uint64_t samples = 0;
    std::array<std::uint64_t, kMaxSensors> per_sensor{};
    std::uint64_t lost_samples = 0;
    std::uint64_t connects = 0;
    std::uint64_t disconnects = 0;
    std::vector<driver::LinkState> states;
    double max_g_error = 0;  ///< | |g| - 1 | over rest samples, a scale sanity check
    void on_state(driver::LinkState s, std::string_view) override { states.push_back(s); }
    void on_sensor(const driver::SensorInfo&) override {}
    void on_sample(const driver::Sample& s) override {
        ++samples;
        ++per_sensor[s.sensor & 15U];
        const double n = std::sqrt(s.accel_g[0] * s.accel_g[0] + s.accel_g[1] * s.accel_g[1] +
                                   s.accel_g[2] * s.accel_g[2]);
        max_g_error = std::max(max_g_error, std::abs(n - 1.0));
    }
    void on_gap(const driver::Gap& g) override { lost_samples += g.lost_samples; }
    void on_connected(const std::string&) override { ++connects; }
    void on_disconnected(const std::error_code&, std::string_view) override { ++disconnects; }
};

bool have_ptys() {
    return ::access("/dev/ptmx", R_OK | W_OK) == 0;
}

class ReceiverPtyTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (!have_ptys()) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
        link_ = dir_.file("zstar3");
        options_.link = link_;
        options_.pacing = fake::Pacing::Fast;
        receiver_options_.backoff_initial = 100ms;
        receiver_options_.backoff_max = 2000ms;
    }
    void TearDown() override {
        if (receiver_) {
            receiver_->stop();
        }
        if (stick_) {
            stick_->stop();
        }
    }
    void start(fake::SampleSource source) {
        stick_ = std::make_unique<fake::PtyStick>(options_, std::move(source));
        stick_->start();
        receiver_ = std::make_unique<driver::Receiver>(io_.get_executor(),
                                                       std::make_unique<driver::PathLocator>(link_),
                                                       receiver_options_,
                                                       collector_,
                                                       collector_);
        receiver_->start();
    }
    bool run_until(const std::function<bool()>& p, std::chrono::milliseconds t) {
        return test::run_until(io_, p, t);
    }

    test::TempDir dir_;
    std::string link_;
    fake::PtyStickOptions options_;
    driver::ReceiverOptions receiver_options_;
    boost::asio::io_context io_;
    Collector collector_;
    std::unique_ptr<fake::PtyStick> stick_;
    std::unique_ptr<driver::Receiver> receiver_;
};

std::string as_string(const std::vector<std::uint8_t>& v) {
    return {v.begin(), v.end()};
}

TEST_F(ReceiverPtyTest, StartsUpIn8BitModeAndDecodesEverySample) {
    start(fake::constant_source(fake::SensorSample{{0, 0, 63}, 0}, 4000));
    ASSERT_TRUE(run_until([&] { return collector_.samples >= 4000; }, 10s)) << collector_.samples;
    EXPECT_EQ(collector_.samples, 4000U);
    EXPECT_EQ(receiver_->state(), driver::LinkState::Streaming);
    EXPECT_EQ(receiver_->framer_stats().bytes_discarded, 0U);
    EXPECT_EQ(receiver_->protocol().decoder_stats().lost_samples, 0U);
    EXPECT_LT(collector_.max_g_error, 1e-9);
    // D7: nothing but the documented start-up sequence reached the stick.
    EXPECT_EQ(as_string(stick_->host_bytes()), std::string("xRCnN\x00WKX\x00\x01", 11));
    EXPECT_EQ(stick_->forbidden_commands(), 0U);
}

TEST_F(ReceiverPtyTest, StartsUpIn16BitMode) {
    receiver_options_.protocol.mode16 = true;
    start(fake::constant_source(fake::SensorSample{{-10, 20, 60}, 0}, 2000));
    ASSERT_TRUE(run_until([&] { return collector_.samples >= 2000; }, 10s)) << collector_.samples;
    EXPECT_TRUE(stick_->mode16());
    EXPECT_EQ(receiver_->protocol().decoder_stats().layout_mismatches, 0U);
    EXPECT_EQ(as_string(stick_->host_bytes()), std::string("xrCnN\x00WKX\x00\x01", 11));
    const auto& cal = receiver_->protocol().sensors()[0].calibration;
    EXPECT_TRUE(cal.from_device);
    EXPECT_EQ(cal.one_g[2], 0x3F00);
}

TEST_F(ReceiverPtyTest, StreamsSixteenSensors) {
    options_.stick.sensors = kMaxSensors;
    start(fake::constant_source(fake::SensorSample{{0, 63, 0}, 0}, 800));
    ASSERT_TRUE(run_until(
        [&] {
            return std::all_of(collector_.per_sensor.begin(),
                               collector_.per_sensor.end(),
                               [](std::uint64_t n) { return n >= 800; });
        },
        15s));
    for (unsigned i = 0; i < kMaxSensors; ++i) {
        EXPECT_EQ(collector_.per_sensor[i], 800U) << "sensor " << i;
    }
    EXPECT_EQ(receiver_->protocol().streaming_mask(), 0xFFFF);
}

TEST_F(ReceiverPtyTest, SurvivesTwentyUnplugsAndReconnectsWithinASecond) {
    options_.pacing = fake::Pacing::RealTime;
    start(fake::constant_source());
    ASSERT_TRUE(run_until([&] { return collector_.samples > 0; }, 3s));
    std::chrono::milliseconds worst{0};
    for (int cycle = 0; cycle < 20; ++cycle) {
        stick_->unplug();
        ASSERT_TRUE(run_until([&] { return receiver_->state() == driver::LinkState::Absent; }, 1s))
            << "cycle " << cycle << ": hang-up not detected";
        if (cycle == 0) {
            // D4: while the device is absent the receiver sleeps in its back-off.
            const auto before = receiver_->stats().wakeups;
            run_until([] { return false; }, 500ms);
            EXPECT_LE(receiver_->stats().wakeups - before, 6U);
        }
        const auto samples_before = collector_.samples;
        stick_->replug();
        const auto t0 = std::chrono::steady_clock::now();
        ASSERT_TRUE(run_until([&] { return collector_.samples > samples_before; }, 3s))
            << "cycle " << cycle << ": no samples after replug";
        worst = std::max(worst,
                         std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::steady_clock::now() - t0));
    }
    EXPECT_LT(worst, 1000ms);
    EXPECT_EQ(collector_.connects, 21U);
    EXPECT_EQ(collector_.disconnects, 20U);
    EXPECT_EQ(stick_->forbidden_commands(), 0U);
    RecordProperty("worst_reconnect_ms", static_cast<int>(worst.count()));
    std::cout << "worst reconnect after replug: " << worst.count() << " ms, wake-ups "
              << receiver_->stats().wakeups << "\n";
}

TEST_F(ReceiverPtyTest, ResynchronisesThroughGarbageAndTruncatedFrames) {
    options_.faults.garbage = 0.05;
    options_.faults.truncated = 0.05;
    options_.faults.seed = 7;
    start(fake::constant_source(fake::SensorSample{{0, 0, 63}, 0}, 8000));
    ASSERT_TRUE(run_until([&] { return stick_->wait_finished(0ms); }, 20s));
    run_until([&] { return false; }, 300ms);
    const auto& f = receiver_->framer_stats();
    EXPECT_GT(f.bytes_discarded, 0U);
    EXPECT_EQ(collector_.connects, 1U);
    // Every whole frame was decoded; cut frames show up as gaps of exactly their samples. Only
    // frames cut at the very end of the stream cannot be seen.
    const auto accounted = collector_.samples + collector_.lost_samples;
    ASSERT_LE(accounted, 8000U);
    EXPECT_LE(8000U - accounted, 12U);
    EXPECT_EQ((8000U - accounted) % 4, 0U);
    EXPECT_LT(collector_.max_g_error, 1e-9);
}

TEST_F(ReceiverPtyTest, ReportsLostFramesWithTheirSampleCounts) {
    options_.faults.lost_frames = 0.05;
    options_.faults.seed = 3;
    start(fake::constant_source(fake::SensorSample{{0, 0, 63}, 0}, 8000));
    ASSERT_TRUE(run_until([&] { return stick_->wait_finished(0ms); }, 20s));
    run_until([&] { return false; }, 300ms);
    EXPECT_GT(stick_->frames_dropped(), 0U);
    // Lost frames inside the stream are reported exactly; a loss at the very end cannot be seen.
    const auto reported_frames = collector_.lost_samples / 4;
    ASSERT_LE(reported_frames, stick_->frames_dropped());
    const auto trailing = stick_->frames_dropped() - reported_frames;
    EXPECT_LE(trailing, 3U);
    EXPECT_EQ(collector_.samples + collector_.lost_samples + 4 * trailing, 8000U);
    EXPECT_EQ(receiver_->protocol().decoder_stats().lost_frames, reported_frames);
}

TEST_F(ReceiverPtyTest, StallGoesStaleWithoutReconnecting) {
    options_.pacing = fake::Pacing::RealTime;
    start(fake::constant_source());
    ASSERT_TRUE(run_until([&] { return receiver_->state() == driver::LinkState::Streaming; }, 3s));
    stick_->set_stalled(true);
    ASSERT_TRUE(run_until([&] { return receiver_->state() == driver::LinkState::Stale; }, 1s));
    run_until([] { return false; }, 300ms);
    stick_->set_stalled(false);
    ASSERT_TRUE(run_until([&] { return receiver_->state() == driver::LinkState::Streaming; }, 1s));
    EXPECT_EQ(collector_.connects, 1U);
    EXPECT_EQ(collector_.disconnects, 0U);
}

TEST_F(ReceiverPtyTest, DecodesASlowDrip) {
    options_.faults.slow_drip = true;
    options_.faults.drip_interval = 50us;
    start(fake::constant_source(fake::SensorSample{{0, 0, 63}, 0}, 240));
    ASSERT_TRUE(run_until([&] { return collector_.samples >= 240; }, 20s)) << collector_.samples;
    EXPECT_EQ(receiver_->framer_stats().bytes_discarded, 0U);
    EXPECT_EQ(receiver_->protocol_stats().timeouts, 0U);
}

TEST(SerialByteStreamTest, OpensRawAndExclusive) {
    if (!have_ptys()) {
        GTEST_SKIP() << "/dev/ptmx is not available";
    }
    fake::PtyStickOptions options;
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    boost::asio::io_context io;
    std::error_code ec;
    auto port = driver::SerialByteStream::open(io.get_executor(), stick.device_path(), {}, ec);
    ASSERT_FALSE(ec) << ec.message();
    termios tio{};
    ASSERT_EQ(::tcgetattr(port->native_handle(), &tio), 0);
    // D8: raw mode, asserted flag by flag.
    EXPECT_EQ(tio.c_lflag & (ICANON | ECHO | ECHOE | ECHOK | ECHONL | ISIG | IEXTEN), 0U);
    EXPECT_EQ(tio.c_iflag & (ICRNL | INLCR | IGNCR | IXON | IXOFF | ISTRIP | BRKINT | PARMRK), 0U);
    EXPECT_EQ(tio.c_oflag & OPOST, 0U);
    EXPECT_EQ(tio.c_cflag & (CS8 | CREAD | CLOCAL), static_cast<tcflag_t>(CS8 | CREAD | CLOCAL));
    EXPECT_EQ(tio.c_cflag & CRTSCTS, 0U);
    EXPECT_NE(tio.c_cflag & HUPCL, 0U);
    EXPECT_EQ(tio.c_cc[VMIN], 1);
    EXPECT_EQ(tio.c_cc[VTIME], 0);
    const int flags = ::fcntl(port->native_handle(), F_GETFL);
    EXPECT_NE(flags & O_NONBLOCK, 0);
    // D9: a second opener is refused while we hold the port.
    std::error_code ec2;
    auto second = driver::SerialByteStream::open(io.get_executor(), stick.device_path(), {}, ec2);
    EXPECT_EQ(second, nullptr);
    EXPECT_EQ(ec2, make_error_code(driver::Errc::PortBusy)) << ec2.message();
    port->close();
    auto third = driver::SerialByteStream::open(io.get_executor(), stick.device_path(), {}, ec2);
    EXPECT_NE(third, nullptr) << ec2.message();
}

/// No TIOCEXCL: the slave is opened again after a close (TIOCEXCL outlives it).
const driver::SerialOptions kShared{.exclusive = false, .hangup_on_close = true};

/// A bare pty pair: the test writes to `master` what the stick would send to the slave.
struct PtyPair {
    int master = -1;
    std::string slave;
    PtyPair() {
        master = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
        if (master >= 0 && (::grantpt(master) != 0 || ::unlockpt(master) != 0)) {
            ::close(master);
            master = -1;
        }
        if (master >= 0) {
            slave = ::ptsname(master);
        }
    }
    ~PtyPair() {
        if (master >= 0) {
            ::close(master);
        }
    }
    PtyPair(const PtyPair&) = delete;
    PtyPair& operator=(const PtyPair&) = delete;
};

/// read() calls this thread has made (/proc/thread-self/io syscr, which counts reads that
/// returned EAGAIN too), the read of the file itself included; -1 without I/O accounting.
long thread_read_calls() {
    const int fd = ::open("/proc/thread-self/io", O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        return -1;
    }
    std::array<char, 512> text{};
    const ssize_t n = ::read(fd, text.data(), text.size() - 1);
    ::close(fd);
    const char* at = n > 0 ? std::strstr(text.data(), "syscr: ") : nullptr;
    return at == nullptr ? -1 : std::strtol(at + 7, nullptr, 10);
}

TEST(SerialByteStreamTest, ReadsEachBurstWithOneReadAndNoneThatFindsTheTtyEmpty) {
    PtyPair pty;
    if (pty.master < 0 || thread_read_calls() < 0) {
        GTEST_SKIP() << "no pty or no per-thread I/O accounting";
    }
    boost::asio::io_context io;
    std::error_code ec;
    auto port = driver::SerialByteStream::open(io.get_executor(), pty.slave, kShared, ec);
    ASSERT_FALSE(ec) << ec.message();

    // Ping-pong: the next burst (a frame's 44 bytes) is written once the previous one was read
    // and the next read started, so each burst is one readiness edge. Asio's stream_descriptor
    // tried that next read at once and got EAGAIN: two read() calls per burst.
    constexpr std::size_t kBursts = 40;
    const std::string burst(44, 'x');
    std::array<std::byte, 4096> buffer{};
    std::size_t bytes = 0;
    std::size_t completions = 0;
    std::error_code failure;
    const auto send = [&] {
        ASSERT_EQ(::write(pty.master, burst.data(), burst.size()),
                  static_cast<ssize_t>(burst.size()));
    };
    std::function<void()> read_next = [&] {
        port->async_read_some(buffer, [&](const std::error_code& e, std::size_t n) {
            if (e) {
                failure = e;
                return;
            }
            ++completions;
            bytes += n;
            if (bytes < kBursts * burst.size()) {
                read_next();
                if (bytes % burst.size() == 0) {
                    send();
                }
            }
        });
    };
    const long before = thread_read_calls();
    read_next();
    send();
    ASSERT_TRUE(test::run_until(
        io, [&] { return bytes >= kBursts * burst.size() || failure; }, 5s))
        << bytes;
    const long reads = thread_read_calls() - before - 1;  // less the first thread_read_calls()
    EXPECT_FALSE(failure) << failure.message();
    EXPECT_EQ(bytes, kBursts * burst.size());
    // Equal but for a rare burst the pty delivers in two pieces; the old code read 2 x 40.
    EXPECT_LE(reads, static_cast<long>(completions) + 2) << completions << " completions";
    EXPECT_LE(completions, kBursts + 2);

    // A read that fills the buffer is tried again at once: 100 bytes through 16-byte reads.
    std::array<std::byte, 16> small{};
    std::size_t small_bytes = 0;
    std::size_t small_reads = 0;
    std::function<void()> read_small = [&] {
        port->async_read_some(small, [&](const std::error_code& e, std::size_t n) {
            if (e) {
                failure = e;
                return;
            }
            ++small_reads;
            small_bytes += n;
            if (small_bytes < 100) {
                read_small();
            }
        });
    };
    const std::string hundred(100, 'y');
    const long before_small = thread_read_calls();
    read_small();
    ASSERT_EQ(::write(pty.master, hundred.data(), hundred.size()), 100);
    ASSERT_TRUE(test::run_until(
        io, [&] { return small_bytes >= 100 || failure; }, 5s))
        << small_bytes;
    EXPECT_FALSE(failure) << failure.message();
    EXPECT_EQ(small_bytes, 100U);
    EXPECT_GE(small_reads, 7U);
    EXPECT_LE(thread_read_calls() - before_small - 1, static_cast<long>(small_reads) + 2);
}

TEST(SerialByteStreamTest, WritesCloseAndHangUpCompleteAsBefore) {
    PtyPair pty;
    if (pty.master < 0) {
        GTEST_SKIP() << "/dev/ptmx is not available";
    }
    boost::asio::io_context io;
    std::error_code ec;
    auto port = driver::SerialByteStream::open(io.get_executor(), pty.slave, kShared, ec);
    ASSERT_FALSE(ec) << ec.message();

    // A write reaches the other end whole.
    const std::string command = "X";
    std::optional<std::error_code> written;
    port->async_write(std::as_bytes(std::span(command)),
                      [&](const std::error_code& e, std::size_t n) {
                          written = e;
                          EXPECT_EQ(n, command.size());
                      });
    ASSERT_TRUE(test::run_until(
        io, [&] { return written.has_value(); }, 5s));
    EXPECT_FALSE(*written) << written->message();
    std::array<char, 8> echo{};
    EXPECT_EQ(::read(pty.master, echo.data(), echo.size()), 1);
    EXPECT_EQ(echo[0], 'X');

    // close() completes a pending read with operation_canceled; a read after it, disconnected.
    std::array<std::byte, 64> buffer{};
    std::optional<std::error_code> pending;
    port->async_read_some(buffer, [&](const std::error_code& e, std::size_t) { pending = e; });
    io.poll();
    EXPECT_FALSE(pending.has_value());
    port->close();
    EXPECT_FALSE(port->is_open());
    ASSERT_TRUE(test::run_until(
        io, [&] { return pending.has_value(); }, 5s));
    EXPECT_EQ(*pending, std::errc::operation_canceled) << pending->message();
    std::optional<std::error_code> after_close;
    port->async_read_some(buffer, [&](const std::error_code& e, std::size_t) { after_close = e; });
    ASSERT_TRUE(test::run_until(
        io, [&] { return after_close.has_value(); }, 5s));
    EXPECT_EQ(*after_close, make_error_code(driver::Errc::Disconnected)) << after_close->message();

    // The other end going away (an unplug) completes a pending read with Disconnected.
    auto again = driver::SerialByteStream::open(io.get_executor(), pty.slave, kShared, ec);
    ASSERT_FALSE(ec) << ec.message();
    std::optional<std::error_code> hung_up;
    again->async_read_some(buffer, [&](const std::error_code& e, std::size_t) { hung_up = e; });
    io.poll();
    EXPECT_FALSE(hung_up.has_value());
    ::close(pty.master);
    pty.master = -1;
    ASSERT_TRUE(test::run_until(
        io, [&] { return hung_up.has_value(); }, 5s));
    EXPECT_EQ(*hung_up, make_error_code(driver::Errc::Disconnected)) << hung_up->message();
}

TEST(SerialByteStreamTest, MissingPortIsAnOsError) {
    boost::asio::io_context io;
    std::error_code ec;
    auto port = driver::SerialByteStream::open(io.get_executor(), "/nonexistent/tty", {}, ec);
    EXPECT_EQ(port, nullptr);
    EXPECT_EQ(ec, std::errc::no_such_file_or_directory);
}

}  // namespace
}  // namespace zstar::receiver_pty_test
