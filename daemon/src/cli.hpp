// zstard's command line and configuration file, merged into the service's options.
#pragma once

#include <optional>
#include <string>

#include "service.hpp"

namespace zstar::daemon {

struct DaemonSettings {
    ServiceOptions service;
    std::string log_level = "info";
};

/// Parses argv and the --config file (command-line flags win over the file). Returns nullopt
/// after printing --help/--version (exit 0) and throws CLI::ParseError for bad flags and
/// ConfigError for a bad configuration file.
std::optional<DaemonSettings> parse_command_line(int argc, char** argv, int& exit_code);

/// The default socket path: $RUNTIME_DIRECTORY/zstard.sock, else /run/zstard/zstard.sock.
std::string default_socket_path();

}  // namespace zstar::daemon
