// Numerical integrators of the thesis (running sum, trapezoid, Simpson 1/3, Simpson 3/8), as
// recursive filters over a uniformly sampled record, and their frequency responses.
#pragma once

#include <complex>
#include <span>

#include <Eigen/Core>

namespace zstar::core {

enum class IntegratorKind {
    RunningSum,  ///< y_k = y_{k-1} + dt x_k
    Trapezoid,   ///< y_k = y_{k-1} + dt (x_k + x_{k-1}) / 2
    Simpson13,   ///< y_k = y_{k-2} + dt/3 (x_k + 4 x_{k-1} + x_{k-2})
    Simpson38,   ///< y_k = y_{k-3} + 3 dt/8 (x_k + 3 x_{k-1} + 3 x_{k-2} + x_{k-3})
};

/// Integrates `x` into `y` (same size) with zero initial values (x and y before the record are
/// 0, as the thesis's recursive filters start). In place (`y` == `x`) is allowed.
void integrate(IntegratorKind kind,
               std::span<const Eigen::Vector3d> x,
               std::span<Eigen::Vector3d> y,
               double dt_s) noexcept;

/// H(e^{jw}) of the integrator's recursion at frequency f (the ideal is 1 / (j 2 pi f)).
std::complex<double> integrator_response(IntegratorKind kind, double f_hz, double sample_rate_hz);

}  // namespace zstar::core
