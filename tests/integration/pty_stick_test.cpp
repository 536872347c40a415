// PtyStick on a real pty, read with plain POSIX calls (not the driver): handshake, pacing,
// unplug/replug, stall, slow drip, host close/reopen, and no busy loop.
#include "zstar/fake/pty_stick.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/fake/sources.hpp"

namespace zstar::fake {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;
using namespace std::string_literals;

bool pty_available() {
    return ::access("/dev/ptmx", R_OK | W_OK) == 0;
}

/// The host side: the slave opened with plain POSIX calls, non-blocking, read through poll().
class Host {
public:
    explicit Host(const std::string& path)
        : fd_(::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC)) {}
    ~Host() { close(); }
    Host(const Host&) = delete;
    Host& operator=(const Host&) = delete;

    [[nodiscard]] bool is_open() const { return fd_ >= 0; }
    void close() {
        if (fd_ >= 0) {
            ::close(fd_);
            fd_ = -1;
        }
    }

    void write(const std::string& bytes) const {
        ASSERT_EQ(::write(fd_, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
    }

    /// Reads until `done(received)` or the deadline; returns done's last answer. Stops at
    /// hangup (read 0 or EIO), recorded in hung_up().
    bool read_until(const std::function<bool(const std::string&)>& done,
                    std::chrono::milliseconds timeout) {
        const Clock::time_point end = Clock::now() + timeout;
        while (!done(received) && !hung_up_) {
            const auto left =
                std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now());
            if (left <= 0ms) {
                return false;
            }
            pollfd pfd{fd_, POLLIN, 0};
            if (::poll(&pfd, 1, static_cast<int>(left.count()) + 1) <= 0) {
                continue;
            }
            char buf[4096];
            const ssize_t n = ::read(fd_, buf, sizeof buf);
            if (n > 0) {
                received.append(buf, static_cast<std::size_t>(n));
                chunk_sizes.push_back(static_cast<std::size_t>(n));
            } else if (n == 0 || errno == EIO) {
                hung_up_ = true;
                hangup_errno_ = n == 0 ? 0 : errno;
            }
        }
        return done(received);
    }

    /// Reads whatever arrives for `duration` (a measurement window, not a wait for an event).
    void read_for(std::chrono::milliseconds duration) {
        read_until([](const std::string&) { return false; }, duration);
    }

    bool read_bytes(std::size_t count, std::chrono::milliseconds timeout = 2000ms) {
        return read_until([count](const std::string& r) { return r.size() >= count; }, timeout);
    }

    [[nodiscard]] bool hung_up() const { return hung_up_; }
    [[nodiscard]] int hangup_errno() const { return hangup_errno_; }

    std::string received;
    std::vector<std::size_t> chunk_sizes;

private:
    int fd_ = -1;
    bool hung_up_ = false;
    int hangup_errno_ = 0;
};

/// Complete frames '[' ... ']' in a byte string.
std::size_t count_frames(const std::string& s) {
    std::size_t frames = 0;
    std::size_t pos = 0;
    while ((pos = s.find('[', pos)) != std::string::npos) {
        const std::size_t end = s.find(']', pos);
        if (end == std::string::npos) {
            break;
        }
        ++frames;
        pos = end + 1;
    }
    return frames;
}

bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
    const Clock::time_point end = Clock::now() + timeout;
    while (!predicate()) {
        if (Clock::now() >= end) {
            return false;
        }
        std::this_thread::sleep_for(2ms);
    }
    return true;
}

class PtyStickTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (!pty_available()) {
            GTEST_SKIP() << "/dev/ptmx is not available here";
        }
        dir_ = std::filesystem::temp_directory_path() /
               ("zstar-pty-stick-" + std::to_string(::getpid()) + "-" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override {
        std::error_code ec;
        std::filesystem::remove_all(dir_, ec);
    }

    [[nodiscard]] std::string link() const { return (dir_ / "ttyZSTAR").string(); }

    static PtyStickOptions options(Pacing pacing = Pacing::RealTime) {
        PtyStickOptions o;
        o.pacing = pacing;
        return o;
    }

    std::filesystem::path dir_;
};

