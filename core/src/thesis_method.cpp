// The `thesis` stroke method: the 2010 thesis's chapter 3 as written (docs/algorithm.md section 1,
// steps 3-8), with the choices it leaves open taken from the reference implementation.
#include <algorithm>
#include <cmath>

#include "zstar/core/attitude.hpp"
#include "zstar/core/integrator.hpp"
#include "zstar/core/stroke_solver.hpp"

namespace zstar::core {

namespace {

// Confidence (the thesis has none): 1, times one factor per reason found. A stroke without
// enough rest on either side has no tilt reference and gets 0.
constexpr double kLowSignalLsb = 1.5;  ///< peak horizontal acceleration below this: weak
constexpr double kLowSignalFactor = 0.5;
constexpr double kLostFramesFactor = 0.7;  ///< samples in the window were filled in
constexpr double kSaturationFactor = 0.5;  ///< a count at the sensor's limits in the record
constexpr double kTimeLimitFactor = 0.5;   ///< finalised without the rest after it

/// Mean roll and pitch over samples [first, last): the mean of the per-sample angles, as the
/// reference does (not the tilt of the mean reading).
Tilt mean_tilt(std::span<const BufferedSample> samples, std::size_t first, std::size_t last) {
    double roll = 0.0;
    double pitch = 0.0;
    for (std::size_t k = first; k < last; ++k) {
        const Tilt t = tilt_from_gravity(samples[k].causal_g);
        roll += t.roll_rad;
        pitch += t.pitch_rad;
    }
    const auto count = static_cast<double>(last - first);
    return Tilt{roll / count, pitch / count};
}

}  // namespace

StrokeResult solve_thesis(const StrokeInput& input,
                          const ThesisMethodConfig& config,
                          SolverScratch& scratch) {
    const std::span<const BufferedSample> samples = input.samples;
    const std::size_t size = samples.size();
    StrokeResult result;
    result.sensor = input.sensor;
    result.stroke = input.stroke;
    if (input.press < size) {
        result.t_start = samples[input.press].t_s;
        result.press_t = result.t_start;
    }
    if (input.release < size) {
        result.t_end = samples[input.release].t_s;
        result.release_t = result.t_end;
    } else if (size > 0) {
        // Released at (or after) the end of the record: the input ended with the button held.
        result.t_end = samples[size - 1].t_s;
        result.release_t = result.t_end;
    }
    if (input.by_time_limit) {
        result.reasons |= ConfidenceReason::TimeLimit;
    }

    // Rest windows: everything before the press, everything from the release on.
    const std::size_t min_rest = std::max<std::size_t>(config.min_rest_samples, 1U);
    const std::size_t pre_rest = std::min(input.press, size);
    const std::size_t post_rest = input.release < size ? size - input.release : 0U;
    if (pre_rest < min_rest) {
        result.reasons |= ConfidenceReason::ShortPreRest;
    }
    if (post_rest < min_rest) {
        result.reasons |= ConfidenceReason::ShortPostRest;
    }
    if (input.release <= input.press) {
        result.reasons |= ConfidenceReason::TooShort;
    }
    if (result.reasons.has_any(ConfidenceReason::ShortPreRest | ConfidenceReason::ShortPostRest |
                               ConfidenceReason::TooShort)) {
        result.confidence = 0.0;
        return result;
    }

    // Tilt at rest on each side, interpolated linearly in time over the window (yaw 0).
    const Tilt before = mean_tilt(samples, 0, input.press);
    const Tilt after = mean_tilt(samples, input.release, size);
    const double d_roll = after.roll_rad - before.roll_rad;
    const double d_pitch = after.pitch_rad - before.pitch_rad;

    // The window is [press, release] inclusive, n >= 2 samples.
    const std::size_t n = input.release - input.press + 1U;
    const double last = static_cast<double>(n - 1U);
    const double dt = input.dt_s;
    std::vector<Eigen::Vector3d>& acc = scratch.a;
    std::vector<Eigen::Vector3d>& work = scratch.b;
    acc.resize(n);
    work.resize(n);

    // Navigation-frame acceleration, gravity removed.
    const Eigen::Vector3d gravity(0.0, 0.0, kGravityMps2);
    const double lsb_mps2 = input.lsb_g * kGravityMps2;
    double peak_horizontal = 0.0;
    bool lost = false;
    for (std::size_t k = 0; k < n; ++k) {
        const BufferedSample& s = samples[input.press + k];
        const double w = static_cast<double>(k) / last;
        const Eigen::Matrix3d r =
            nav_from_body(Tilt{before.roll_rad + w * d_roll, before.pitch_rad + w * d_pitch});
        acc[k] = kGravityMps2 * (r * s.causal_g) - gravity;
        peak_horizontal = std::max(peak_horizontal, std::hypot(acc[k].x(), acc[k].y()));
        lost = lost || s.interpolated;
    }
    bool saturated = false;
    for (const BufferedSample& s : samples) {
        saturated = saturated || s.saturated;
    }

    // Zero-velocity compensation: a constant acceleration that brings v back to 0 at release.
    const std::span<Eigen::Vector3d> work_span(work);
    integrate(config.integrator, acc, work_span, dt);
    const Eigen::Vector3d bias = (work[n - 1U] - work[0]) / (last * dt);
    for (Eigen::Vector3d& a : acc) {
        a -= bias;
    }
    // Double integration: velocity into `work`, then position in place.
    integrate(config.integrator, acc, work_span, dt);
    integrate(config.integrator, work_span, work_span, dt);

    result.displacement_m = work[n - 1U];
    result.distance_m = std::hypot(result.displacement_m.x(), result.displacement_m.y());
    result.peak_accel_lsb = lsb_mps2 > 0.0 ? peak_horizontal / lsb_mps2 : 0.0;
    if (input.want_path) {
        result.path.reserve(n);
        for (std::size_t k = 0; k < n; ++k) {
            result.path.push_back(PathPoint{samples[input.press + k].t_s, work[k]});
        }
    }

    double confidence = 1.0;
    if (result.peak_accel_lsb < kLowSignalLsb) {
        result.reasons |= ConfidenceReason::LowSignal;
        confidence *= kLowSignalFactor;
    }
    if (lost) {
        result.reasons |= ConfidenceReason::LostFrames;
        confidence *= kLostFramesFactor;
    }
    if (saturated) {
        result.reasons |= ConfidenceReason::Saturation;
        confidence *= kSaturationFactor;
    }
    if (input.by_time_limit) {
        confidence *= kTimeLimitFactor;
    }
    if (!result.displacement_m.allFinite()) {  // only from non-finite input; never report NaN
        result.displacement_m.setZero();
        result.distance_m = 0.0;
        result.path.clear();
        confidence = 0.0;
    }
    result.confidence = confidence;
    return result;
}

}  // namespace zstar::core
