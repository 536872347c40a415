// zstard: parse flags and configuration, set up logging, run the Service on one event loop.
#include <csignal>
#include <cstdlib>
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli.hpp"
#include "config.hpp"
#include "logging.hpp"
#include "sd_notify.hpp"
#include "service.hpp"

int main(int argc, char** argv) {
    using namespace zstar::daemon;
    constexpr int kExitConfig = 78;  // EX_CONFIG: systemd does not restart-loop on it
    int exit_code = 0;
    std::optional<DaemonSettings> settings;
    try {
        settings = parse_command_line(argc, argv, exit_code);
        if (!settings) {
            return exit_code;
        }
    } catch (const CLI::ParseError&) {
        return exit_code;  // CLI11 printed the message
    } catch (const std::exception& e) {
        std::cerr << "zstard: " << e.what() << "\n";
        return kExitConfig;
    }
    // A client that disconnects mid-write must never kill the daemon.
    std::signal(SIGPIPE, SIG_IGN);
    try {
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
        Notifier notifier;
        Service service(io, settings->service, notifier, loggers);
        boost::asio::signal_set signals(io, SIGINT, SIGTERM);
        boost::asio::steady_timer stop_bound(io);
        signals.async_wait([&](const boost::system::error_code& ec, int signal) {
            if (ec) {
                return;
            }
            loggers.daemon->info("signal {}: stopping", signal);
            service.stop();
            // Clients get their last lines while the loop runs on; 300 ms bounds the wait so a
            // client that does not read cannot delay the exit.
            stop_bound.expires_after(std::chrono::milliseconds(300));
            stop_bound.async_wait([&](const boost::system::error_code&) { io.stop(); });
        });
        service.start();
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