TEST_F(PtyStickTest, AnswersTheHandshakeOnTheSlave) {
    PtyStickOptions o = options();
    o.link = link();
    PtyStick stick(o, constant_source());
    stick.start();
    EXPECT_EQ(stick.device_path(), link());
    EXPECT_EQ(std::filesystem::read_symlink(link()).string(), stick.slave_path());
    EXPECT_EQ(stick.slave_path().rfind("/dev/pts/", 0), 0U);
    EXPECT_EQ(stick.plug_count(), 1U);

    Host host(stick.device_path());
    ASSERT_TRUE(host.is_open());
    host.write("R");
    ASSERT_TRUE(host.read_bytes(1));
    EXPECT_EQ(host.received, "N");
    host.write("Cn");
    ASSERT_TRUE(host.read_bytes(5));
    EXPECT_EQ(host.received, "Nc\x00\x00\x01"s);
    EXPECT_EQ(stick.host_bytes(), (std::vector<std::uint8_t>{'R', 'C', 'n'}));
    EXPECT_EQ(stick.forbidden_commands(), 0U);
}

TEST_F(PtyStickTest, RealTimeSendsThirtyPeriodsPerSecond) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(stick.wait_bursting(1000ms));
    ASSERT_TRUE(host.read_bytes(3));
    EXPECT_EQ(host.received.substr(0, 3), "x\x00\x01"s);
    // Wait for the first frame, then count complete frames over one second.
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 1; }, 500ms));
    const std::size_t first = count_frames(host.received);
    host.read_for(1000ms);
    const std::size_t per_second = count_frames(host.received) - first;
    EXPECT_GE(per_second, 27U);
    EXPECT_LE(per_second, 33U);
    EXPECT_EQ(host.received.find("[100000"), 3U);  // the first frame, after the x reply
}

TEST_F(PtyStickTest, FastPacingRunsAsFastAsTheReader) {
    PtyStick stick(options(Pacing::Fast), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    const Clock::time_point t0 = Clock::now();
    ASSERT_TRUE(
        host.read_until([](const std::string& r) { return count_frames(r) >= 3000; }, 5000ms));
    EXPECT_LT(Clock::now() - t0, 3000ms);  // 3000 frames = 100 s of real time
}

TEST_F(PtyStickTest, FastPacingDoesNotGrowWithoutAReader) {
    PtyStickOptions o = options(Pacing::Fast);
    o.max_queue_bytes = 4096;
    PtyStick stick(o, constant_source());
    stick.start();
    {
        Host host(stick.slave_path());
        host.write("X\x00\x01"s);
        ASSERT_TRUE(stick.wait_bursting(1000ms));
    }  // the host closes without reading: the pty fills up
    // The pty fills up (a few KiB to tens of KiB), then the fake's own queue holds the rest.
    std::uint64_t last = ~0ULL;
    ASSERT_TRUE(wait_until(
        [&] {
            const std::uint64_t now = stick.frames_sent();
            const bool settled = now == last && stick.queued_bytes() > 0;
            last = now;
            std::this_thread::sleep_for(50ms);
            return settled;
        },
        3000ms));
    const std::uint64_t sent = stick.frames_sent();
    const std::uint64_t wakeups = stick.wakeups();
    std::this_thread::sleep_for(500ms);  // measurement window
    EXPECT_EQ(stick.frames_sent(), sent);
    EXPECT_LT(stick.queued_bytes(), 4096U + 64 * 44U);
    EXPECT_LE(stick.wakeups() - wakeups, 5U);
}

TEST_F(PtyStickTest, IdleWorkerDoesNotBusyLoop) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("C");
    ASSERT_TRUE(host.read_bytes(1));
    const std::uint64_t before = stick.wakeups();
    std::this_thread::sleep_for(1000ms);  // measurement window
    EXPECT_LE(stick.wakeups() - before, 3U);
}

TEST_F(PtyStickTest, BurstingWakesAboutOncePerPeriod) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 1; }, 500ms));
    const std::uint64_t before = stick.wakeups();
    host.read_for(1000ms);
    EXPECT_LE(stick.wakeups() - before, 100U);
}

