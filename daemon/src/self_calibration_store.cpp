// The self-calibration file: load into the pipeline at start, save atomically when it changed.
#include "self_calibration_store.hpp"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include "zstar/core/self_calibrator.hpp"
#include "zstar/sensors.hpp"
#include "zstar/text_file.hpp"

namespace zstar::daemon {
namespace {

/// The file holds at most 16 sensors of 128 rests, some 100 bytes a line.
constexpr std::uintmax_t kMaxBytes = 1024 * 1024;

std::string errno_text(const std::string& what) {
    return what + ": " + std::strerror(errno);
}

}  // namespace

SelfCalibrationStore::SelfCalibrationStore(std::string path,
                                           std::shared_ptr<spdlog::logger> log,
                                           std::chrono::seconds rest_interval)
    : path_(std::move(path))
    , log_(std::move(log))
    , rest_interval_(rest_interval) {}

void SelfCalibrationStore::load(core::Pipeline& pipeline) {
    std::error_code ec;
    if (!std::filesystem::exists(path_, ec) && !ec) {
        log_->info("self-calibration: {} does not exist yet (written when rests are found)", path_);
        saved_changes_ = pipeline.self_calibration_changes();
        return;
    }
    std::vector<core::SelfCalibrationRecord> records;
    try {
        records = core::parse_self_calibration_text(
            read_text_file(path_, kMaxBytes, "self-calibration file"), path_);
    } catch (const std::exception& e) {
        error_ = e.what();
        log_->warn(
            "self-calibration: {}: ignored, starting afresh (the file is replaced at the "
            "next save)",
            error_);
        saved_changes_ = pipeline.self_calibration_changes();
        return;
    }
    for (const core::SelfCalibrationRecord& r : records) {
        const auto sensor = static_cast<std::uint8_t>(r.sensor);
        const core::SensorCalibration& base = pipeline.base_calibration(sensor);
        if (r.base.bias_g != base.bias_g || r.base.matrix != base.matrix) {
            log_->warn(
                "self-calibration: sensor {}: its calibration changed since {} was written: "
                "its {} rests are dropped, starting afresh",
                r.sensor,
                path_,
                r.rests.size());
            continue;
        }
        pipeline.restore_self_calibration(sensor, r.rests);
        if (const core::SelfCalibrator* sc = pipeline.self_calibrator(sensor); sc != nullptr) {
            const core::SelfCalibrationReport& rep = sc->report();
            log_->info("self-calibration: sensor {}: {} rests restored from {}: {}{}",
                       r.sensor,
                       sc->rests().size(),
                       path_,
                       core::to_string(rep.state),
                       rep.engaged && pipeline.applies_self_calibration() ? ", applied" : "");
        }
    }
    saved_changes_ = pipeline.self_calibration_changes();
    saved_switches_ = pipeline.stats().calibration_switches;
}

void SelfCalibrationStore::maybe_save(const core::Pipeline& pipeline, bool force) {
    const std::uint64_t changes = pipeline.self_calibration_changes();
    if (changes == saved_changes_) {
        return;
    }
    const auto now = std::chrono::steady_clock::now();
    const bool switched = pipeline.stats().calibration_switches != saved_switches_;
    if (!force && !switched && saves_ > 0 && now - last_save_ < rest_interval_) {
        return;
    }
    std::vector<core::SelfCalibrationRecord> records;
    for (std::uint8_t sensor = 0; sensor < kMaxSensors; ++sensor) {
        const core::SelfCalibrator* sc = pipeline.self_calibrator(sensor);
        if (sc == nullptr || sc->rests().empty()) {
            continue;
        }
        core::SelfCalibrationRecord r;
        r.sensor = sensor;
        r.base = sc->base();
        r.rests.assign(sc->rests().begin(), sc->rests().end());
        if (sc->report().engaged && pipeline.applies_self_calibration()) {
            r.refined = sc->calibration();  // for people: a restart re-fits from the rests
        }
        records.push_back(std::move(r));
    }
    // Counted as saved even when the write fails: the next change tries again, not every tick.
    saved_changes_ = changes;
    saved_switches_ = pipeline.stats().calibration_switches;
    last_save_ = now;
    ++saves_;
    write(core::format_self_calibration(records));
}

void SelfCalibrationStore::write(const std::string& text) {
    // A temporary file next to it, synced, then renamed over: a crash leaves the old file or
    // the new one, never half of one.
    const std::string tmp = path_ + ".tmp";
    std::string problem;
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd < 0) {
        problem = errno_text("cannot create " + tmp);
    } else {
        std::size_t done = 0;
        while (done < text.size() && problem.empty()) {
            const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n <= 0) {
                problem = errno_text("cannot write " + tmp);
            } else {
                done += static_cast<std::size_t>(n);
            }
        }
        if (problem.empty() && ::fsync(fd) != 0) {
            problem = errno_text("cannot sync " + tmp);
        }
        if (::close(fd) != 0 && problem.empty()) {
            problem = errno_text("cannot close " + tmp);
        }
        if (problem.empty() && ::rename(tmp.c_str(), path_.c_str()) != 0) {
            problem = errno_text("cannot rename " + tmp + " to " + path_);
        }
        if (!problem.empty()) {
            ::unlink(tmp.c_str());
        }
    }
    if (problem.empty()) {
        if (!error_.empty()) {
            log_->info("self-calibration: {} written again", path_);
        }
        error_.clear();
        return;
    }
    error_ = problem;
    std::uint64_t suppressed = 0;
    if (limiter_.allow(suppressed)) {
        log_->warn(
            "self-calibration: {} (kept in memory; set [calibration] self_calibration_file to a "
            "writable place){}",
            problem,
            LogLimiter::suffix(suppressed));
    }
}

}  // namespace zstar::daemon
