// The zstard binary as an operator meets it: sysexits codes for command-line and configuration
// mistakes, every terminating signal going through the orderly stop, SIGHUP reloading the
// configuration, SIGUSR1 logging a status line, and a client that half-closes its socket.
#include <csignal>
#include <filesystem>
#include <fstream>
#include <thread>

#include <sys/socket.h>

#include <gtest/gtest.h>

#include "process.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using test::Process;
using test::slurp;

class ZstardOperatorTest : public ::testing::Test {
protected:
    void SetUp() override {
        socket_ = dir_.file("zstard.sock");
        log_ = dir_.file("zstard.log");
    }
    /// Runs zstard with `args` and returns its exit code (it must exit within 5 s).
    int exit_code_of(std::vector<std::string> args) {
        args.insert(args.begin(), ZSTARD_EXE);
        Process p(std::move(args), log_);
        const auto code = p.wait(5s);
        EXPECT_TRUE(code.has_value()) << "zstard did not exit";
        return code.value_or(-1);
    }
    /// Waits for `text` to appear in the daemon's log.
    bool log_shows(const std::string& text, std::chrono::milliseconds timeout = 5s) {
        return test::wait_until([&] { return slurp(log_).find(text) != std::string::npos; },
                                timeout);
    }
    std::unique_ptr<test::SocketClient> connect(std::chrono::milliseconds timeout = 5s) {
        std::unique_ptr<test::SocketClient> client;
        test::wait_until(
            [&] {
                client = std::make_unique<test::SocketClient>(socket_);
                return client->connected();
            },
            timeout);
        return client;
    }
    std::string write_config(const std::string& text) {
        const std::string path = dir_.file("zstard.conf");
        std::ofstream(path) << text;
        return path;
    }
    test::TempDir dir_;
    std::string socket_;
    std::string log_;
};

TEST_F(ZstardOperatorTest, CommandLineMistakesExitWithExUsage) {
    EXPECT_EQ(exit_code_of({"--no-such-flag"}), 64);
    EXPECT_EQ(exit_code_of({"--simulate", "--sensors", "17"}), 64);
    EXPECT_EQ(exit_code_of({"--igtl-port", "70000"}), 64);
    // An empty path would silently mean the default; a negative seed would wrap around.
    EXPECT_EQ(exit_code_of({"--socket", ""}), 64);
    EXPECT_NE(slurp(log_).find("must not be empty"), std::string::npos) << slurp(log_);
    EXPECT_EQ(exit_code_of({"--simulate", "--seed", "-1"}), 64);
    EXPECT_NE(slurp(log_).find("must be 0 or more"), std::string::npos) << slurp(log_);
}

TEST_F(ZstardOperatorTest, ConfigurationMistakesExitWithExConfigAndSayWhere) {
    EXPECT_EQ(exit_code_of({"--config", dir_.file("missing.conf")}), 78);
    EXPECT_NE(slurp(log_).find("missing.conf: cannot open configuration file: No such file"),
              std::string::npos)
        << slurp(log_);
    EXPECT_EQ(exit_code_of({"--config", write_config("device = /dev/zstar3\n")}), 78);
    EXPECT_NE(slurp(log_).find("zstard.conf:1: 'device' comes before any [section] header"),
              std::string::npos)
        << slurp(log_);
    EXPECT_EQ(exit_code_of({"--config", write_config("[daemon]\n[deamon]\ndevice = x\n")}), 78);
    EXPECT_NE(slurp(log_).find("zstard.conf:2: unknown section [deamon]"), std::string::npos)
        << slurp(log_);
    // A socket in a directory that does not exist is a mistake in the path, not created.
    const std::string nowhere = dir_.file("no-such-dir") + "/zstard.sock";
    EXPECT_EQ(exit_code_of({"--simulate", "--socket", nowhere}), 78);
    EXPECT_NE(slurp(log_).find("does not exist"), std::string::npos) << slurp(log_);
    EXPECT_FALSE(std::filesystem::exists(dir_.file("no-such-dir")));
}

TEST_F(ZstardOperatorTest, EveryTerminatingSignalStopsInOrder) {
    for (const int sig : {SIGTERM, SIGINT, SIGQUIT, SIGALRM, SIGXCPU}) {
        SCOPED_TRACE(sigabbrev_np(sig));
        Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_}, log_);
        auto client = connect();
        ASSERT_TRUE(client && client->connected());
        ASSERT_TRUE(client->read_class("VERSION", 5s));
        daemon.signal(sig);
        EXPECT_EQ(daemon.wait(5s), 0);
        EXPECT_NE(slurp(log_).find(std::string("(") + sigabbrev_np(sig) + "): stopping"),
                  std::string::npos)
            << slurp(log_);
        // The clients were told, and the socket file is gone.
        const auto last = client->read_class("DEVICE", 2s);
        ASSERT_TRUE(last.has_value());
        EXPECT_NE(last->find(R"("state":"stopped")"), std::string::npos) << *last;
        EXPECT_FALSE(std::filesystem::exists(socket_));
    }
}