TEST_F(PtyStickTest, UnplugDrainsThenHangsUpAndRemovesTheLink) {
    PtyStickOptions o = options();
    o.link = link();
    PtyStick stick(o, constant_source());
    stick.start();
    Host host(stick.device_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 3; }, 1000ms));
    std::thread unplugger([&stick] { stick.unplug(); });
    EXPECT_TRUE(host.read_until([](const std::string&) { return false; }, 3000ms) ||
                host.hung_up());
    unplugger.join();
    EXPECT_TRUE(host.hung_up());
    EXPECT_TRUE(host.hangup_errno() == 0 || host.hangup_errno() == EIO) << host.hangup_errno();
    EXPECT_FALSE(stick.is_plugged());
    struct stat st {};
    EXPECT_NE(::lstat(link().c_str(), &st), 0);
    // Nothing written was lost: every frame sent arrived complete.
    EXPECT_EQ(count_frames(host.received), stick.frames_sent());
    EXPECT_EQ(host.received.back(), ']');
}

TEST_F(PtyStickTest, ReplugComesBackOnANewPtyWithFreshState) {
    PtyStickOptions o = options();
    o.link = link();
    PtyStick stick(o, constant_source());
    stick.start();
    const std::string first_path = stick.slave_path();
    Host host(stick.device_path());
    host.write("rX\x00\x01"s);
    ASSERT_TRUE(stick.wait_bursting(1000ms));
    EXPECT_TRUE(stick.mode16());
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 1; }, 1000ms));
    // Keep the old fd open across the replug (as a slow driver would): the new pty must differ.
    std::thread reader(
        [&host] { host.read_until([](const std::string&) { return false; }, 3000ms); });
    stick.unplug();
    reader.join();
    EXPECT_TRUE(host.hung_up());
    stick.replug();
    EXPECT_EQ(stick.plug_count(), 2U);
    EXPECT_TRUE(stick.is_plugged());
    EXPECT_NE(stick.slave_path(), first_path);
    EXPECT_EQ(std::filesystem::read_symlink(link()).string(), stick.slave_path());
    EXPECT_FALSE(stick.bursting());
    EXPECT_FALSE(stick.mode16());

    Host again(stick.device_path());
    ASSERT_TRUE(again.is_open());
    again.read_for(100ms);
    EXPECT_EQ(again.received, "");  // not bursting after power-up
    again.write("RX\x00\x01"s);
    ASSERT_TRUE(
        again.read_until([](const std::string& r) { return count_frames(r) >= 1; }, 1000ms));
    EXPECT_EQ(again.received.substr(0, 11), "Nx\x00\x01[100000"s);  // 8-bit, clock restarted
    EXPECT_EQ(stick.host_bytes().size(), 8U);                       // across both plugs
}

TEST_F(PtyStickTest, ReplugWhilePluggedUnplugsFirst) {
    PtyStick stick(options(), constant_source());
    stick.start();
    const std::string first_path = stick.slave_path();
    stick.replug();
    EXPECT_NE(stick.slave_path(), first_path);
    EXPECT_EQ(stick.plug_count(), 2U);
    Host host(stick.slave_path());
    host.write("C");
    ASSERT_TRUE(host.read_bytes(1));
    EXPECT_EQ(host.received, "c");
}

TEST_F(PtyStickTest, StallSendsNothingUntilResumed) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 2; }, 1000ms));
    stick.set_stalled(true);
    EXPECT_TRUE(stick.is_stalled());
    host.read_for(50ms);  // what was already in flight
    const std::size_t before = host.received.size();
    host.write("C");  // no reply while stalled either
    host.read_for(300ms);
    EXPECT_EQ(host.received.size(), before);
    stick.set_stalled(false);
    const std::size_t frames = count_frames(host.received);
    ASSERT_TRUE(host.read_until([frames](const std::string& r) { return count_frames(r) > frames; },
                                200ms));
    // The radio periods during the stall are lost: the clock jumped by about 10 periods.
    const std::size_t last = host.received.rfind('[');
    const std::size_t previous = host.received.rfind('[', last - 1);
    const auto ticks = [&](std::size_t at) {
        return std::stoul(host.received.substr(at + 1, 6), nullptr, 16);
    };
    EXPECT_GE(ticks(last) - ticks(previous), 8U * 8333U);
}

