// systemd integration without libsystemd: sd_notify(3) datagrams (READY, STOPPING, STATUS,
// WATCHDOG) and socket activation (sd_listen_fds(3): LISTEN_PID, LISTEN_FDS, LISTEN_FDNAMES).
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace zstar::daemon {

/// Sends state to $NOTIFY_SOCKET (path or abstract "@name"). Without NOTIFY_SOCKET every call
/// is a no-op returning false. Never throws; failures are returned.
class Notifier {
public:
    Notifier();  ///< reads NOTIFY_SOCKET and WATCHDOG_USEC/WATCHDOG_PID from the environment
    ~Notifier();
    Notifier(const Notifier&) = delete;
    Notifier& operator=(const Notifier&) = delete;

    bool notify(std::string_view state) noexcept;  ///< e.g. "READY=1\nSTATUS=waiting for device"
    bool ready(std::string_view status = {}) noexcept;
    bool stopping() noexcept;
    bool status(std::string_view text) noexcept;
    bool watchdog() noexcept;  ///< WATCHDOG=1

    [[nodiscard]] bool enabled() const noexcept { return fd_ >= 0; }
    /// The watchdog interval systemd expects pings within (WATCHDOG_USEC for this pid), if any.
    [[nodiscard]] std::optional<std::chrono::microseconds> watchdog_interval() const noexcept {
        return watchdog_;
    }

private:
    int fd_ = -1;
    std::string address_;
    std::optional<std::chrono::microseconds> watchdog_;
};

struct ListenFd {
    int fd = -1;
    std::string name;  ///< from LISTEN_FDNAMES ("" if not given)
};

/// The sockets passed by systemd (fds 3 .. 3+N-1) if LISTEN_PID is this process; empty
/// otherwise. Clears the variables (unset_environment) so children do not inherit them, and sets
/// FD_CLOEXEC on the fds.
std::vector<ListenFd> listen_fds(bool unset_environment = true);

}  // namespace zstar::daemon
