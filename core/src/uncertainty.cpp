// The per-stroke error model (core/METHODS.md, "Error model").
#include "zstar/core/uncertainty.hpp"

#include <algorithm>
#include <cmath>

#include "zstar/core/types.hpp"

namespace zstar::core {

namespace {

/// x if finite and positive, else 0.
double pos(double x) noexcept {
    return std::isfinite(x) && x > 0 ? x : 0.0;
}

double sq(double x) noexcept {
    return x * x;
}

/// Per-axis variance of a rest mean of `n` samples: white noise averages down, the quantisation
/// step of an undithered rest does not (`undithered` in [0, 1]). No rest (n = 0): 0 here, the
/// prior kNoRestTiltRad stands in for it.
double rest_mean_variance(double noise, double lsb, std::size_t n, double undithered) noexcept {
    if (n == 0) {
        return 0.0;
    }
    return sq(noise) / static_cast<double>(n) + sq(lsb) / 12.0 * undithered;
}

/// No rest on a side: the gravity direction is borrowed from the other side or the window's
/// end, known to some 0.05 rad (a prior, not fitted: no such stroke in the data sets).
constexpr double kNoRestTiltRad = 0.05;
/// A stroke too short to measure: at least its own distance plus a typical 2 cm stroke.
constexpr double kTooShortM = 0.02;

}  // namespace

double ErrorTerms::total() const noexcept {
    const double s = sq(noise) + sq(quantisation) + sq(rest_pin) + sq(tilt) + sq(interp) +
                     sq(posture) + sq(drift) + sq(scale) + sq(weak) + sq(boundary) + sq(edge) +
                     sq(lost) + sq(gaps) + sq(faults) + sq(reference) + sq(floor);
    // A sum that overflowed says nothing was measured, not that nothing is wrong.
    return std::isfinite(s) ? std::sqrt(s) : kNoMeasurementUncertaintyM;
}

ErrorTerms error_terms(const ErrorInputs& in, const ErrorModel& m) noexcept {
    ErrorTerms e;
    const double dt = pos(in.dt_s) > 0 ? in.dt_s : 1.0 / 120.0;
    const double t = std::max(pos(in.window_s), dt);
    const double lsb = pos(in.lsb_mps2) > 0 ? in.lsb_mps2 : kGravityMps2 / 63.0;
    const double noise = pos(in.rest_noise_mps2);
    const double dist = pos(in.distance_m);
    // A white acceleration error of variance s^2 per sample is a velocity random walk of
    // density s^2 dt; after the linear de-drift (a Brownian bridge in velocity) the position at
    // the end has variance s^2 dt T^3 / 12.
    const double bridge = std::sqrt(dt * t * t * t / 12.0);
    e.noise = m.noise * noise * bridge;
    // Quantisation: an error of lsb/sqrt(12) that stays put while the signal moves by less than
    // one count, i.e. correlated over lsb / |da/dt| (between one sample and the window). Noise of
    // dither_lsb counts or more decorrelates it sample by sample.
    const double undithered = std::exp(-sq(noise / (std::max(m.dither_lsb, 1e-9) * lsb)));
    const double jerk = pos(in.mean_jerk_mps3);
    const double tau_q = jerk > 0 ? std::clamp(lsb / jerk, dt, t) : t;
    const double tau = dt + (tau_q - dt) * undithered;
    e.quantisation = m.quantisation * lsb / std::sqrt(12.0) * std::sqrt(tau * t * t * t / 12.0);
    // The gravity directions' errors at both ends, interpolated across the window: the constant
    // part is removed by the de-drift, the difference is a ramp b t / T whose position error at
    // the end is b T^2 / 12.
    const double var_pin = rest_mean_variance(noise, lsb, in.pre_rest_samples, undithered) +
                           rest_mean_variance(noise, lsb, in.post_rest_samples, undithered);
    const double no_rest =
        (in.pre_rest_samples == 0 ? 1.0 : 0.0) + (in.post_rest_samples == 0 ? 1.0 : 0.0);
    e.rest_pin = std::sqrt(sq(m.rest_pin) * var_pin + no_rest * sq(kNoRestTiltRad * kGravityMps2)) *
                 t * t / 12.0;
    // The tilt change itself: placed by the interpolation, not measured inside the stroke; a
    // mistimed change of theta leaves up to g theta T^2 / 12.
    e.tilt = m.tilt * kGravityMps2 * pos(in.tilt_change_rad) * t * t / 12.0;
    // How far the progress interpolation moved the result from the time interpolation: the
    // result's sensitivity to the unknown timing of the rotation.
    e.interp = m.interp * pos(in.interp_change_m);
    // A hand at rest is never quite still: its tilt drifts slowly, linearly in time through the
    // rests and the stroke alike. The rests' means sit at their own centres, outside the
    // window, so the drift between them is taken for the stroke's rotation and placed by its
    // progress; no reading in one stroke tells the two apart (a drift rate measured on a 0.35 s
    // rest is lost in tremor). The model carries it at an RMS rate.
    e.posture = m.posture * pos(in.posture_m_per_radps);
    // The drift the linear de-drift removed: exact for a constant bias, a residual for any
    // other; scaled by the window (velocity x time).
    e.drift = m.drift * pos(in.drift_velocity_mps) * t;
    // Scale, cross-axis and bias errors of the sensor act on the whole distance; a rest reading
    // away from 1 g says the calibration is off.
    e.scale = m.scale * dist * (1.0 + 10.0 * pos(in.rest_norm_error));
    // A peak near one count: the part of the signal under one step is lost to quantisation
    // (relative error ~ (1 count / peak)^2, less with dither), of the measured distance or of the
    // largest motion that stays under half a count (lsb/2 over T: lsb T^2 / 16), whichever is
    // larger: a stroke that reads nothing has not shown that nothing moved.
    const double peak = pos(in.peak_accel_mps2);
    const double rel = peak > 0 ? std::min(1.0, sq(lsb / peak)) : 1.0;
    const double hidden = lsb * t * t / 16.0;
    e.weak = m.weak * rel * (0.25 + 0.75 * undithered) * std::max(dist, hidden);
    // Motion under the threshold outside the window: up to tau for about a sample at each end,
    // carried to the end of the window as velocity.
    e.boundary = m.boundary * pos(in.threshold_mps2) * dt * t;
    // Acceleration left at the window's ends (the window cuts into the motion): it acts for
    // about as long as the ends are uncertain and is carried over the window.
    e.edge = m.edge * pos(in.edge_accel_mps2) * t * t / 12.0;
    // Lost samples filled linearly: the acceleration's curvature over a run of L samples is
    // missed, a velocity error ~ a (L dt)^3 / T^2 per run, carried over the window.
    e.lost = m.lost * peak * pos(in.lost_cubed_s3) / (t * t) * t;
    // A filled gap also hides acceleration from the boundary search and adds velocity to the
    // residual that the tilt timing takes for gravity leak: a share of the distance.
    e.gaps = in.lost_samples > 0 ? m.gaps * dist : 0.0;
    // The thesis method's errors are mostly its own choices (button edges, a constant
    // correction, the filter's delay): the default method's answer on the same record, which
    // makes none of them, shows how far off it is, give or take that answer's own uncertainty.
    e.reference = m.reference * pos(in.reference_m);
    double faults = 0;
    if (in.motion_in_rest) {
        faults += sq(m.motion_in_rest * (dist + pos(in.drift_velocity_mps) * t));
    }
    if (in.short_rest) {
        faults += sq(m.short_rest * dist);
    }
    if (in.saturated) {
        faults += sq(m.saturation * dist);
    }
    if (in.time_limit) {
        faults += sq(m.time_limit * dist);
    }
    if (in.too_short) {
        faults += sq(dist + kTooShortM);
    }
    e.faults = std::sqrt(faults);
    e.floor = pos(m.floor_m);
    return e;
}

std::array<double, 3> horizontal_covariance(double dx_m,
                                            double dy_m,
                                            double uncertainty_m,
                                            double cross_track) noexcept {
    const double along = sq(pos(uncertainty_m));
    const double across = sq(pos(cross_track)) * along;
    const double length = std::hypot(dx_m, dy_m);
    if (!(length > 0) || !std::isfinite(length)) {
        const double round = (along + across) / 2.0;
        return {round, 0.0, round};
    }
    const double c = dx_m / length;
    const double s = dy_m / length;
    // R diag(along, across) R^T, R the rotation to the displacement's direction.
    return {
        along * c * c + across * s * s, (along - across) * c * s, along * s * s + across * c * c};
}

double confidence_from_uncertainty(double uncertainty_m) noexcept {
    if (!(uncertainty_m >= 0) || !std::isfinite(uncertainty_m)) {
        return 0.0;
    }
    return 1.0 / (1.0 + sq(uncertainty_m / kConfidenceScaleM));
}

ErrorModel default_error_model() noexcept {
    // bench/fit_uncertainty.py on the shared replica, full and faults sets and eight held-out
    // sets of the shared simulator (core/METHODS.md), with four priors held: the postural drift
    // at 0.002 rad/s (0.11 deg/s; a fit with both free puts it at 0.0025 and interp at 0, the
    // two being nearly collinear), interp at 0.2 (a rotation that follows the motion, its
    // timing known to a fifth of the time-linear alternative), rest_pin and weak at the values
    // an earlier fit found (the data sets have no short rests, and the weak term keeps a stroke
    // with no signal from a zero uncertainty). Saturation, time limit and short rests are
    // priors too.
    ErrorModel m;
    m.noise = 0.228;
    m.quantisation = 0.0;
    m.rest_pin = 0.185;
    m.tilt = 0.0;
    m.interp = 0.2;
    m.posture = 0.002;
    m.drift = 0.138;
    m.scale = 0.0177;
    m.weak = 0.248;
    m.boundary = 0.0;
    m.edge = 0.410;
    m.lost = 0.0;
    m.gaps = 0.0344;
    m.motion_in_rest = 0.0;
    m.floor_m = 0.0;
    // The mean squared error across the displacement over the one along it, both in units of
    // the uncertainty, on the same recordings: 0.91.
    m.cross_track = 0.95;
    return m;
}

ErrorModel thesis_error_model() noexcept {
    // Fitted like the default's: only the drift removed by the constant correction, the motion
    // left at the button edges (the uncompensated filter delay) and a floor carry weight.
    ErrorModel m;
    m.noise = 0.0;
    m.quantisation = 0.0;
    m.rest_pin = 0.0;
    m.drift = 0.352;
    m.scale = 0.0;
    m.weak = 0.0;
    m.edge = 0.27;
    m.lost = 1.0;
    m.floor_m = 0.0114;
    // Its error is mostly along the stroke (the button edges cut it short): the mean squared
    // error across it over the one along, in units of the uncertainty, is 0.19.
    m.cross_track = 0.43;
    return m;
}

ErrorModel thesis_reference_error_model() noexcept {
    // The thesis method judged by the default method on the same record: its error is the gap
    // between the two answers plus the default's own error, so the 1-sigma band is the gap plus
    // 0.47 of the default's uncertainty (solve_thesis), constant 1, not fitted. The measured
    // terms add nothing to it (a free fit gives them under 1 % of the variance); the faults
    // keep their priors.
    ErrorModel m;
    m.noise = 0.0;
    m.quantisation = 0.0;
    m.rest_pin = 0.0;
    m.lost = 0.0;
    m.reference = 1.0;
    m.floor_m = 0.0;
    // Its sideways error is nearly as large as the one along the stroke in units of this
    // uncertainty (mean squares 0.95 against 1.23 on the fitted recordings): 0.88.
    m.cross_track = 0.88;
    return m;
}

}  // namespace zstar::core
