// A second, independent reading of the protocol: the driver against ../shared/sim/zfake.py on a
// pty, streaming a recorded dataset. Skipped when shared/ or python3-numpy is not available.
#include <csignal>
#include <cstdlib>
#include <filesystem>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/driver/receiver.hpp"

#include "asio_util.hpp"
#include "test_util.hpp"

extern char** environ;

namespace zstar {
namespace {

using namespace std::chrono_literals;

struct Recorder final : driver::ReceiverListener, driver::SampleSink {
    std::vector<driver::Sample> samples;
    std::uint64_t lost = 0;
    void on_state(driver::LinkState, std::string_view) override {}
    void on_sensor(const driver::SensorInfo&) override {}
    void on_sample(const driver::Sample& s) override { samples.push_back(s); }
    void on_gap(const driver::Gap& g) override { lost += g.lost_samples; }
};

/// A child process killed (SIGTERM, then SIGKILL) when the guard goes out of scope.
class Child {
public:
    explicit Child(std::vector<std::string> argv) {
        std::vector<char*> args;
        for (auto& a : argv) {
            args.push_back(a.data());
        }
        args.push_back(nullptr);
        if (::posix_spawnp(&pid_, args[0], nullptr, nullptr, args.data(), environ) != 0) {
            pid_ = -1;
        }
    }
    ~Child() {
        if (pid_ > 0) {
            ::kill(pid_, SIGTERM);
            int status = 0;
            if (!test::wait_until([&] { return ::waitpid(pid_, &status, WNOHANG) == pid_; }, 2s)) {
                ::kill(pid_, SIGKILL);
                ::waitpid(pid_, &status, 0);
            }
        }
    }
    Child(const Child&) = delete;
    Child& operator=(const Child&) = delete;
    [[nodiscard]] bool started() const { return pid_ > 0; }

private:
    pid_t pid_ = -1;
};

/// zfake.py's own interpreter (its shebang is /usr/bin/python3, where Debian's numpy lives);
/// whatever python3 is first in PATH otherwise.
std::string python() {
    return std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
}

bool python_numpy_available() {
    return std::system((python() + " -c 'import numpy' >/dev/null 2>&1").c_str()) == 0;
}

void stream_dataset(const std::string& name, bool mode16) {
    const std::string shared = test::shared_dir();
    const std::string zfake = shared + "/sim/zfake.py";
    const std::string raw = shared + "/datasets/" + name;
    if (shared.empty() || !std::filesystem::exists(zfake) || !std::filesystem::exists(raw)) {
        GTEST_SKIP() << "../shared/sim/zfake.py or the dataset is not available";
    }
    if (!python_numpy_available()) {
        GTEST_SKIP() << "python3-numpy is not installed";
    }
    // The offline decode of the same bytes is the reference.
    driver::ReceiverConfig config;
    config.mode16 = mode16;
    driver::CaptureDecoder offline(config);
    Recorder expected;
    offline.decode(driver::Capture::load(raw), expected);
    ASSERT_GT(expected.samples.size(), 1000U);

    test::TempDir dir;
    const std::string link = dir.file("zfake");
    Child fake({python(), zfake, "--link", link, "--raw", raw});
    ASSERT_TRUE(fake.started());
    ASSERT_TRUE(test::wait_until([&] { return std::filesystem::exists(link); }, 10s))
        << "zfake.py did not publish " << link;

    boost::asio::io_context io;
    driver::ReceiverOptions options;
    options.protocol.mode16 = mode16;
    Recorder live;
    driver::Receiver receiver(
        io.get_executor(), std::make_unique<driver::PathLocator>(link), options, live, live);
    receiver.start();
    ASSERT_TRUE(test::run_until(
        io, [&] { return live.samples.size() >= expected.samples.size(); }, 60s))
        << live.samples.size() << " of " << expected.samples.size();
    receiver.stop();

    ASSERT_EQ(live.samples.size(), expected.samples.size());
    for (std::size_t i = 0; i < live.samples.size(); ++i) {
        ASSERT_EQ(live.samples[i].seq, expected.samples[i].seq) << i;
        ASSERT_EQ(live.samples[i].counts, expected.samples[i].counts) << i;
        ASSERT_EQ(live.samples[i].buttons, expected.samples[i].buttons) << i;
        ASSERT_EQ(live.samples[i].device_time, expected.samples[i].device_time) << i;
        for (unsigned a = 0; a < 3; ++a) {
            ASSERT_NEAR(live.samples[i].accel_g[a], expected.samples[i].accel_g[a], 1e-12) << i;
        }
    }
    EXPECT_EQ(live.lost, 0U);
    EXPECT_EQ(receiver.framer_stats().bytes_discarded, 0U);
    EXPECT_EQ(receiver.protocol_stats().timeouts, 0U);
}

TEST(ZfakeInteropTest, StreamsAReplicaRecordingIn8BitMode) {
    stream_dataset("replica/replica-000.raw", false);
}

TEST(ZfakeInteropTest, StreamsAMode16RecordingIn16BitMode) {
    stream_dataset("mode16/mode16-000.raw", true);
}

}  // namespace
}  // namespace zstar
