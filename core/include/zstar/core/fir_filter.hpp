// FIR low-pass: the thesis's order-20, 10 Hz Hamming-windowed sinc at 120 Hz, causal or centred.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Core>

namespace zstar::core {

struct FirConfig {
    unsigned order = 20;      ///< taps = order + 1 (must be even: linear phase, integer delay)
    double cutoff_hz = 10.0;  ///< -6 dB point (window method, as MATLAB's fir1 / scipy firwin)
    double sample_rate_hz = 120.0;
};

/// Hamming-windowed sinc taps, normalised to DC gain 1. Throws std::invalid_argument for an odd
/// order, a cut-off outside (0, fs/2) or a non-positive rate.
std::vector<double> design_lowpass(const FirConfig& config);

/// |H(f)| of the taps at frequency `f_hz` (for tests and documentation).
double magnitude_response(std::span<const double> taps, double f_hz, double sample_rate_hz);

/// Streaming causal FIR over 3-axis samples: y[k] = sum h[i] x[k-i], zero initial state.
/// Delay (N-1)/2 samples. No allocation after construction.
class FirFilter {
public:
    explicit FirFilter(const FirConfig& config);

    Eigen::Vector3d process(const Eigen::Vector3d& x) noexcept;
    void reset() noexcept;
    [[nodiscard]] std::size_t delay_samples() const noexcept { return (taps_.size() - 1) / 2; }
    [[nodiscard]] const std::vector<double>& taps() const noexcept { return taps_; }
    [[nodiscard]] const FirConfig& config() const noexcept { return config_; }

    /// Zero-phase (centred) filtering of a buffered record: out[k] = sum h[i] in[k + d - i],
    /// edges padded with the first/last sample. `out` must have in.size() elements and must not
    /// alias `in`. Allocation-free.
    void filter_centered(std::span<const Eigen::Vector3d> in,
                         std::span<Eigen::Vector3d> out) const noexcept;

private:
    FirConfig config_;
    std::vector<double> taps_;
    std::vector<Eigen::Vector3d> history_;  ///< ring of the last N inputs
    std::size_t head_ = 0;
};

}  // namespace zstar::core
