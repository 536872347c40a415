// zstard: parse flags and configuration, set up logging, run the Service on one event loop;
// signals: every terminating one stops in order, SIGHUP reloads, SIGUSR1/SIGUSR2 log a status.
#include <algorithm>
#include <charconv>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <sys/mman.h>

#include <CLI/CLI.hpp>

#include "cli.hpp"
#include "config.hpp"
#include "logging.hpp"
#include "sd_notify.hpp"
#include "service.hpp"

namespace {

using namespace zstar::daemon;

/// Signals whose default action would end the process without cleanup: each goes through the
/// same orderly stop (clients told, recording flushed, socket file removed). SIGQUIT too: it
/// is an operator's request to stop, not a fault.
constexpr int kStopSignals[] = {
    SIGINT, SIGTERM, SIGQUIT, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU, SIGIO, SIGPWR};

std::string join(const std::vector<std::string>& items) {
    std::string out;
    for (const auto& item : items) {
        out += (out.empty() ? "" : ", ") + item;
    }
    return out;
}

/// SIGHUP: reads the command line and the configuration file again (flags still win), applies
/// what can change while running and names what needs a restart. A bad file changes nothing.
void reload(
    int argc, char** argv, DaemonSettings& current, Service& service, const ServiceLoggers& log) {
    int code = 0;
    std::optional<DaemonSettings> fresh;
    try {
        fresh = parse_command_line(argc, argv, code);
    } catch (const std::exception& e) {
        log.daemon->error("SIGHUP: configuration not reloaded ({}); the running one stays",
                          e.what());
        return;
    }
    if (!fresh) {
        log.daemon->error(
            "SIGHUP: the command line no longer parses; the running configuration stays");
        return;
    }
    std::set<std::string> keys;
    for (const auto& [key, entry] : current.config.entries) {
        keys.insert(key);
    }
    for (const auto& [key, entry] : fresh->config.entries) {
        keys.insert(key);
    }
    std::vector<std::string> applied;
    std::vector<std::string> restart;
    for (const std::string& key : keys) {
        const auto a = current.config.entries.find(key);
        const auto b = fresh->config.entries.find(key);
        const bool same = a != current.config.entries.end() && b != fresh->config.entries.end() &&
                          a->second.value == b->second.value;
        if (same) {
            continue;
        }
        (key == "daemon.log_level" ? applied : restart).push_back(key);
    }
    if (fresh->log_level != current.log_level) {
        set_log_level(fresh->log_level);
        log.daemon->info("log level now {}", fresh->log_level);
    }
    const bool recording = service.reopen_recording();
    log.daemon->info(
        "SIGHUP: {} re-read: {}{}{}",
        current.config_path.empty() ? std::string("command line") : current.config_path,
        applied.empty() && restart.empty()
            ? std::string("no changes")
            : "applied: " + (applied.empty() ? std::string("none") : join(applied)),
        restart.empty() ? std::string() : "; needs a restart: " + join(restart),
        recording ? "; recording reopened" : "");
    current.config = std::move(fresh->config);
    current.log_level = fresh->log_level;
}

/// Unmaps the file pages that start-up left mapped; returns the KiB that were resident. The kernel
/// maps a file's pages 64 KiB around each page fault (fault-around), so parsing the command line
/// and the configuration, setting up the loggers and starting the service leave most of libstdc++,
/// libc, libm, spdlog and zstard's own code resident (5.8 MiB of RSS), though the event loop runs
/// a fraction of it: about 3 MiB map back. Only private, non-writable file mappings holding no
/// private copy of a page (smaps Anonymous: 0) are released: their pages come back unchanged
/// from the page cache on the next touch (a minor fault; other processes keep them mapped).
/// Relocated pages (RELRO) are private copies and stay.
std::size_t release_start_up_pages() noexcept {
    std::FILE* smaps = std::fopen("/proc/self/smaps", "re");
    if (smaps == nullptr) {
        return 0;
    }
    char* line = nullptr;
    std::size_t capacity = 0;
    std::uintptr_t start = 0;
    std::uintptr_t end = 0;
    bool candidate = false;  // the mapping above is a private, read-only file mapping
    std::size_t resident_kib = 0;
    std::size_t released_kib = 0;
    while (::getline(&line, &capacity, smaps) > 0) {
        const std::string_view text(line);
        const auto dash = text.find('-');
        const auto space = text.find(' ');
        std::uintptr_t a = 0;
        std::uintptr_t b = 0;
        if (dash < space && space != std::string_view::npos &&
            std::from_chars(text.data(), text.data() + dash, a, 16).ptr == text.data() + dash &&
            std::from_chars(text.data() + dash + 1, text.data() + space, b, 16).ptr ==
                text.data() + space) {
            // "start-end perms offset dev inode path": a new mapping
            const std::string_view perms = text.substr(space + 1, 4);
            start = a;
            end = b;
            candidate = perms.size() == 4 && perms[1] != 'w' && perms[3] == 'p' &&
                        text.find('/', space) != std::string_view::npos;
            resident_kib = 0;
            continue;
        }
        if (!candidate) {
            continue;
        }
        const auto kib = [&text] {
            std::size_t value = 1;  // unreadable: treated as "has private pages"
            if (const auto digits = text.find_first_of("0123456789");
                digits != std::string_view::npos) {
                std::from_chars(text.data() + digits, text.data() + text.size(), value);
            }
            return value;
        };
        if (text.starts_with("Rss:")) {
            resident_kib = kib();
        } else if (text.starts_with("Anonymous:")) {
            candidate = false;
            if (kib() == 0 &&
                // NOLINTNEXTLINE(performance-no-int-to-ptr): an address read from smaps
                ::madvise(reinterpret_cast<void*>(start), end - start, MADV_DONTNEED) == 0) {
                released_kib += resident_kib;
            }
        }
    }
    std::free(line);  // NOLINT(cppcoreguidelines-no-malloc): getline's buffer
    std::fclose(smaps);
    return released_kib;
}

}  // namespace

