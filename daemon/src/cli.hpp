// zstard's command line and configuration file, merged into the service's options.
#pragma once

#include <optional>
#include <string>

#include "config.hpp"
#include "service.hpp"

namespace zstar::daemon {

/// sysexits(3): what zstard exits with when it cannot start. systemd's unit does not restart on
/// either (RestartPreventExitStatus=64 78): no restart can fix them.
inline constexpr int kExitUsage = 64;   ///< EX_USAGE: a bad command line
inline constexpr int kExitConfig = 78;  ///< EX_CONFIG: a bad or missing configuration file

struct DaemonSettings {
    ServiceOptions service;
    std::string log_level = "info";
    std::string config_path;  ///< --config, "" if none (SIGHUP reads it again)
    ConfigFile config;        ///< what it held (SIGHUP compares the new contents with it)
};

/// Parses argv and the --config file (command-line flags win over the file). Returns nullopt
/// when the process should exit with `exit_code` at once: after --help/--version (0), or after
/// CLI11 printed a command-line error (kExitUsage). Throws ConfigError for a bad configuration
/// file.
std::optional<DaemonSettings> parse_command_line(int argc, char** argv, int& exit_code);

}  // namespace zstar::daemon
