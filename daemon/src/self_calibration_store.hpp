// zstard's self-calibration file (daemon/CONFIG.md [calibration]): the rests and refined
// calibration of every sensor, read at start and written atomically when they change; never the
// user's calibration file.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include <spdlog/logger.h>

#include "zstar/core/pipeline.hpp"

#include "log_limiter.hpp"

namespace zstar::daemon {

/// Single-threaded (the service's executor). Problems are logged, never thrown: a file that
/// cannot be read or written leaves the self-calibration working in memory.
class SelfCalibrationStore {
public:
    /// `rest_interval`: the least time between two saves that only add rests (a change of an
    /// applied calibration is saved at once).
    SelfCalibrationStore(std::string path,
                         std::shared_ptr<spdlog::logger> log,
                         std::chrono::seconds rest_interval = std::chrono::seconds(60));

    /// Reads the file and hands each sensor's rests to the pipeline, which re-fits and, in apply
    /// mode, applies a passing fit at once. A missing file is the first start; an unreadable or
    /// corrupt one is logged as a warning and ignored (it is replaced at the next save); a
    /// sensor whose configured calibration changed since is started afresh (logged).
    void load(core::Pipeline& pipeline);
    /// Saves (temporary file, fsync, rename) when a sensor's applied calibration changed since
    /// the last save, or its rests did and `rest_interval` passed; with `force` whenever
    /// anything changed (at stop). A failure is logged at most once per 10 minutes.
    void maybe_save(const core::Pipeline& pipeline, bool force = false);

    [[nodiscard]] const std::string& path() const noexcept { return path_; }
    /// The last load or save problem, "" when there was none (or the last save worked).
    [[nodiscard]] const std::string& error() const noexcept { return error_; }
    [[nodiscard]] std::uint64_t saves() const noexcept { return saves_; }

private:
    void write(const std::string& text);

    std::string path_;
    std::shared_ptr<spdlog::logger> log_;
    std::chrono::seconds rest_interval_;
    LogLimiter limiter_{std::chrono::minutes(10)};
    std::uint64_t saved_changes_ = 0;
    std::uint64_t saved_switches_ = 0;
    std::chrono::steady_clock::time_point last_save_{};
    std::uint64_t saves_ = 0;
    std::string error_;
};

}  // namespace zstar::daemon