int main(int argc, char** argv) {
    int exit_code = 0;
    std::optional<DaemonSettings> settings;
    try {
        settings = parse_command_line(argc, argv, exit_code);
        if (!settings) {
            return exit_code;  // --help, --version, or CLI11 printed the error (64)
        }
    } catch (const std::exception& e) {
        std::cerr << "zstard: " << e.what() << "\n";
        return kExitConfig;
    }
    // A client that disconnects mid-write must never kill the daemon; a file over RLIMIT_FSIZE
    // must fail the write (the recording stops cleanly), not kill it.
    std::signal(SIGPIPE, SIG_IGN);
    std::signal(SIGXFSZ, SIG_IGN);
    try {
        // Destroyed last: the log thread writes the lines still queued by the service.
        struct LogDrain {
            LogDrain() = default;
            LogDrain(const LogDrain&) = delete;
            LogDrain& operator=(const LogDrain&) = delete;
            ~LogDrain() { stop_logging(); }
        } const drain;
        const ServiceLoggers loggers{make_logger("daemon", settings->log_level),
                                     make_logger("driver", settings->log_level),
                                     make_logger("clients", settings->log_level),
                                     make_logger("igtl", settings->log_level)};
        // Socket activation: systemd hands over the listening socket ("clients"). Read before
        // any thread starts (getenv/unsetenv).
        const auto fds = listen_fds();
        // "igtl" (zstard-igtl.socket): OpenIGTLink on a TCP socket systemd bound, so the unit
        // keeps PrivateNetwork=yes.
        for (const ListenFd& fd : fds) {
            if (fd.name == "igtl") {
                settings->service.igtl.listen_fd = fd.fd;
            } else if ((fd.name.empty() || fd.name == "clients") &&
                       settings->service.clients.listen_fd < 0) {
                settings->service.clients.listen_fd = fd.fd;
            }
        }
        if (!fds.empty() && settings->service.clients.listen_fd < 0) {
            std::cerr << "zstard: socket activation passed " << fds.size()
                      << " socket(s) but none named 'clients' (FileDescriptorName=clients)\n";
            return kExitConfig;
        }
        boost::asio::io_context io;
        // Signals are caught from here on: before the service exists, the defaults (stop at
        // once) are right, since there is nothing to clean up yet.
        boost::asio::signal_set stop_signals(io);
        for (const int sig : kStopSignals) {
            stop_signals.add(sig);
        }
        boost::asio::signal_set control_signals(io, SIGHUP, SIGUSR1, SIGUSR2);
        Notifier notifier;
        Service service(io, settings->service, notifier, loggers);
        boost::asio::steady_timer stop_bound(io);
        stop_signals.async_wait([&](const boost::system::error_code& ec, int signal) {
            if (ec) {
                return;
            }
            loggers.daemon->info("signal {} ({}): stopping", signal, sigabbrev_np(signal));
            control_signals.cancel();
            service.stop();
            // Clients get their last lines while the loop runs on; 300 ms bounds the wait so a
            // client that does not read cannot delay the exit.
            stop_bound.expires_after(std::chrono::milliseconds(300));
            stop_bound.async_wait([&](const boost::system::error_code&) { io.stop(); });
        });
        std::function<void(const boost::system::error_code&, int)> on_control =
            [&](const boost::system::error_code& ec, int signal) {
                if (ec) {
                    return;
                }
                if (signal == SIGHUP) {
                    reload(argc, argv, *settings, service, loggers);
                } else {
                    loggers.daemon->info("{}", service.status_summary());
                }
                control_signals.async_wait(on_control);
            };
        control_signals.async_wait(on_control);
        service.start();
        // Once the link is up (the handshake takes well under a second), the start-up code's
        // pages go; what the loop runs maps back (RSS 7.2 -> 4.5 MiB at 1 sensor, README).
        boost::asio::steady_timer trim(io);
        trim.expires_after(std::chrono::seconds(10));
        trim.async_wait([&loggers](const boost::system::error_code& ec) {
            if (!ec) {
                loggers.daemon->debug("unmapped {} KiB of start-up file pages",
                                      release_start_up_pages());
            }
        });
        io.run();
        return EXIT_SUCCESS;
    } catch (const ConfigError& e) {
        std::cerr << "zstard: " << e.what() << "\n";
        return kExitConfig;
    } catch (const std::exception& e) {
        std::cerr << "zstard: " << e.what() << "\n";
        return EXIT_FAILURE;
    }
}
