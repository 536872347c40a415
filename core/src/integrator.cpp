// The thesis's integrators as recursive filters (docs/algorithm.md 1 step 7, B.0-5), zero initial
// values, and the frequency response of each recursion.
#include "zstar/core/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace zstar::core {

void integrate(IntegratorKind kind,
               std::span<const Eigen::Vector3d> x,
               std::span<Eigen::Vector3d> y,
               double dt_s) noexcept {
    const std::size_t n = std::min(x.size(), y.size());
    // Inputs before the record are zero, and so are outputs. The previous inputs are kept in
    // locals so that `y` may be the same storage as `x`; previous outputs are read back from `y`.
    Eigen::Vector3d x1 = Eigen::Vector3d::Zero();  // x_{k-1}
    Eigen::Vector3d x2 = Eigen::Vector3d::Zero();  // x_{k-2}
    Eigen::Vector3d x3 = Eigen::Vector3d::Zero();  // x_{k-3}
    const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
        // NOLINTNEXTLINE(performance-unnecessary-copy-initialization): y[k] may be x[k]
        const Eigen::Vector3d x0 = x[k];
        switch (kind) {
            case IntegratorKind::RunningSum: {
                const Eigen::Vector3d& y1 = k >= 1 ? y[k - 1] : zero;
                y[k] = y1 + dt_s * x0;
                break;
            }
            case IntegratorKind::Trapezoid: {
                const Eigen::Vector3d& y1 = k >= 1 ? y[k - 1] : zero;
                y[k] = y1 + (0.5 * dt_s) * (x0 + x1);
                break;
            }
            case IntegratorKind::Simpson13: {
                const Eigen::Vector3d& y2 = k >= 2 ? y[k - 2] : zero;
                y[k] = y2 + (dt_s / 3.0) * (x0 + 4.0 * x1 + x2);
                break;
            }
            case IntegratorKind::Simpson38: {
                const Eigen::Vector3d& y3 = k >= 3 ? y[k - 3] : zero;
                y[k] = y3 + (3.0 * dt_s / 8.0) * (x0 + 3.0 * x1 + 3.0 * x2 + x3);
                break;
            }
        }
        x3 = x2;
        x2 = x1;
        x1 = x0;
    }
}

std::complex<double> integrator_response(IntegratorKind kind, double f_hz, double sample_rate_hz) {
    if (!(std::isfinite(sample_rate_hz) && sample_rate_hz > 0.0)) {
        throw std::invalid_argument("integrator_response: sample_rate_hz must be positive, got " +
                                    std::to_string(sample_rate_hz));
    }
    if (!std::isfinite(f_hz)) {
        throw std::invalid_argument("integrator_response: f_hz must be finite");
    }
    // H(z) of each recursion at z = e^{j w T}. At a pole on the unit circle (f = 0 for all;
    // f = fs/2 for Simpson 1/3; f = fs/3 for Simpson 3/8) the value is not finite.
    const double dt = 1.0 / sample_rate_hz;
    const double w = 2.0 * std::numbers::pi * f_hz * dt;
    const std::complex<double> zi = std::polar(1.0, -w);  // z^-1
    const std::complex<double> one{1.0, 0.0};
    switch (kind) {
        case IntegratorKind::RunningSum:
            return dt / (one - zi);
        case IntegratorKind::Trapezoid:
            return 0.5 * dt * (one + zi) / (one - zi);
        case IntegratorKind::Simpson13:
            return dt / 3.0 * (one + 4.0 * zi + zi * zi) / (one - zi * zi);
        case IntegratorKind::Simpson38:
            return 3.0 * dt / 8.0 * (one + 3.0 * zi + 3.0 * zi * zi + zi * zi * zi) /
                   (one - zi * zi * zi);
    }
    throw std::invalid_argument("integrator_response: unknown integrator kind");
}

}  // namespace zstar::core
