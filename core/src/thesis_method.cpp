// The `thesis` stroke method: the 2010 thesis's chapter 3 as written (docs/algorithm.md section 1,
// steps 3-8), with the choices it leaves open taken from the reference implementation.
#include <algorithm>
#include <cmath>
#include <utility>

#include "zstar/core/attitude.hpp"
#include "zstar/core/error_geometry.hpp"
#include "zstar/core/integrator.hpp"
#include "zstar/core/stroke_solver.hpp"
#include "zstar/core/uncertainty.hpp"

namespace zstar::core {

namespace {

/// Peak horizontal acceleration below this many counts sets LowSignal.
constexpr double kLowSignalLsb = 1.5;

/// Mean and per-axis RMS deviation of the raw readings over samples [first, last), in g.
struct RestStats {
    Eigen::Vector3d mean{0, 0, 1};
    double axis_rms = 0;
};

RestStats rest_stats(std::span<const BufferedSample> samples, std::size_t first, std::size_t last) {
    RestStats r;
    if (last <= first) {
        return r;
    }
    Eigen::Vector3d sum{0, 0, 0};
    for (std::size_t k = first; k < last; ++k) {
        sum += samples[k].accel_g;
    }
    const auto count = static_cast<double>(last - first);
    r.mean = sum / count;
    double sq = 0;
    for (std::size_t k = first; k < last; ++k) {
        sq += (samples[k].accel_g - r.mean).squaredNorm();
    }
    r.axis_rms = std::sqrt(sq / count / 3.0);
    return r;
}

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

StrokeResult measure(const StrokeInput& input,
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
        result.uncertainty_m = kNoMeasurementUncertaintyM;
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
    std::size_t lost = 0;
    std::size_t run = 0;
    double lost_cubed = 0;
    const auto close_run = [&] {
        const double len = static_cast<double>(run) * input.dt_s;
        lost_cubed += len * len * len;
        run = 0;
    };
    for (std::size_t k = 0; k < n; ++k) {
        const BufferedSample& s = samples[input.press + k];
        const double w = static_cast<double>(k) / last;
        const Eigen::Matrix3d r =
            nav_from_body(Tilt{before.roll_rad + w * d_roll, before.pitch_rad + w * d_pitch});
        acc[k] = kGravityMps2 * (r * s.causal_g) - gravity;
        peak_horizontal = std::max(peak_horizontal, std::hypot(acc[k].x(), acc[k].y()));
        lost += s.interpolated ? 1U : 0U;
        if (s.interpolated) {
            ++run;
        } else {
            close_run();
        }
    }
    close_run();
    bool saturated = false;
    for (const BufferedSample& s : samples) {
        saturated = saturated || s.saturated;
    }

    // Zero-velocity compensation: a constant acceleration that brings v back to 0 at release.
    const std::span<Eigen::Vector3d> work_span(work);
    integrate(config.integrator, acc, work_span, dt);
    const Eigen::Vector3d drift_dv = work[n - 1U] - work[0];
    const Eigen::Vector3d bias = drift_dv / (last * dt);
    // What the error model needs (uncertainty.hpp), before the correction changes `acc`.
    ErrorInputs err;
    err.dt_s = dt;
    err.window_s = last * dt;
    err.lsb_mps2 = lsb_mps2;
    const RestStats rest1 = rest_stats(samples, 0, input.press);
    const RestStats rest2 = rest_stats(samples, input.release, size);
    err.rest_noise_mps2 =
        std::sqrt((rest1.axis_rms * rest1.axis_rms + rest2.axis_rms * rest2.axis_rms) / 2.0) *
        kGravityMps2;
    err.pre_rest_samples = pre_rest;
    err.post_rest_samples = post_rest;
    if (rest1.mean.norm() > 0 && rest2.mean.norm() > 0) {
        err.tilt_change_rad =
            std::acos(std::clamp(rest1.mean.normalized().dot(rest2.mean.normalized()), -1.0, 1.0));
    }
    err.rest_norm_error =
        (std::abs(rest1.mean.norm() - 1.0) + std::abs(rest2.mean.norm() - 1.0)) / 2.0;
    err.drift_velocity_mps = drift_dv.head<2>().norm();
    double variation = 0;
    for (std::size_t k = 1; k < n; ++k) {
        variation += (acc[k].head<2>() - acc[k - 1].head<2>()).norm();
    }
    err.mean_jerk_mps3 = variation / err.window_s;
    const std::size_t ends = std::min<std::size_t>(3, n);
    double edge = 0;
    for (std::size_t k = 0; k < ends; ++k) {
        edge += acc[k].head<2>().norm() + acc[n - 1U - k].head<2>().norm();
    }
    err.edge_accel_mps2 = edge / static_cast<double>(2 * ends);
    err.lost_samples = lost;
    err.lost_cubed_s3 = lost_cubed;
    // The tilt runs linearly in time across [press, release]; each rest's mean angle stands for
    // the middle of that rest.
    const double centre1 = 0.5 * static_cast<double>(input.press - 1);
    const double centre2 = 0.5 * static_cast<double>(input.release + size - 1);
    err.posture_m_per_radps =
        posture_sensitivity(n,
                            dt,
                            (static_cast<double>(input.press) - centre1) * dt,
                            (centre2 - centre1) * dt,
                            [last](std::size_t k) { return static_cast<double>(k) / last; });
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

    if (result.peak_accel_lsb < kLowSignalLsb) {
        result.reasons |= ConfidenceReason::LowSignal;
    }
    if (lost > 0) {
        result.reasons |= ConfidenceReason::LostFrames;
    }
    if (saturated) {
        result.reasons |= ConfidenceReason::Saturation;
    }
    bool finite = true;
    if (!result.displacement_m.allFinite()) {  // only from non-finite input; never report NaN
        result.displacement_m.setZero();
        result.distance_m = 0.0;
        result.path.clear();
        finite = false;
    }
    err.peak_accel_mps2 = peak_horizontal;
    err.distance_m = result.distance_m;
    err.saturated = saturated;
    err.time_limit = input.by_time_limit;
    result.error_inputs = err;
    result.uncertainty_m =
        finite ? error_terms(err, config.error_model).total() : kNoMeasurementUncertaintyM;
    result.confidence = finite ? confidence_from_uncertainty(result.uncertainty_m) : 0.0;
    return result;
}

}  // namespace

/// Phi^-1(0.68): the share of a Gaussian below k sigmas is 0.68 (see solve_thesis).
constexpr double kReferenceSigmas = 0.47;

StrokeResult solve_thesis(const StrokeInput& input,
                          const ThesisMethodConfig& config,
                          SolverScratch& scratch,
                          const DefaultMethodConfig* reference) {
    StrokeResult result = measure(input, config, scratch);
    const ErrorModel* model = &config.error_model;
    if (reference != nullptr && result.uncertainty_m < kNoMeasurementUncertaintyM) {
        // The default method on the same record (no path: only its distance and uncertainty
        // are read). It reuses the scratch: measure() is done with it.
        StrokeInput ref_input = input;
        ref_input.want_path = false;
        const StrokeResult ref = solve_default(ref_input, *reference, scratch);
        if (ref.uncertainty_m < kNoMeasurementUncertaintyM) {
            // The thesis's error is the gap to the reference plus the reference's own error,
            // e = gap + e_ref: a known offset, not noise. |e| stays within |gap| + k sigma_ref
            // as often as e_ref stays under k of its sigmas on the gap's side, Phi(k): k =
            // 0.47 makes that 68 %, a 1-sigma band (the default method's calibration,
            // core/METHODS.md, keeps sigma_ref honest).
            result.error_inputs.reference_m =
                std::abs(result.distance_m - ref.distance_m) + kReferenceSigmas * ref.uncertainty_m;
            model = &config.reference_error_model;
            result.uncertainty_m = error_terms(result.error_inputs, *model).total();
            result.confidence = confidence_from_uncertainty(result.uncertainty_m);
        }
    }
    return with_covariance(std::move(result), model->cross_track);
}

}  // namespace zstar::core