TEST_F(PtyStickTest, SlowDripArrivesOneByteAtATime) {
    PtyStickOptions o = options();
    o.faults.slow_drip = true;
    PtyStick stick(o, constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(host.read_until([](const std::string& r) { return count_frames(r) >= 5; }, 2000ms));
    const auto ones = std::count(host.chunk_sizes.begin(), host.chunk_sizes.end(), 1U);
    EXPECT_GE(static_cast<double>(ones), 0.8 * static_cast<double>(host.chunk_sizes.size()));
    EXPECT_EQ(host.received.substr(0, 3), "x\x00\x01"s);
}

TEST_F(PtyStickTest, AsyncAnswerFollowsWithinAPeriodWhileNotBursting) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    host.write("g\x02"s);
    ASSERT_TRUE(host.read_bytes(9, 500ms));
    EXPECT_EQ(host.received, "G\x00{g0000}"s);
}

TEST_F(PtyStickTest, InjectedBytesReachTheHost) {
    PtyStick stick(options(), constant_source());
    stick.start();
    Host host(stick.slave_path());
    stick.inject({'j', 'u', 'n', 'k'});
    ASSERT_TRUE(host.read_bytes(4));
    EXPECT_EQ(host.received, "junk");
}

TEST_F(PtyStickTest, LostFramesAreCountedNotSent) {
    PtyStickOptions o = options(Pacing::Fast);
    o.faults.lost_frames = 1.0;
    PtyStick stick(o, constant_source(SensorSample{{0, 0, 63}, 0}, 20));
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(host.read_bytes(3));
    ASSERT_TRUE(stick.wait_finished(2000ms));
    host.read_for(50ms);
    EXPECT_EQ(host.received, "x\x00\x01"s);
    EXPECT_EQ(stick.frames_dropped(), 5U);
    EXPECT_EQ(stick.frames_sent(), 0U);
}

TEST_F(PtyStickTest, HostMayCloseAndReopenWhileBursting) {
    PtyStick stick(options(), constant_source());
    stick.start();
    {
        Host host(stick.slave_path());
        host.write("X\x00\x01"s);
        ASSERT_TRUE(
            host.read_until([](const std::string& r) { return count_frames(r) >= 1; }, 1000ms));
    }
    const std::uint64_t before = stick.wakeups();
    std::this_thread::sleep_for(300ms);  // measurement window with no host
    EXPECT_LE(stick.wakeups() - before, 40U);
    Host host(stick.slave_path());
    ASSERT_TRUE(host.is_open());
    host.write("x");
    ASSERT_TRUE(host.read_until(
        [](const std::string& r) { return r.find('X') != std::string::npos; }, 1000ms));
    EXPECT_TRUE(stick.is_plugged());
}

TEST_F(PtyStickTest, WaitFinishedWhenTheSourceIsExhaustedAndRead) {
    PtyStick stick(options(Pacing::Fast), constant_source(SensorSample{{0, 0, 63}, 0}, 400));
    stick.start();
    Host host(stick.slave_path());
    host.write("X\x00\x01"s);
    std::thread reader([&host] {
        host.read_until([](const std::string& r) { return count_frames(r) >= 100; }, 3000ms);
    });
    EXPECT_TRUE(stick.wait_finished(3000ms));
    reader.join();
    EXPECT_EQ(count_frames(host.received), 100U);
    EXPECT_EQ(stick.frames_sent(), 100U);
}

TEST_F(PtyStickTest, ReplayStreamsTheCaptureChunks) {
    PtyStickOptions o = options(Pacing::Fast);
    const std::string capture = "[1000008001FE3F0101FE3F0101FE3F0101FE3F0101]{g0000}[AB";
    o.burst_bytes = std::vector<std::uint8_t>(capture.begin(), capture.end());
    PtyStick stick(o, {});
    stick.start();
    Host host(stick.slave_path());
    host.write("X\xFF\xFF");
    ASSERT_TRUE(host.read_bytes(3 + capture.size()));
    EXPECT_EQ(host.received, "x\x00\x01"s + capture);
    EXPECT_TRUE(stick.wait_finished(1000ms));
}

TEST_F(PtyStickTest, StopIsPromptAndRemovesTheLink) {
    PtyStickOptions o = options();
    o.link = link();
    auto stick = std::make_unique<PtyStick>(o, constant_source());
    stick->start();
    Host host(stick->device_path());
    host.write("X\x00\x01"s);
    ASSERT_TRUE(stick->wait_bursting(1000ms));
    const Clock::time_point t0 = Clock::now();
    stick.reset();
    EXPECT_LT(Clock::now() - t0, 200ms);
    struct stat st {};
    EXPECT_NE(::lstat(link().c_str(), &st), 0);
}

}  // namespace
}  // namespace zstar::fake
