// Still rests in a stream of raw readings: blocks of low spread that follow one another and
// agree, the first and last block of each rest left out.
#include "zstar/core/rest_detector.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace zstar::core {

RestDetector::RestDetector(const SelfCalibrationConfig& config, double sample_rate_hz)
    : block_samples_(
          static_cast<std::uint32_t>(std::max(2L, std::lround(config.block_s * sample_rate_hz))))
    , min_samples_(
          static_cast<std::uint32_t>(std::max(1L, std::lround(config.min_rest_s * sample_rate_hz))))
    , max_range_g_(config.max_range_g)
    , max_step_g_(config.max_step_g) {
    if (!(sample_rate_hz > 0) || !(config.block_s > 0) || !(config.block_s <= 10) ||
        !(config.min_rest_s >= 0) || !(config.min_rest_s <= 600) || !(config.max_range_g > 0) ||
        !(config.max_step_g > 0)) {
        throw std::invalid_argument(
            "self-calibration: block_s in (0, 10], min_rest_s in [0, 600], max_range_g and "
            "max_step_g positive");
    }
}

std::optional<RestObservation> RestDetector::close() noexcept {
    std::optional<RestObservation> out;
    if (run_.n >= min_samples_ && run_.n > 0) {
        const double n = static_cast<double>(run_.n);
        RestObservation r;
        r.mean_g = run_.sum / n;
        r.rms_dev_g = std::sqrt(std::max(0.0, run_.sum_sq / n - r.mean_g.squaredNorm()));
        r.samples = run_.n;
        out = r;
    }
    run_ = Sums{};
    last_ = Sums{};
    run_blocks_ = 0;
    return out;
}

std::optional<RestObservation> RestDetector::interrupt() noexcept {
    block_ = Sums{};
    return close();
}

std::optional<RestObservation> RestDetector::push(const Eigen::Vector3d& raw_g,
                                                  bool usable) noexcept {
    if (!usable || !raw_g.allFinite()) {
        return interrupt();
    }
    if (block_.n == 0) {
        block_min_ = raw_g;
        block_max_ = raw_g;
    } else {
        block_min_ = block_min_.cwiseMin(raw_g);
        block_max_ = block_max_.cwiseMax(raw_g);
    }
    block_.sum += raw_g;
    block_.sum_sq += raw_g.squaredNorm();
    ++block_.n;
    if (block_.n < block_samples_) {
        return std::nullopt;
    }
    const Sums block = block_;
    block_ = Sums{};
    const Eigen::Vector3d mean = block.sum / static_cast<double>(block.n);
    if ((block_max_ - block_min_).maxCoeff() > max_range_g_) {
        return close();  // it moved: the rest (if any) ended before this block
    }
    std::optional<RestObservation> out;
    if (run_blocks_ > 0) {
        // The rest's mean so far (its first block while nothing else is in).
        const Sums& ref = run_.n > 0 ? run_ : last_;
        const Eigen::Vector3d ref_mean =
            ref.n > 0 ? Eigen::Vector3d(ref.sum / static_cast<double>(ref.n)) : first_mean_;
        if ((mean - ref_mean).cwiseAbs().maxCoeff() > max_step_g_) {
            out = close();  // still, but somewhere else: a new rest starts with this block
        }
    }
    if (run_blocks_ == 0) {
        first_mean_ = mean;  // the first block only sets the reference; it is left out
    } else {
        run_.add(last_);  // the block held back is inside the rest now
        last_ = block;
    }
    ++run_blocks_;
    return out;
}

}  // namespace zstar::core
