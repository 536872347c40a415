// FIR low-pass (thesis step 2): Hamming-windowed sinc, DC gain 1, causal streaming and centred.
#include "zstar/core/fir_filter.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>

namespace zstar::core {

namespace {

/// sin(pi x) / (pi x), 1 at 0 (the normalised sinc of numpy and scipy).
double sinc(double x) noexcept {
    if (x == 0.0) {
        return 1.0;
    }
    const double px = std::numbers::pi * x;
    return std::sin(px) / px;
}

}  // namespace

std::vector<double> design_lowpass(const FirConfig& config) {
    if (!(std::isfinite(config.sample_rate_hz) && config.sample_rate_hz > 0.0)) {
        throw std::invalid_argument("fir: sample_rate_hz must be positive, got " +
                                    std::to_string(config.sample_rate_hz));
    }
    const double nyquist_hz = 0.5 * config.sample_rate_hz;
    if (!(std::isfinite(config.cutoff_hz) && config.cutoff_hz > 0.0 &&
          config.cutoff_hz < nyquist_hz)) {
        throw std::invalid_argument("fir: cutoff_hz must lie in (0, " + std::to_string(nyquist_hz) +
                                    "), got " + std::to_string(config.cutoff_hz));
    }
    if (config.order % 2U != 0U) {
        throw std::invalid_argument(
            "fir: order must be even (linear phase with an integer delay), got " +
            std::to_string(config.order));
    }
    const std::size_t n_taps = static_cast<std::size_t>(config.order) + 1U;
    std::vector<double> taps(n_taps);
    if (n_taps == 1U) {
        taps[0] = 1.0;
        return taps;
    }
    // Ideal low-pass impulse response 2 fc/fs sinc(2 fc/fs m), m centred, times a Hamming window
    // 0.54 - 0.46 cos(2 pi i / (N - 1)); then scaled to a DC gain of exactly 1. This is what
    // scipy.signal.firwin(N, fc, fs=fs) and MATLAB's fir1(N - 1, fc / (fs / 2)) compute.
    const double band = 2.0 * config.cutoff_hz / config.sample_rate_hz;  // cut-off / Nyquist
    const double half = 0.5 * static_cast<double>(n_taps - 1U);
    const double span = static_cast<double>(n_taps - 1U);
    double sum = 0.0;
    for (std::size_t i = 0; i < n_taps; ++i) {
        const double di = static_cast<double>(i);
        const double window = 0.54 - 0.46 * std::cos(2.0 * std::numbers::pi * di / span);
        taps[i] = band * sinc(band * (di - half)) * window;
    }
    // Mirror the first half onto the second: the formula is symmetric, its rounding is not
    // quite, and filter_centered() folds the taps in pairs (one product per pair).
    for (std::size_t i = 0; i < n_taps / 2U; ++i) {
        taps[n_taps - 1U - i] = taps[i];
    }
    for (const double t : taps) {
        sum += t;
    }
    if (!(sum > 0.0)) {
        throw std::invalid_argument("fir: the design has no DC gain to normalise");
    }
    for (double& t : taps) {
        t /= sum;
    }
    return taps;
}

double magnitude_response(std::span<const double> taps, double f_hz, double sample_rate_hz) {
    const double omega = 2.0 * std::numbers::pi * f_hz / sample_rate_hz;
    std::complex<double> h{0.0, 0.0};
    for (std::size_t i = 0; i < taps.size(); ++i) {
        h += taps[i] * std::polar(1.0, -omega * static_cast<double>(i));
    }
    return std::abs(h);
}

FirFilter::FirFilter(const FirConfig& config)
    : config_(config)
    , taps_(design_lowpass(config))
    , history_(taps_.size(), Eigen::Vector3d::Zero()) {}

Eigen::Vector3d FirFilter::process(const Eigen::Vector3d& x) noexcept {
    // history_[head_] is the newest input x[k]; history_[head_ - i] (mod N) is x[k - i].
    const std::size_t n = taps_.size();
    head_ = (head_ + 1U == n) ? 0U : head_ + 1U;
    history_[head_] = x;
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    // Two runs instead of a modulo per tap: i = 0..head_ walks down to the start of the ring,
    // the rest wraps to its end.
    for (std::size_t i = 0; i <= head_; ++i) {
        y += taps_[i] * history_[head_ - i];
    }
    for (std::size_t i = head_ + 1U; i < n; ++i) {
        y += taps_[i] * history_[n + head_ - i];
    }
    return y;
}

void FirFilter::reset() noexcept {
    std::fill(history_.begin(), history_.end(), Eigen::Vector3d::Zero());
    head_ = 0;
}

void FirFilter::filter_centered(std::span<const Eigen::Vector3d> in,
                                std::span<Eigen::Vector3d> out) const noexcept {
    // Not in place: out[k] reads inputs after k. Sizes should match; only the common part is
    // written otherwise.
    const std::size_t len = std::min(in.size(), out.size());
    if (len == 0U) {
        return;
    }
    const std::size_t n = taps_.size();
    const std::size_t d = delay_samples();
    const std::size_t last = in.size() - 1U;
    // out[k] = sum_i h[i] in[k + d - i]; indices outside the record repeat the edge sample.
    auto edge = [&](std::size_t k) {
        Eigen::Vector3d y = Eigen::Vector3d::Zero();
        const std::size_t plus = k + d;
        for (std::size_t i = 0; i < n; ++i) {
            const std::size_t j = plus < i ? 0U : std::min(plus - i, last);
            y += taps_[i] * in[j];
        }
        return y;
    };
    // Interior samples need no clamping: k - d >= 0 and k + d <= last.
    const std::size_t lo = std::min(d, len);
    const std::size_t hi = last >= d ? std::max(lo, std::min(len, last - d + 1)) : lo;
    for (std::size_t k = 0; k < lo; ++k) {
        out[k] = edge(k);
    }
    // The taps are symmetric (design_lowpass), h[d - j] = h[d + j]: one product per pair.
    for (std::size_t k = lo; k < hi; ++k) {
        const Eigen::Vector3d* x = &in[k];
        Eigen::Vector3d y = taps_[d] * x[0];
        for (std::size_t j = 1; j <= d; ++j) {
            y += taps_[d - j] * (x[j] + *(x - j));
        }
        out[k] = y;
    }
    for (std::size_t k = hi; k < len; ++k) {
        out[k] = edge(k);
    }
}

}  // namespace zstar::core
