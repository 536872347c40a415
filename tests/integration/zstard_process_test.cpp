// The zstard binary: flags, configuration errors, --simulate end to end, SIGTERM, sd_notify
// (READY, WATCHDOG, STOPPING), socket activation through systemd-socket-activate, socket
// permissions, and ../shared/sim/zfake.py.
#include <algorithm>
#include <array>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <thread>

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "process.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

using test::Process;
using test::slurp;

/// Waits until zstard accepts connections (the socket file appears at bind(), a moment before
/// listen()), then returns a connected client.
std::unique_ptr<test::SocketClient> connect_when_ready(const std::string& path,
                                                       std::chrono::milliseconds timeout) {
    std::unique_ptr<test::SocketClient> client;
    test::wait_until(
        [&] {
            client = std::make_unique<test::SocketClient>(path);
            return client->connected();
        },
        timeout);
    return client;
}

bool have(const std::string& program) {
    return std::system(("command -v " + program + " >/dev/null 2>&1").c_str()) == 0;
}

class ZstardProcessTest : public ::testing::Test {
protected:
    void SetUp() override {
        // The socket directory must be reachable by the other users of the permission test.
        std::filesystem::permissions(dir_.path(), std::filesystem::perms(0755));
        socket_ = dir_.file("zstard.sock");
        log_ = dir_.file("zstard.log");
    }
    test::TempDir dir_;
    std::string socket_;
    std::string log_;
};

TEST_F(ZstardProcessTest, HelpAndVersion) {
    Process help({ZSTARD_EXE, "--help"}, log_);
    EXPECT_EQ(help.wait(5s), 0);
    const std::string text = slurp(log_);
    EXPECT_NE(text.find("--simulate"), std::string::npos);
    EXPECT_NE(text.find("--device"), std::string::npos);
    Process version({ZSTARD_EXE, "--version"}, log_);
    EXPECT_EQ(version.wait(5s), 0);
    EXPECT_NE(slurp(log_).find("zstard"), std::string::npos);
}

TEST_F(ZstardProcessTest, ConfigurationErrorsExitWithExConfigAndNameTheLine) {
    const std::string conf = dir_.file("bad.conf");
    std::ofstream(conf) << "[daemon]\nsocket = " << socket_ << "\n[pipeline]\nmethod = best\n";
    Process p({ZSTARD_EXE, "--config", conf}, log_);
    EXPECT_EQ(p.wait(5s), 78);
    EXPECT_NE(slurp(log_).find("bad.conf:4: pipeline.method"), std::string::npos) << slurp(log_);
    Process q({ZSTARD_EXE, "--no-such-flag"}, log_);
    const auto code = q.wait(5s);
    ASSERT_TRUE(code.has_value());
    EXPECT_NE(*code, 0);
}

TEST_F(ZstardProcessTest, SimulatesStrokesAndStopsGracefullyOnSigterm) {
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_, "--log-level", "debug"}, log_);
    auto connection = connect_when_ready(socket_, 5s);
    ASSERT_TRUE(connection->connected()) << connection->error().message() << "\n" << slurp(log_);
    test::SocketClient& client = *connection;
    ASSERT_EQ(test::json_class(client.read_line(2s).value_or("")), "VERSION");
    client.send(R"(?WATCH={"enable":true};)");
    auto stroke = client.read_class("STROKE", 15s);
    ASSERT_TRUE(stroke.has_value()) << slurp(log_);
    const auto j = json::parse(*stroke);
    EXPECT_GT(j["distance"].get<double>(), 0.01);  // the replica preset draws 3 cm strokes
    EXPECT_LT(j["distance"].get<double>(), 0.05);
    const auto t0 = std::chrono::steady_clock::now();
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(2s), 0);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 1000ms);
    // Clients are told before the socket closes.
    bool told = false;
    while (auto line = client.read_line(1s)) {
        if (test::json_class(*line) == "DEVICE" && json::parse(*line)["state"] == "stopped") {
            told = true;
        }
    }
    EXPECT_TRUE(told);
    EXPECT_FALSE(std::filesystem::exists(socket_)) << "socket left behind";
}

