// spdlog set-up for the daemon: one logger per component on stderr; under systemd (JOURNAL_STREAM)
// without timestamps, since journald adds its own. The loggers are asynchronous: the loop only
// queues a line, spdlog's one log thread writes it, and a stderr that takes nothing (a stalled
// journald, a paused pager) costs dropped lines, counted and reported, never a stalled loop.
#pragma once

#include <memory>
#include <string>

#include <spdlog/logger.h>

namespace zstar::daemon {

/// Creates (or returns) the named logger writing to stderr at `level` ("trace" ... "off";
/// SPDLOG_LEVEL in the environment overrides). Throws std::invalid_argument for a bad level.
std::shared_ptr<spdlog::logger> make_logger(const std::string& name, const std::string& level);

/// Validates a level name.
bool is_log_level(const std::string& level);

/// Sets every logger made so far to `level` (SIGHUP); SPDLOG_LEVEL still wins.
void set_log_level(const std::string& level);

/// Writes what is queued and stops the log thread (at exit, after the last line; bounded: a
/// stuck stderr costs at most one second).
void stop_logging() noexcept;

}  // namespace zstar::daemon
