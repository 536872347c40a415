// What both methods derive from a stroke's geometry for the error model (uncertainty.hpp): how
// far a slow tilt drift, linear in time, would move the result (ErrorInputs::posture_m_per_radps),
// and the covariance of the horizontal displacement that follows from the uncertainty.
#pragma once

#include <cmath>
#include <cstddef>

#include "zstar/core/types.hpp"

namespace zstar::core {

/// ErrorInputs::posture_m_per_radps of a window of `m` samples `dt_s` apart, whose solver turned
/// the tilt by the profile `u(i)` (0 at the window's first sample, 1 at its last) between two
/// rests whose means stand for the gravity direction at their own centres: the first `lead_s`
/// before the window's first sample, the second `span_s` after the first. A drift of 1 rad/s
/// turns the tilt by (t + lead) where the solver turns it by span u(t), so the attitude is off by
/// e(t) = t + lead - span u(t) radians and g e(t) leaks into the horizontal acceleration; after
/// the linear de-drift the end position weighs an acceleration at t by (T/2 - t) dt. Metres per
/// rad/s, finite, >= 0.
template <class Profile>
double posture_sensitivity(std::size_t m, double dt_s, double lead_s, double span_s, Profile u) {
    if (m < 2 || !(dt_s > 0)) {
        return 0.0;
    }
    const double window_s = static_cast<double>(m - 1) * dt_s;
    double sum = 0;
    for (std::size_t i = 0; i < m; ++i) {
        const double t = static_cast<double>(i) * dt_s;
        const double e = lead_s + t - span_s * u(i);
        const double weight = (i == 0 || i + 1 == m) ? 0.5 : 1.0;  // trapezoid
        sum += weight * e * (0.5 * window_s - t);
    }
    const double s = kGravityMps2 * std::abs(sum) * dt_s;
    return std::isfinite(s) ? s : 0.0;
}

/// `result` with its covariance_m2 set from its displacement and uncertainty (the last step of
/// both methods' solve_*).
inline StrokeResult with_covariance(StrokeResult result, double cross_track) noexcept {
    result.covariance_m2 = horizontal_covariance(
        result.displacement_m.x(), result.displacement_m.y(), result.uncertainty_m, cross_track);
    return result;
}

}  // namespace zstar::core
