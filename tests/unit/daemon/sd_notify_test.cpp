// sd_notify(3) and sd_listen_fds(3) against real sockets: a datagram socket (path and abstract)
// stands in for systemd's notification socket; forked children receive fds 3.. as systemd
// passes them.
#include "sd_notify.hpp"

#include <array>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "test_util.hpp"

namespace zstar::daemon {
namespace {

/// Sets (or unsets, with nullopt) environment variables for one test; restores them after.
class ScopedEnv {
public:
    ScopedEnv() = default;
    ~ScopedEnv() {
        for (const auto& [name, value] : saved_) {
            if (value.has_value()) {
                ::setenv(name.c_str(), value->c_str(), 1);
            } else {
                ::unsetenv(name.c_str());
            }
        }
    }
    ScopedEnv(const ScopedEnv&) = delete;
    ScopedEnv& operator=(const ScopedEnv&) = delete;

    void set(const std::string& name, const std::optional<std::string>& value) {
        const char* old = std::getenv(name.c_str());
        saved_.emplace_back(name, old == nullptr ? std::nullopt : std::optional<std::string>(old));
        if (value.has_value()) {
            ::setenv(name.c_str(), value->c_str(), 1);
        } else {
            ::unsetenv(name.c_str());
        }
    }

private:
    std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

/// Clears every variable the code under test reads.
void clear_systemd_env(ScopedEnv& env) {
    for (const char* name : {"NOTIFY_SOCKET",
                             "WATCHDOG_USEC",
                             "WATCHDOG_PID",
                             "LISTEN_PID",
                             "LISTEN_FDS",
                             "LISTEN_FDNAMES"}) {
        env.set(name, std::nullopt);
    }
}

/// A bound SOCK_DGRAM socket playing systemd's notification socket.
class NotifyReceiver {
public:
    /// `address`: a filesystem path, or "@name" for the abstract namespace.
    explicit NotifyReceiver(const std::string& address) {
        fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        EXPECT_GE(fd_, 0) << std::strerror(errno);
        sockaddr_un sa{};
        sa.sun_family = AF_UNIX;
        std::memcpy(sa.sun_path, address.data(), address.size());
        std::size_t len = address.size();
        if (address.front() == '@') {
            sa.sun_path[0] = '\0';
        } else {
            len += 1;
        }
        const auto sl = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + len);
        bound_ = ::bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sl) == 0;
        EXPECT_TRUE(bound_) << address << ": " << std::strerror(errno);
    }
    ~NotifyReceiver() {
        if (fd_ >= 0) {
            ::close(fd_);
        }
    }
    NotifyReceiver(const NotifyReceiver&) = delete;
    NotifyReceiver& operator=(const NotifyReceiver&) = delete;

    /// The next datagram, or nullopt after 2 s.
    std::optional<std::string> receive() const {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 2000) != 1) {
            return std::nullopt;
        }
        std::array<char, 4096> buf{};
        const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
        if (n < 0) {
            return std::nullopt;
        }
        return std::string(buf.data(), static_cast<std::size_t>(n));
    }
    /// True if a datagram is waiting.
    [[nodiscard]] bool pending() const {
        pollfd p{fd_, POLLIN, 0};
        return ::poll(&p, 1, 0) == 1;
    }

private:
    int fd_ = -1;
    bool bound_ = false;
};

TEST(SdNotifyTest, SendsExactDatagramsToAPathSocket) {
    ScopedEnv env;
    clear_systemd_env(env);
    const test::TempDir dir;
    const std::string path = dir.file("notify");
    const NotifyReceiver rx(path);
    env.set("NOTIFY_SOCKET", path);

    Notifier n;
    ASSERT_TRUE(n.enabled());
    EXPECT_FALSE(n.watchdog_interval().has_value());

    EXPECT_TRUE(n.ready("waiting for device"));
    EXPECT_EQ(rx.receive(), "READY=1\nSTATUS=waiting for device");
    EXPECT_TRUE(n.ready());
    EXPECT_EQ(rx.receive(), "READY=1");
    EXPECT_TRUE(n.status("device present: /dev/zstar3"));
    EXPECT_EQ(rx.receive(), "STATUS=device present: /dev/zstar3");
    EXPECT_TRUE(n.watchdog());
    EXPECT_EQ(rx.receive(), "WATCHDOG=1");
    EXPECT_TRUE(n.stopping());
    EXPECT_EQ(rx.receive(), "STOPPING=1");
    EXPECT_TRUE(n.notify("RELOADING=1\nSTATUS=reload"));
    EXPECT_EQ(rx.receive(), "RELOADING=1\nSTATUS=reload");
    EXPECT_FALSE(rx.pending());
}