/// A datagram socket standing in for systemd's NOTIFY_SOCKET; collects sd_notify messages.
class NotifyListener {
public:
    explicit NotifyListener(const std::string& path)
        : fd_(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        path.copy(addr.sun_path, sizeof(addr.sun_path) - 1);
        // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): the sockets API
        bound_ = ::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0;
    }
    ~NotifyListener() { ::close(fd_); }
    NotifyListener(const NotifyListener&) = delete;
    NotifyListener& operator=(const NotifyListener&) = delete;
    [[nodiscard]] bool bound() const { return bound_; }
    /// The next message within `timeout`, or nothing.
    std::optional<std::string> receive(std::chrono::milliseconds timeout) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) {
            return std::nullopt;
        }
        std::array<char, 4096> buf{};
        const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
        return n > 0 ? std::optional<std::string>(std::string(buf.data(), std::size_t(n)))
                     : std::nullopt;
    }
    /// Every message that arrives within the next `window`.
    std::vector<std::string> collect(std::chrono::milliseconds window) {
        std::vector<std::string> out;
        const auto until = std::chrono::steady_clock::now() + window;
        for (auto now = std::chrono::steady_clock::now(); now < until;
             now = std::chrono::steady_clock::now()) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now);
            if (auto m = receive(std::max(left, std::chrono::milliseconds(1)))) {
                out.push_back(*m);
            }
        }
        return out;
    }

private:
    int fd_;
    bool bound_ = false;
};

std::size_t count_pings(const std::vector<std::string>& messages) {
    return static_cast<std::size_t>(std::count(messages.begin(), messages.end(), "WATCHDOG=1"));
}

// Type=notify as systemd sees it: READY=1 within 1 s of exec although no receiver is present
// (docs/reliability.md D5), STATUS updates, WATCHDOG=1 at half of WATCHDOG_USEC while the loop
// runs and none while the process is stopped (R1), STOPPING=1 on SIGTERM and a clean exit (R3).
/// Connects and closes at once, without blocking (a full backlog: false); zstard logs both.
bool churn_once(const std::string& path) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    path.copy(addr.sun_path, sizeof(addr.sun_path) - 1);
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): the sockets API
    const bool ok = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    ::close(fd);
    return ok;
}

/// Makes the FIFO `path` and opens its read end without blocking: a reader that holds the
/// pipe open and never reads. The fd, or -1.
int open_unread_fifo(const std::string& path) {
    if (::mkfifo(path.c_str(), 0600) != 0) {
        return -1;
    }
    return ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
}

/// Connects and closes until zstard's stderr pipe (read end `reader`, never read) is full, then
/// 2000 times more; each connection logs debug lines (connected, closed) of about 100 bytes.
/// Slower builds, such as TSan's, take longer to fill it. The connections made, or -1 when the
/// pipe did not fill within 30 s.
int fill_with_log_lines(const std::string& socket, int reader) {
    int churned = 0;
    int after_full = -1;
    const auto churn_end = std::chrono::steady_clock::now() + 30s;
    while (after_full < 2000 && std::chrono::steady_clock::now() < churn_end) {
        if (!churn_once(socket)) {
            std::this_thread::sleep_for(1ms);  // backlog full: let zstard accept
            continue;
        }
        ++churned;
        if (after_full >= 0) {
            ++after_full;
        } else if (churned % 50 == 0) {
            int bytes = 0;
            if (::ioctl(reader, FIONREAD, &bytes) != 0) {
                return -1;
            }
            after_full = bytes > 60000 ? 0 : -1;
        }
    }
    return after_full >= 0 ? churned : -1;
}

/// Reads the FIFO `reader` (non-blocking) on a thread of its own until end of file (zstard, the
/// only writer, has exited) or `limit`. From the call on, the pipe never fills again, so a line
/// written after it may not be lost, however long zstard still takes with its backlog.
std::future<std::string> read_until_eof(int reader, std::chrono::milliseconds limit) {
    return std::async(std::launch::async, [reader, limit] {
        std::string out;
        std::array<char, 65536> buf{};
        const auto end = std::chrono::steady_clock::now() + limit;
        while (std::chrono::steady_clock::now() < end) {
            pollfd ready{reader, POLLIN, 0};
            if (::poll(&ready, 1, 100) <= 0) {
                continue;
            }
            const ssize_t n = ::read(reader, buf.data(), buf.size());
            if (n == 0) {
                break;  // the writer closed its end: zstard exited
            }
            if (n > 0) {
                out.append(buf.data(), static_cast<std::size_t>(n));
            }
        }
        return out;
    });
}

