// Logging set-up.
#include "logging.hpp"

#include <cstdlib>
#include <stdexcept>

#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace zstar::daemon {

bool is_log_level(const std::string& level) {
    static const char* const kLevels[] = {
        "trace", "debug", "info", "warn", "warning", "error", "critical", "off"};
    for (const char* l : kLevels) {
        if (level == l) {
            return true;
        }
    }
    return false;
}

std::shared_ptr<spdlog::logger> make_logger(const std::string& name, const std::string& level) {
    if (!is_log_level(level)) {
        throw std::invalid_argument("--log-level: '" + level +
                                    "' is not trace, debug, info, warn, error or off");
    }
    if (auto existing = spdlog::get(name)) {
        return existing;
    }
    auto logger = spdlog::stderr_color_mt(name);
    // journald stamps and colours lines itself; interactively a timestamp helps.
    const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
    logger->set_pattern(journal ? "%^%l%$ [%n] %v" : "%Y-%m-%d %H:%M:%S.%e %^%l%$ [%n] %v");
    logger->set_level(spdlog::level::from_str(level == "warning" ? "warn" : level));
    spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=driver=debug,... wins
    return logger;
}

void set_log_level(const std::string& level) {
    if (!is_log_level(level)) {
        throw std::invalid_argument("log level '" + level + "'");
    }
    const auto l = spdlog::level::from_str(level == "warning" ? "warn" : level);
    spdlog::apply_all([l](const std::shared_ptr<spdlog::logger>& logger) { logger->set_level(l); });
    spdlog::cfg::load_env_levels();
}

}  // namespace zstar::daemon