TEST(SdNotifyTest, SendsToAnAbstractSocket) {
    ScopedEnv env;
    clear_systemd_env(env);
    const std::string name = "@zstar-sd-notify-test-" + std::to_string(::getpid());
    const NotifyReceiver rx(name);
    env.set("NOTIFY_SOCKET", name);

    Notifier n;
    ASSERT_TRUE(n.enabled());
    EXPECT_TRUE(n.ready("abstract"));
    EXPECT_EQ(rx.receive(), "READY=1\nSTATUS=abstract");
}

TEST(SdNotifyTest, NoNotifySocketIsANoOp) {
    ScopedEnv env;
    clear_systemd_env(env);
    Notifier n;
    EXPECT_FALSE(n.enabled());
    EXPECT_FALSE(n.ready("x"));
    EXPECT_FALSE(n.status("x"));
    EXPECT_FALSE(n.watchdog());
    EXPECT_FALSE(n.stopping());
    EXPECT_FALSE(n.notify("READY=1"));
}

TEST(SdNotifyTest, UnusableAddressesAreIgnored) {
    ScopedEnv env;
    clear_systemd_env(env);
    for (const std::string& bad :
         {std::string("relative/path"), std::string("@"), "/" + std::string(200, 'x')}) {
        env.set("NOTIFY_SOCKET", bad);
        Notifier n;
        EXPECT_FALSE(n.enabled()) << bad;
        EXPECT_FALSE(n.ready()) << bad;
    }
}

TEST(SdNotifyTest, SendToAVanishedSocketFailsWithoutThrowing) {
    ScopedEnv env;
    clear_systemd_env(env);
    const test::TempDir dir;
    const std::string path = dir.file("gone");
    env.set("NOTIFY_SOCKET", path);  // nothing bound there
    Notifier n;
    ASSERT_TRUE(n.enabled());
    EXPECT_FALSE(n.ready("x"));
    EXPECT_FALSE(n.watchdog());
}

TEST(SdNotifyTest, WatchdogIntervalForThisProcess) {
    ScopedEnv env;
    clear_systemd_env(env);
    env.set("WATCHDOG_USEC", "3000000");
    {
        const Notifier n;  // no WATCHDOG_PID: applies to us
        ASSERT_TRUE(n.watchdog_interval().has_value());
        EXPECT_EQ(*n.watchdog_interval(), std::chrono::seconds(3));
    }
    env.set("WATCHDOG_PID", std::to_string(::getpid()));
    {
        const Notifier n;
        ASSERT_TRUE(n.watchdog_interval().has_value());
        EXPECT_EQ(*n.watchdog_interval(), std::chrono::microseconds(3'000'000));
    }
}

TEST(SdNotifyTest, WatchdogForAnotherProcessIsIgnored) {
    ScopedEnv env;
    clear_systemd_env(env);
    env.set("WATCHDOG_USEC", "3000000");
    env.set("WATCHDOG_PID", std::to_string(::getppid()));
    const Notifier n;
    EXPECT_FALSE(n.watchdog_interval().has_value());
}

TEST(SdNotifyTest, MalformedWatchdogValuesAreIgnored) {
    ScopedEnv env;
    clear_systemd_env(env);
    for (const char* usec : {"", "0", "-5", "12abc", " 5", "99999999999999999999999"}) {
        env.set("WATCHDOG_USEC", std::string(usec));
        const Notifier n;
        EXPECT_FALSE(n.watchdog_interval().has_value()) << "'" << usec << "'";
    }
    env.set("WATCHDOG_USEC", "1000");
    env.set("WATCHDOG_PID", "notapid");
    const Notifier n;
    EXPECT_FALSE(n.watchdog_interval().has_value());
}

TEST(SdListenFdsTest, PidMismatchGivesNothingAndClearsTheVariables) {
    ScopedEnv env;
    clear_systemd_env(env);
    env.set("LISTEN_PID", std::to_string(::getppid()));
    env.set("LISTEN_FDS", "1");
    env.set("LISTEN_FDNAMES", "clients");
    EXPECT_TRUE(listen_fds().empty());
    EXPECT_EQ(std::getenv("LISTEN_PID"), nullptr);
    EXPECT_EQ(std::getenv("LISTEN_FDS"), nullptr);
    EXPECT_EQ(std::getenv("LISTEN_FDNAMES"), nullptr);
}

TEST(SdListenFdsTest, NoVariablesGivesNothing) {
    ScopedEnv env;
    clear_systemd_env(env);
    EXPECT_TRUE(listen_fds(false).empty());
}

TEST(SdListenFdsTest, KeepsTheVariablesWhenAsked) {
    ScopedEnv env;
    clear_systemd_env(env);
    env.set("LISTEN_PID", "1");
    env.set("LISTEN_FDS", "1");
    EXPECT_TRUE(listen_fds(false).empty());
    EXPECT_NE(std::getenv("LISTEN_FDS"), nullptr);
}