TEST_F(ZstardProcessTest, AStderrNobodyReadsNeverStopsTheSamples) {
    // journald stalled, or `zstard 2>&1 | less` paused: stderr is a pipe whose reader never
    // reads. Once its 64 KiB are full, a write to it blocks; the loop must not be the writer.
    const std::string fifo = dir_.file("stderr.fifo");
    const int reader = open_unread_fifo(fifo);
    ASSERT_GE(reader, 0);
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_, "--log-level", "debug"}, fifo);
    auto watcher = connect_when_ready(socket_, 5s);
    ASSERT_TRUE(watcher->connected());
    watcher->send(R"(?WATCH={"enable":true,"samples":true};)");
    ASSERT_TRUE(watcher->read_class("SAMPLE", 5s).has_value());
    const int churned = fill_with_log_lines(socket_, reader);
    ASSERT_GT(churned, 0) << "the pipe did not fill";
    // Samples go on arriving at 120 Hz, and requests are answered, while the pipe stays full.
    int samples = 0;
    const auto end = std::chrono::steady_clock::now() + 1s;
    while (std::chrono::steady_clock::now() < end) {
        const auto line = watcher->read_line(200ms);
        if (line && test::json_class(*line) == "SAMPLE") {
            ++samples;
        }
    }
    EXPECT_GT(samples, 100) << churned << " connections";
    watcher->send("?STATUS;");
    EXPECT_TRUE(watcher->read_class("STATUS", 2s).has_value());
    // Once the pipe is read again (here, then on a thread to the end), the log says how much it
    // lost, and a stop goes through the orderly shutdown with its last lines written.
    std::string written;
    std::array<char, 65536> buf{};
    for (ssize_t n = 0; (n = ::read(reader, buf.data(), buf.size())) > 0;) {
        written.append(buf.data(), static_cast<std::size_t>(n));
    }
    auto reading = read_until_eof(reader, 30s);
    {
        // Its id counts every connection zstard accepted (the churn was queued before it).
        test::SocketClient last(socket_);
        EXPECT_TRUE(last.read_class("VERSION", 5s).has_value());
    }
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(10s), 0);
    written += reading.get();
    ::close(reader);
    // Every line is either written or counted as dropped (by the full queue or by the sink):
    // the last client's id N means N - 1 connections before it, two lines each at least.
    // (One note each time stderr recovers: add them up.)
    std::size_t dropped = 0;
    int notes = 0;
    for (auto note = written.find(" log line(s) dropped"); note != std::string::npos;
         note = written.find(" log line(s) dropped", note + 1)) {
        const auto number = written.rfind("zstard: ", note);
        ASSERT_NE(number, std::string::npos) << written.substr(0, 2000);
        dropped += std::stoul(written.substr(number + 8, note - number - 8));
        ++notes;
    }
    ASSERT_GT(notes, 0) << written.substr(0, 2000);
    const std::size_t lines =
        static_cast<std::size_t>(std::count(written.begin(), written.end(), '\n'));
    std::size_t last_client = 0;
    for (std::size_t at = 0; (at = written.find("] client ", at)) != std::string::npos; ++at) {
        const std::size_t id = std::strtoul(written.c_str() + at + 9, nullptr, 10);
        if (written.compare(written.find(' ', at + 9), 11, " connected ") == 0) {
            last_client = std::max(last_client, id);
        }
    }
    EXPECT_GT(last_client, static_cast<std::size_t>(churned));
    EXPECT_GE(lines + dropped, 2 * (last_client - 1))
        << lines << " written, " << dropped << " dropped";
    EXPECT_NE(written.find("stopping"), std::string::npos)
        << written.substr(written.size() - std::min<std::size_t>(written.size(), 2000));
}

