// Configuration files: INI-style `[section]` and `key = value` lines, `#` comments. Every key
// and default is documented in daemon/CONFIG.md. Errors throw ConfigError naming file:line.
#pragma once

#include <map>
#include <stdexcept>
#include <string>

#include "zstar/core/pipeline.hpp"

namespace zstar::daemon {

class ConfigError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// "section.key" -> value, with where each was defined (for messages).
struct ConfigFile {
    struct Entry {
        std::string value;
        int line = 0;
    };
    std::string path;
    std::map<std::string, Entry> entries;

    static ConfigFile parse(const std::string& text, const std::string& path);
    static ConfigFile load(const std::string& path);
};

/// Applies the [pipeline], [default] and [thesis] sections to `config`; an unknown key in those
/// sections, a malformed number or an out-of-range value throws. Calibration files named in
/// [pipeline] calibration / calibration.sensorN are loaded here.
void apply_pipeline_config(const ConfigFile& file, core::PipelineConfig& config);

struct ServiceOptions;

/// The daemon's own keys: [daemon] (device, socket, record, log_level, clients) and [receiver]
/// (the receiver protocol's undocumented choices and timing). Unknown keys throw. `log_level`
/// receives [daemon] log_level if set.
void apply_daemon_config(const ConfigFile& file, ServiceOptions& options, std::string& log_level);

}  // namespace zstar::daemon
