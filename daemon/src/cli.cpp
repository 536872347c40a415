// Command line of zstard (CLI11).
#include "cli.hpp"

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>

#include "zstar/proto/socket_path.hpp"
#include "zstar/sensors.hpp"

#include "config.hpp"
#include "logging.hpp"

namespace zstar::daemon {

namespace {

/// CLI11 validators: an empty path would silently mean "the default"; a negative number would
/// wrap around in an unsigned option.
std::string not_empty(const std::string& value) {
    return value.empty() ? std::string("must not be empty") : std::string();
}
std::string not_negative(const std::string& value) {
    return !value.empty() && value.front() == '-' ? std::string("must be 0 or more")
                                                  : std::string();
}

}  // namespace

std::optional<DaemonSettings> parse_command_line(int argc, char** argv, int& exit_code) {
    DaemonSettings s;
    std::string device;
    std::string socket;
    std::string config;
    std::string record;
    std::string log_level;
    bool simulate = false;
    CLI::App app{
        "zstard: acquisition daemon for the ZSTAR3 wireless accelerometer (surgical pointer).\n"
        "Reads the receiver, measures each stroke (button held) and publishes samples, live\n"
        "positions and strokes as JSON lines on a Unix socket (see `zstarctl watch`).",
        "zstard"};
    app.set_version_flag("-V,--version", std::string("zstard ") + s.service.release);
    app.add_option(
           "-d,--device",
           device,
           "Receiver tty (prefer /dev/serial/by-id/... or the udev link /dev/zstar3), or 'auto' "
           "for USB discovery (default: auto)")
        ->check(not_empty, "PATH");
    app.add_option("-s,--socket",
                   socket,
                   "Client socket path (default: $RUNTIME_DIRECTORY/zstard.sock, else "
                   "/run/zstard/zstard.sock; ignored under socket activation)")
        ->check(not_empty, "PATH");
    app.add_option(
           "-c,--config",
           config,
           "Configuration file (see CONFIG.md): [daemon], [receiver], [igtl], [pipeline] ...")
        ->check(not_empty, "FILE");  // missing or unreadable: a configuration error (exit 78)
    app.add_option("--record",
                   record,
                   "Tee the receiver's raw bytes (both directions) into this capture file")
        ->check(not_empty, "FILE");
    app.add_flag("--simulate",
                 simulate,
                 "Use the built-in fake receiver with simulated strokes (no hardware)");
    app.add_option("--seed", s.service.simulate.seed, "Simulator seed (--simulate)")
        ->check(not_negative, "UINT");
    app.add_option("--preset",
                   s.service.simulate.preset,
                   "Simulated strokes: replica (3 cm) or full (1-10 cm)")
        ->check(CLI::IsMember({"replica", "full"}));
    app.add_option("--sensors", s.service.simulate.sensors, "Simulated sensor boards")
        ->check(CLI::Range(1, static_cast<int>(kMaxSensors)));
    int igtl_port = -1;
    app.add_option("--igtl-port",
                   igtl_port,
                   "Serve OpenIGTLink (3D Slicer, PLUS...) on this TCP port, e.g. 18944; bound to "
                   "[igtl] bind (default 127.0.0.1). 0: off (the default)")
        ->check(CLI::Range(0, 65535));
    app.add_option("--log-level", log_level, "trace, debug, info (default), warn, error or off");
    app.footer(
        "Exit codes: 0 after a normal stop (SIGTERM, SIGINT, SIGQUIT), 64 a bad command line,\n"
        "78 a bad or missing configuration file, 1 any other failure to start.\n"
        "Signals: SIGHUP re-reads --config (log level applied, the recording reopened,\n"
        "other changes logged as needing a restart); SIGUSR1 logs a status line.");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        app.exit(e);  // prints the help, the version, or the error and a hint
        exit_code = e.get_exit_code() == 0 ? 0 : kExitUsage;
        return std::nullopt;
    }
    s.service.clients.socket_path = proto::default_socket_path(proto::SocketUser::Daemon);
    s.service.runtime_directory =
        std::filesystem::path(s.service.clients.socket_path).parent_path().string();
    if (!config.empty()) {
        s.config_path = config;
        s.config = ConfigFile::load(config);
        apply_pipeline_config(s.config, s.service.pipeline);
        apply_daemon_config(s.config, s.service, s.log_level);
    }
    if (!s.service.self_calibration_file_set && s.service.self_calibration_file.empty()) {
        // Under systemd (StateDirectory=zstard) the state directory holds it when no
        // calibration file says where.
        if (const char* state = std::getenv("STATE_DIRECTORY"); state != nullptr && *state != 0) {
            const std::string first(state, std::strcspn(state, ":"));
            s.service.self_calibration_file = first + "/self-calibration";
        }
    }
    if (!device.empty()) {
        s.service.device = device;
    }
    if (!socket.empty()) {
        s.service.clients.socket_path = socket;
    }
    if (!record.empty()) {
        s.service.receiver.record_path = record;
    }
    if (!log_level.empty()) {
        s.log_level = log_level;
    }
    if (igtl_port >= 0) {
        s.service.igtl.port = static_cast<std::uint16_t>(igtl_port);
    }
    if (!is_log_level(s.log_level)) {
        throw ConfigError("log level '" + s.log_level +
                          "' is not trace, debug, info, warn, error or off");
    }
    s.service.simulate.enabled = simulate;
    s.service.receiver.record_metadata["tool"] = "zstard";
    return s;
}

}  // namespace zstar::daemon