TEST_F(ZstardProcessTest, AStuckStderrDoesNotHoldUpTheExit) {
    // Lines are still queued at the stop while the log thread waits for room in a full pipe:
    // the exit writes or drops them within the sink's bound (1 s), it does not wait for stderr
    // (nor deadlock on spdlog's registry, which a queued line once asked for its pool).
    const std::string fifo = dir_.file("stderr.fifo");
    const int reader = open_unread_fifo(fifo);
    ASSERT_GE(reader, 0);
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_, "--log-level", "debug"}, fifo);
    auto watcher = connect_when_ready(socket_, 5s);
    ASSERT_TRUE(watcher->connected());
    ASSERT_GT(fill_with_log_lines(socket_, reader), 0) << "the pipe did not fill";
    // A little room: the log thread writes again, fills the pipe and waits in its poll.
    std::array<char, 8192> buf{};
    ASSERT_GT(::read(reader, buf.data(), buf.size()), 0);
    for (int i = 0; i < 200; ++i) {
        churn_once(socket_);
    }
    std::this_thread::sleep_for(100ms);
    const auto t0 = std::chrono::steady_clock::now();
    daemon.signal(SIGTERM);
    EXPECT_EQ(daemon.wait(10s), 0);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
    ::close(reader);
}

TEST_F(ZstardProcessTest, NotifiesReadyWatchdogAndStoppingLikeSystemdExpects) {
    NotifyListener notify(dir_.file("notify.sock"));
    ASSERT_TRUE(notify.bound());
    const auto exec_time = std::chrono::steady_clock::now();
    Process daemon({ZSTARD_EXE, "--device", dir_.file("no-receiver"), "--socket", socket_},
                   log_,
                   {"NOTIFY_SOCKET=" + dir_.file("notify.sock"), "WATCHDOG_USEC=400000"});
    ASSERT_TRUE(daemon.started());
    std::optional<std::string> ready;
    while (auto m = notify.receive(2s)) {
        if (m->find("READY=1") != std::string::npos) {
            ready = m;
            break;
        }
    }
    ASSERT_TRUE(ready.has_value()) << slurp(log_);
    EXPECT_LT(std::chrono::steady_clock::now() - exec_time, 1s);
    EXPECT_NE(ready->find("STATUS="), std::string::npos) << *ready;
    // Pings every 200 ms while the loop runs (the receiver is absent: nothing to stall on).
    const auto running = notify.collect(1200ms);
    EXPECT_GE(count_pings(running), 4U);
    EXPECT_LE(count_pings(running), 8U);
    // A stopped process pings no more: systemd would restart it after WatchdogSec.
    daemon.signal(SIGSTOP);
    static_cast<void>(notify.collect(50ms));  // a ping that was already in flight
    EXPECT_EQ(count_pings(notify.collect(700ms)), 0U);
    daemon.signal(SIGCONT);
    EXPECT_GE(count_pings(notify.collect(400ms)), 1U);
    daemon.signal(SIGTERM);
    std::optional<std::string> stopping;
    while (auto m = notify.receive(2s)) {
        if (m->find("STOPPING=1") != std::string::npos) {
            stopping = m;
            break;
        }
    }
    EXPECT_TRUE(stopping.has_value());
    EXPECT_EQ(daemon.wait(2s), 0) << slurp(log_);
}

TEST_F(ZstardProcessTest, SocketActivation) {
    if (!have("systemd-socket-activate")) {
        GTEST_SKIP() << "systemd-socket-activate is not installed";
    }
    Process activator({"systemd-socket-activate",
                       "-l",
                       socket_,
                       "--fdname=clients",
                       ZSTARD_EXE,
                       "--simulate",
                       "--socket",
                       dir_.file("unused.sock")},
                      log_);
    // The first connection starts zstard, which takes over the listening socket. The socket
    // file exists from bind() on, a moment before listen(): until then connect() is refused.
    auto connection = connect_when_ready(socket_, 5s);
    ASSERT_TRUE(connection->connected()) << connection->error().message();
    test::SocketClient& client = *connection;
    auto banner = client.read_line(5s);
    ASSERT_TRUE(banner.has_value()) << slurp(log_);
    EXPECT_EQ(test::json_class(*banner), "VERSION");
    EXPECT_FALSE(std::filesystem::exists(dir_.file("unused.sock")));
    activator.signal(SIGTERM);
    EXPECT_TRUE(activator.wait(3s).has_value());
}

