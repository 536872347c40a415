// Still rests in a stream of raw readings, for the self-calibration (core/METHODS.md
// "Self-calibration"): blocks of low spread, consecutive and agreeing, their mean and spread.
#pragma once

#include <cstdint>
#include <optional>

#include <Eigen/Core>

#include "zstar/core/self_calibrator.hpp"

namespace zstar::core {

/// Turns raw readings into still rests: blocks of block_s whose every axis spans at most
/// max_range_g, consecutive, each mean within max_step_g of the rest's; a rest ends at a block
/// that moved, a sample that cannot count (button held, lost, saturated) or interrupt(). Its
/// first and last block are left out (motion may start or end inside them); what remains must
/// last min_rest_s. No allocation.
class RestDetector {
public:
    RestDetector(const SelfCalibrationConfig& config, double sample_rate_hz);

    /// One raw reading in g; `usable` false for a sample that must not count. A rest that ends
    /// here is returned.
    std::optional<RestObservation> push(const Eigen::Vector3d& raw_g, bool usable) noexcept;
    /// The input ends or breaks (gap, reset): a rest in progress is returned (without its last
    /// block) and the detector starts afresh.
    std::optional<RestObservation> interrupt() noexcept;

private:
    struct Sums {
        Eigen::Vector3d sum{0, 0, 0};
        double sum_sq = 0;
        std::uint32_t n = 0;
        void add(const Sums& o) noexcept {
            sum += o.sum;
            sum_sq += o.sum_sq;
            n += o.n;
        }
    };
    std::optional<RestObservation> close() noexcept;

    std::uint32_t block_samples_;
    std::uint32_t min_samples_;
    double max_range_g_;
    double max_step_g_;
    Sums block_;
    Eigen::Vector3d block_min_{0, 0, 0};
    Eigen::Vector3d block_max_{0, 0, 0};
    Sums run_;   ///< the rest's blocks, less its first and last
    Sums last_;  ///< the latest still block, held back
    std::uint32_t run_blocks_ = 0;
    Eigen::Vector3d first_mean_{0, 0, 0};
};

}  // namespace zstar::core
