// What the programs that run the built zstard share (zstar-bench-daemon, zstar-soak): starting
// it, reading its CPU, memory and descriptors from /proc, connecting Unix-socket clients.
// Header-only: each program is one translation unit.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <arpa/inet.h>
#include <netinet/in.h>

extern char** environ;

namespace zstar::bench {

inline double now_s() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

/// A TCP port that was free a moment ago (the daemon binds it next).
inline std::uint16_t free_port() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    return ntohs(a.sin_port);
}

/// A connected AF_UNIX stream socket (close-on-exec), or -1 with errno set.
inline int connect_unix(const std::string& path, int receive_buffer = 0) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -1;
    }
    if (receive_buffer > 0) {
        ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    }
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        const int err = errno;
        ::close(fd);
        errno = err;
        return -1;
    }
    return fd;
}

/// Writes all of `text` to a blocking socket (MSG_NOSIGNAL: a closed peer gives false, never
/// SIGPIPE).
inline bool send_all(int fd, const std::string& text) {
    std::size_t done = 0;
    while (done < text.size()) {
        const ssize_t n = ::send(fd, text.data() + done, text.size() - done, MSG_NOSIGNAL);
        if (n <= 0) {
            if (n < 0 && errno == EINTR) {
                continue;
            }
            return false;
        }
        done += static_cast<std::size_t>(n);
    }
    return true;
}

/// CPU time of every thread of `pid`, from schedstat (nanoseconds; /proc/PID/stat counts in
/// 10 ms ticks, too coarse for a daemon that uses a few ms per second).
inline double cpu_seconds(pid_t pid) {
    const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
    std::error_code ec;
    double total = 0;
    for (const auto& task : std::filesystem::directory_iterator(tasks, ec)) {
        std::ifstream in(task.path() / "schedstat");
        unsigned long long on_cpu_ns = 0;
        if (in >> on_cpu_ns) {
            total += static_cast<double>(on_cpu_ns) * 1e-9;
        }
    }
    return total;
}

/// Open descriptors of `pid` (-1 if it cannot be read).
inline int fd_count(pid_t pid) {
    std::error_code ec;
    std::filesystem::directory_iterator it("/proc/" + std::to_string(pid) + "/fd", ec);
    if (ec) {
        return -1;
    }
    int n = 0;
    for (; it != std::filesystem::directory_iterator(); it.increment(ec)) {
        if (ec) {
            return -1;
        }
        ++n;
    }
    return n;
}

struct ProcStats {
    double cpu_s = 0;
    long rss_kib = 0;
    long hwm_kib = 0;  ///< peak RSS since the process started
};

inline ProcStats proc_stats(pid_t pid) {
    ProcStats s;
    s.cpu_s = cpu_seconds(pid);
    std::ifstream status("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(status, line)) {
        if (line.rfind("VmRSS:", 0) == 0) {
            s.rss_kib = std::stol(line.substr(6));
        } else if (line.rfind("VmHWM:", 0) == 0) {
            s.hwm_kib = std::stol(line.substr(6));
        }
    }
    return s;
}

struct DaemonLaunch {
    std::string exe;
    std::string device;
    std::string socket;
    std::uint16_t igtl_port = 0;  ///< 0: OpenIGTLink off
    std::string config;           ///< --config FILE, if not empty
    std::string log_level = "warn";
    std::string log_file;  ///< stdout and stderr go here, if not empty (else inherited)
};

/// Starts zstard and waits (up to 5 s) for its socket. Exits the program if it cannot start.
inline pid_t spawn_daemon(const DaemonLaunch& d) {
    std::vector<std::string> argv{
        d.exe, "--device", d.device, "--socket", d.socket, "--log-level", d.log_level};
    if (d.igtl_port != 0) {
        argv.insert(argv.end(), {"--igtl-port", std::to_string(d.igtl_port)});
    }
    if (!d.config.empty()) {
        argv.insert(argv.end(), {"--config", d.config});
    }
    std::vector<char*> args;
    for (auto& a : argv) {
        args.push_back(a.data());
    }
    args.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    if (!d.log_file.empty()) {
        posix_spawn_file_actions_addopen(
            &actions, 1, d.log_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
        posix_spawn_file_actions_adddup2(&actions, 1, 2);
    }
    pid_t pid = -1;
    const int rc = ::posix_spawn(&pid, d.exe.c_str(), &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) {
        std::fprintf(stderr, "posix_spawn %s: %s\n", d.exe.c_str(), std::strerror(rc));
        std::exit(2);
    }
    for (int i = 0; i < 500 && ::access(d.socket.c_str(), F_OK) != 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return pid;
}

/// The older form: the daemon on `device` and `socket`, warnings only, output inherited.
inline pid_t spawn_daemon(const std::string& exe,
                          const std::string& device,
                          const std::string& socket,
                          std::uint16_t igtl_port = 0) {
    DaemonLaunch d;
    d.exe = exe;
    d.device = device;
    d.socket = socket;
    d.igtl_port = igtl_port;
    return spawn_daemon(d);
}

/// Stops a daemon started by spawn_daemon (SIGTERM) and reaps it.
inline void stop_daemon(pid_t pid) {
    ::kill(pid, SIGTERM);
    int status = 0;
    ::waitpid(pid, &status, 0);
}

}  // namespace zstar::bench