TEST_F(ZstardProcessTest, SocketPermissionsKeepOutUsersOutsideTheGroup) {
    // /usr/bin/python3: an interpreter every user may run (not one under root's home).
    if (::geteuid() != 0 || !have("setpriv") || !std::filesystem::exists("/usr/bin/python3")) {
        GTEST_SKIP() << "needs root, setpriv and /usr/bin/python3";
    }
    Process daemon({ZSTARD_EXE, "--simulate", "--socket", socket_}, log_);
    ASSERT_TRUE(connect_when_ready(socket_, 5s)->connected()) << slurp(log_);
    struct stat st {};
    ASSERT_EQ(::stat(socket_.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0660U);
    // Exit 0: connected and got the banner; 13: EACCES on connect; anything else: a broken test.
    const std::string connect =
        "/usr/bin/python3 -c \"import socket,sys\ns=socket.socket(socket.AF_UNIX)\ntry:\n "
        "s.connect('" +
        socket_ +
        "')\nexcept PermissionError:\n sys.exit(13)\nsys.exit(0 if s.recv(64).startswith(b'{') "
        "else 2)\"";
    // nobody, without the socket's group: refused (EACCES).
    const int outsider =
        std::system(("setpriv --reuid=65534 --regid=65534 --clear-groups " + connect).c_str());
    EXPECT_EQ(WEXITSTATUS(outsider), 13);
    // nobody, with the socket's group as a supplementary group: allowed.
    const int member =
        std::system(("setpriv --reuid=65534 --regid=65534 --groups=" + std::to_string(st.st_gid) +
                     " " + connect)
                        .c_str());
    EXPECT_EQ(WEXITSTATUS(member), 0);
    // root: allowed.
    EXPECT_EQ(WEXITSTATUS(std::system(connect.c_str())), 0);
}

TEST_F(ZstardProcessTest, DrivenByTheIndependentFakeStick) {
    const std::string shared = test::shared_dir();
    const std::string zfake = shared + "/sim/zfake.py";
    const std::string raw = shared + "/datasets/replica/replica-001.raw";
    const std::string python =
        std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
    if (shared.empty() || !std::filesystem::exists(zfake) ||
        std::system((python + " -c 'import numpy' >/dev/null 2>&1").c_str()) != 0) {
        GTEST_SKIP() << "../shared/sim/zfake.py or python3-numpy is not available";
    }
    const std::string link = dir_.file("zfake");
    Process daemon({ZSTARD_EXE, "--device", link, "--socket", socket_}, log_);
    auto connection = connect_when_ready(socket_, 5s);
    ASSERT_TRUE(connection->connected()) << slurp(log_);
    test::SocketClient& client = *connection;
    client.send(R"(?WATCH={"enable":true,"path":false};)");
    const std::string fake_log = dir_.file("zfake.log");
    // zfake.py replays as fast as it can and closes the pty tail_s after its last write, which
    // discards what the daemon has not read yet: a slow (sanitizer, loaded) daemon would lose
    // the last strokes. Keep the pty open until the test is done.
    Process fake({python, zfake, "--link", link, "--raw", raw, "--tail-s", "120"}, fake_log);
    int strokes = 0;
    while (strokes < 25) {
        auto line = client.read_class("STROKE", 20s);
        if (!line) {
            client.send("?STATUS;");
            const auto status = client.read_class("STATUS", 2s);
            FAIL() << strokes << " strokes\n"
                   << slurp(log_) << "zfake.py:\n"
                   << slurp(fake_log) << "STATUS: " << status.value_or("(none)");
        }
        const auto j = json::parse(*line);
        EXPECT_FALSE(j.contains("path"));
        EXPECT_NEAR(j["distance"].get<double>(), 0.03, 0.012);  // replica strokes are ~3 cm
        ++strokes;
    }
}

}  // namespace
}  // namespace zstar