/// Runs `body` in a forked child whose fds 3..3+n-1 are fresh sockets without FD_CLOEXEC (as
/// systemd passes them) and whose LISTEN_PID is its own pid. The child's exit code is the number
/// of failed checks; gtest macros are not used in the child.
int run_in_child(int nfds,
                 const std::optional<std::string>& names,
                 const std::function<int()>& body) {
    const pid_t pid = ::fork();
    if (pid < 0) {
        return -1;
    }
    if (pid == 0) {
        // Make every socket far above the passed range first, then dup2 them into 3.. (dup2
        // clears FD_CLOEXEC, as for an inherited fd), whatever the test runner had open there.
        // No heap use in the child (it leaves by _exit; valgrind would report the buffer).
        std::array<int, 8> high{};
        if (nfds < 0 || nfds > static_cast<int>(high.size())) {
            ::_exit(99);
        }
        for (int i = 0; i < nfds; ++i) {
            std::array<int, 2> sv{};
            if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv.data()) != 0) {
                ::_exit(100);
            }
            const int a = ::fcntl(sv[0], F_DUPFD_CLOEXEC, 200);
            const int b = ::fcntl(sv[1], F_DUPFD_CLOEXEC, 200);  // the peer stays open
            if (a < 0 || b < 0) {
                ::_exit(101);
            }
            ::close(sv[0]);
            ::close(sv[1]);
            high[static_cast<std::size_t>(i)] = a;
        }
        for (int i = 0; i < nfds; ++i) {
            if (::dup2(high[static_cast<std::size_t>(i)], 3 + i) != 3 + i) {
                ::_exit(102);
            }
            ::close(high[static_cast<std::size_t>(i)]);
        }
        ::setenv("LISTEN_PID", std::to_string(::getpid()).c_str(), 1);
        ::setenv("LISTEN_FDS", std::to_string(nfds).c_str(), 1);
        if (names.has_value()) {
            ::setenv("LISTEN_FDNAMES", names->c_str(), 1);
        } else {
            ::unsetenv("LISTEN_FDNAMES");
        }
        ::_exit(body());
    }
    int status = 0;
    if (::waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) {
        return -2;
    }
    return WEXITSTATUS(status);
}

bool is_socket_with_cloexec(int fd) {
    int type = 0;
    socklen_t len = sizeof type;
    const int flags = ::fcntl(fd, F_GETFD);
    return ::getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &len) == 0 && type == SOCK_STREAM &&
           flags >= 0 && (flags & FD_CLOEXEC) != 0;
}

TEST(SdListenFdsTest, NamedFdsInAChild) {
    const int rc = run_in_child(2, std::string("clients:tcp"), [] {
        int failures = 0;
        const auto fds = listen_fds();
        if (fds.size() != 2) {
            return 50;
        }
        failures += fds[0].fd == 3 ? 0 : 1;
        failures += fds[0].name == "clients" ? 0 : 1;
        failures += fds[1].fd == 4 ? 0 : 1;
        failures += fds[1].name == "tcp" ? 0 : 1;
        failures += is_socket_with_cloexec(3) ? 0 : 1;
        failures += is_socket_with_cloexec(4) ? 0 : 1;
        failures += std::getenv("LISTEN_PID") == nullptr ? 0 : 1;
        failures += std::getenv("LISTEN_FDS") == nullptr ? 0 : 1;
        failures += std::getenv("LISTEN_FDNAMES") == nullptr ? 0 : 1;
        return failures;
    });
    EXPECT_EQ(rc, 0);
}

TEST(SdListenFdsTest, MissingOrShortNamesAreEmpty) {
    EXPECT_EQ(run_in_child(1,
                           std::nullopt,
                           [] {
                               const auto fds = listen_fds(false);
                               return fds.size() == 1 && fds[0].fd == 3 && fds[0].name.empty() &&
                                              std::getenv("LISTEN_FDS") != nullptr
                                          ? 0
                                          : 1;
                           }),
              0);
    EXPECT_EQ(run_in_child(3,
                           std::string("clients"),
                           [] {
                               const auto fds = listen_fds();
                               return fds.size() == 3 && fds[0].name == "clients" &&
                                              fds[1].name.empty() && fds[2].name.empty()
                                          ? 0
                                          : 1;
                           }),
              0);
    EXPECT_EQ(run_in_child(2,
                           std::string(":tcp"),
                           [] {
                               const auto fds = listen_fds();
                               return fds.size() == 2 && fds[0].name.empty() && fds[1].name == "tcp"
                                          ? 0
                                          : 1;
                           }),
              0);
}

TEST(SdListenFdsTest, BadCountsGiveNothing) {
    for (const char* count : {"0", "-1", "abc", "2x"}) {
        const int rc = run_in_child(1, std::string("clients"), [count] {
            ::setenv("LISTEN_FDS", count, 1);
            return listen_fds().empty() ? 0 : 1;
        });
        EXPECT_EQ(rc, 0) << count;
    }
}

}  // namespace
}  // namespace zstar::daemon