TEST_F(ZstardOperatorTest, SigusrLogsAStatusLineAndKeepsRunning) {
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_}, log_);
    auto client = connect();
    ASSERT_TRUE(client && client->connected());
    ASSERT_TRUE(log_shows("streaming"));
    daemon.signal(SIGUSR1);
    ASSERT_TRUE(log_shows("status: receiver streaming on ")) << slurp(log_);
    EXPECT_NE(slurp(log_).find("1 clients"), std::string::npos) << slurp(log_);
    daemon.signal(SIGUSR2);
    EXPECT_FALSE(daemon.wait(300ms).has_value());  // still running
    ASSERT_TRUE(client->send("?VERSION;"));
    EXPECT_TRUE(client->read_class("VERSION", 2s));
}

TEST_F(ZstardOperatorTest, SighupReloadsTheConfigurationAndNamesWhatNeedsARestart) {
    const std::string conf =
        write_config("[daemon]\nlog_level = info\n[pipeline]\nmethod = default\n");
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_, "--config", conf}, log_);
    auto client = connect();
    ASSERT_TRUE(client && client->connected());
    // Nothing changed.
    daemon.signal(SIGHUP);
    ASSERT_TRUE(log_shows("re-read: no changes")) << slurp(log_);
    // The log level applies at once; the method needs a restart.
    std::ofstream(conf) << "[daemon]\nlog_level = debug\n[pipeline]\nmethod = thesis\n";
    daemon.signal(SIGHUP);
    ASSERT_TRUE(log_shows("applied: daemon.log_level; needs a restart: pipeline.method"))
        << slurp(log_);
    EXPECT_TRUE(log_shows("log level now debug"));
    // A broken file changes nothing and the daemon goes on.
    std::ofstream(conf) << "[daemon]\nlog_level = loud\n";
    daemon.signal(SIGHUP);
    ASSERT_TRUE(log_shows("configuration not reloaded")) << slurp(log_);
    EXPECT_FALSE(daemon.wait(200ms).has_value());
    ASSERT_TRUE(client->send("?VERSION;"));
    EXPECT_TRUE(client->read_class("VERSION", 2s));
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(5s), 0);
}

TEST_F(ZstardOperatorTest, SighupReopensTheRecordingInANewFileAndStatusSaysWhere) {
    const std::string rec = dir_.file("session.cap");
    std::ofstream(rec) << "an earlier recording";  // never overwritten
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_, "--record", rec}, log_);
    auto client = connect();
    ASSERT_TRUE(client && client->connected());
    const std::string first = dir_.file("session.1.cap");
    ASSERT_TRUE(test::wait_until([&] { return std::filesystem::exists(first); }, 5s));
    ASSERT_TRUE(client->send("?STATUS;"));
    const auto status = client->read_class("STATUS", 2s);
    ASSERT_TRUE(status.has_value());
    EXPECT_NE(status->find(R"("recording":{"active":true,"path":")" + first + "\""),
              std::string::npos)
        << *status;
    daemon.signal(SIGHUP);
    ASSERT_TRUE(log_shows("recording reopened")) << slurp(log_);
    const std::string second = dir_.file("session.2.cap");
    ASSERT_TRUE(test::wait_until([&] { return std::filesystem::exists(second); }, 5s));
    EXPECT_EQ(slurp(rec), "an earlier recording");
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(5s), 0);
    EXPECT_GT(std::filesystem::file_size(first), 100U);
}

TEST_F(ZstardOperatorTest, AWatchingClientThatHalfClosesKeepsReceiving) {
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_}, log_);
    auto watcher = connect();
    ASSERT_TRUE(watcher && watcher->connected());
    ASSERT_TRUE(watcher->send(R"(?WATCH={"enable":true,"samples":true};)"));
    ASSERT_TRUE(watcher->read_class("WATCH", 2s));
    ASSERT_EQ(::shutdown(watcher->fd(), SHUT_WR), 0);  // as `echo ... | socat` does
    // Samples go on arriving for well past the moment of the half-close.
    ASSERT_TRUE(watcher->read_class("SAMPLE", 2s));
    std::this_thread::sleep_for(500ms);
    int samples = 0;
    while (samples < 30 && watcher->read_class("SAMPLE", 1s)) {
        ++samples;
    }
    EXPECT_EQ(samples, 30);
    // A client that only asks gets its answer, then the connection ends.
    auto asker = connect();
    ASSERT_TRUE(asker && asker->connected());
    ASSERT_TRUE(asker->send("?DEVICES;"));
    ASSERT_EQ(::shutdown(asker->fd(), SHUT_WR), 0);
    EXPECT_TRUE(asker->read_class("DEVICES", 2s));
    EXPECT_TRUE(test::wait_until(
        [&] {
            static_cast<void>(asker->read_line(50ms));
            return asker->closed_by_peer();
        },
        2s));
}

}  // namespace
}  // namespace zstar
