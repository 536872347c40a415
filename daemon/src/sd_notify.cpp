// sd_notify(3) and sd_listen_fds(3) without libsystemd: the wire protocol is small and stable
// (one AF_UNIX datagram per state change; inherited fds from 3 with LISTEN_* variables).
#include "sd_notify.hpp"

#include <cerrno>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace zstar::daemon {
namespace {

constexpr int kListenFdsStart = 3;  // SD_LISTEN_FDS_START

/// A non-negative decimal integer filling all of `text` (no sign, no spaces), or nullopt.
template <typename T>
std::optional<T> parse_unsigned(std::string_view text) {
    if (text.empty() || text.front() < '0' || text.front() > '9') {
        return std::nullopt;
    }
    T value{};
    const auto* first = text.data();
    const auto* last = first + text.size();
    const auto [ptr, ec] = std::from_chars(first, last, value);
    if (ec != std::errc() || ptr != last) {
        return std::nullopt;
    }
    return value;
}

std::string_view env(const char* name) {
    const char* v = std::getenv(name);
    return v == nullptr ? std::string_view{} : std::string_view{v};
}

/// Builds the sockaddr for NOTIFY_SOCKET: an absolute path, or "@name" for the abstract
/// namespace (leading NUL, no terminator counted). False if the address cannot be used.
bool make_address(const std::string& address, sockaddr_un& sa, socklen_t& len) {
    std::memset(&sa, 0, sizeof sa);
    sa.sun_family = AF_UNIX;
    if (address.size() < 2 || (address.front() != '/' && address.front() != '@')) {
        return false;
    }
    if (address.size() > sizeof sa.sun_path - (address.front() == '/' ? 1 : 0)) {
        return false;  // too long (a path needs its NUL)
    }
    std::memcpy(sa.sun_path, address.data(), address.size());
    if (address.front() == '@') {
        sa.sun_path[0] = '\0';
    }
    const std::size_t path_len = address.size() + (address.front() == '/' ? 1 : 0);
    len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + path_len);
    return true;
}

}  // namespace

Notifier::Notifier() {
    try {
        const std::string_view addr = env("NOTIFY_SOCKET");
        if (!addr.empty()) {
            sockaddr_un sa{};
            socklen_t len = 0;
            address_.assign(addr);
            if (make_address(address_, sa, len)) {
                fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
            } else {
                address_.clear();
            }
        }

        // WATCHDOG_USEC applies to us only if WATCHDOG_PID is unset or names this process.
        const std::string_view usec = env("WATCHDOG_USEC");
        const std::string_view wpid = env("WATCHDOG_PID");
        bool for_us = true;
        if (!wpid.empty()) {
            const auto pid = parse_unsigned<long long>(wpid);
            for_us = pid.has_value() && *pid == static_cast<long long>(::getpid());
        }
        if (for_us) {
            const auto us = parse_unsigned<std::uint64_t>(usec);
            constexpr auto kMax = static_cast<std::uint64_t>(
                std::numeric_limits<std::chrono::microseconds::rep>::max());
            if (us.has_value() && *us > 0 && *us <= kMax) {
                watchdog_ =
                    std::chrono::microseconds(static_cast<std::chrono::microseconds::rep>(*us));
            }
        }
    } catch (...) {
        // Only std::string allocation can throw here; degrade to "not under systemd".
        if (fd_ >= 0) {
            ::close(fd_);
            fd_ = -1;
        }
        address_.clear();
        watchdog_.reset();
    }
}

Notifier::~Notifier() {
    if (fd_ >= 0) {
        ::close(fd_);
    }
}

bool Notifier::notify(std::string_view state) noexcept {
    if (fd_ < 0 || state.empty()) {
        return false;
    }
    sockaddr_un sa{};
    socklen_t len = 0;
    if (!make_address(address_, sa, len)) {
        return false;
    }
    for (;;) {
        const ssize_t n = ::sendto(fd_,
                                   state.data(),
                                   state.size(),
                                   MSG_NOSIGNAL,
                                   reinterpret_cast<const sockaddr*>(&sa),
                                   len);
        if (n >= 0) {
            return static_cast<std::size_t>(n) == state.size();
        }
        if (errno != EINTR) {
            return false;
        }
    }
}

bool Notifier::ready(std::string_view status) noexcept {
    if (status.empty()) {
        return notify("READY=1");
    }
    try {
        std::string msg = "READY=1\nSTATUS=";
        msg.append(status);
        return notify(msg);
    } catch (...) {
        return notify("READY=1");
    }
}

bool Notifier::stopping() noexcept {
    return notify("STOPPING=1");
}

bool Notifier::status(std::string_view text) noexcept {
    try {
        std::string msg = "STATUS=";
        msg.append(text);
        return notify(msg);
    } catch (...) {
        return false;
    }
}

bool Notifier::watchdog() noexcept {
    return notify("WATCHDOG=1");
}

std::vector<ListenFd> listen_fds(bool unset_environment) {
    std::vector<ListenFd> out;
    const auto pid = parse_unsigned<long long>(env("LISTEN_PID"));
    const auto count = parse_unsigned<int>(env("LISTEN_FDS"));
    const std::string_view names = env("LISTEN_FDNAMES");

    if (pid.has_value() && *pid == static_cast<long long>(::getpid()) && count.has_value() &&
        *count > 0 && *count <= std::numeric_limits<int>::max() - kListenFdsStart) {
        out.reserve(static_cast<std::size_t>(*count));
        std::size_t pos = 0;
        for (int i = 0; i < *count; ++i) {
            ListenFd lf;
            lf.fd = kListenFdsStart + i;
            if (pos <= names.size() && !names.empty()) {
                const std::size_t colon = names.find(':', pos);
                const std::size_t end = colon == std::string_view::npos ? names.size() : colon;
                lf.name.assign(names.substr(pos, end - pos));
                pos = colon == std::string_view::npos ? names.size() + 1 : colon + 1;
            }
            const int flags = ::fcntl(lf.fd, F_GETFD);
            if (flags < 0) {
                continue;  // not open: systemd would never do this; skip rather than hand out junk
            }
            if ((flags & FD_CLOEXEC) == 0) {
                ::fcntl(lf.fd, F_SETFD, flags | FD_CLOEXEC);
            }
            out.push_back(std::move(lf));
        }
    }
    if (unset_environment) {
        ::unsetenv("LISTEN_PID");
        ::unsetenv("LISTEN_FDS");
        ::unsetenv("LISTEN_FDNAMES");
    }
    return out;
}

}  // namespace zstar::daemon
