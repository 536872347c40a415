// The error model of a stroke (core/METHODS.md, "Error model"): the predicted 1-sigma error of
// `distance`, in metres, from quantities measured on the stroke itself (rest noise, rest
// lengths, tilt change, window length, peak signal against one count, lost samples, the drift
// the de-drift removed, how much the tilt interpolation moved the result). Every term is a
// physical error propagation through the double integration with de-drift, scaled by one
// dimensionless constant fitted on the simulated data sets (ErrorModel); none depends on the
// shape of the motion.
#pragma once

#include <array>
#include <cstddef>

namespace zstar::core {

/// What the solver measured on one stroke. SI units (m, s, m/s^2, rad).
struct ErrorInputs {
    double dt_s = 1.0 / 120.0;          ///< sample interval
    double window_s = 0;                ///< T: length of the integration window
    double lsb_mps2 = 0;                ///< one count, as acceleration
    double rest_noise_mps2 = 0;         ///< per-axis RMS deviation of the raw rest readings
    std::size_t pre_rest_samples = 0;   ///< samples averaged for the gravity direction before
    std::size_t post_rest_samples = 0;  ///< ... and after (0: no rest on that side)
    double tilt_change_rad = 0;         ///< angle between the two rests' gravity directions
    double rest_norm_error = 0;         ///< mean | |rest reading| / 1 g - 1 | of both rests
    double drift_velocity_mps = 0;      ///< |horizontal v(end) - v(start)| removed by de-drift
    double interp_change_m = 0;  ///< |displacement(tilt linear in time) - result|, horizontal
    /// |displacement| a tilt drifting at 1 rad/s, linear in time from the first rest's centre
    /// to the second's, would leave in the result (m per rad/s): the drift the rests cannot
    /// tell from the stroke's own rotation
    double posture_m_per_radps = 0;
    /// thesis only: |distance - the default method's distance on the same record| plus 0.47 of
    /// that distance's own uncertainty (solve_thesis; 0: no reference solved)
    double reference_m = 0;
    double peak_accel_mps2 = 0;    ///< peak horizontal motion acceleration
    double mean_jerk_mps3 = 0;     ///< mean |d a_h / dt| over the window (total variation / T)
    double threshold_mps2 = 0;     ///< motion threshold of the boundary search (larger side)
    double edge_accel_mps2 = 0;    ///< mean |a_h| over the window's first and last samples
    double lost_cubed_s3 = 0;      ///< sum over lost-sample runs inside the window of (len)^3
    std::size_t lost_samples = 0;  ///< interpolated samples inside the window
    double distance_m = 0;         ///< the reported horizontal distance
    bool motion_in_rest = false;   ///< a rest moved: the zero-velocity assumption is weak
    bool short_rest = false;       ///< less rest than a stroke should have on a side
    bool saturated = false;        ///< counts at the sensor's limits
    bool time_limit = false;       ///< finalised by the time limit, not by seen rest
    bool too_short = false;        ///< fewer samples than a stroke can have
};

/// One-sigma contributions, metres. The uncertainty is their root sum of squares.
struct ErrorTerms {
    double noise = 0;         ///< white noise, double-integrated with de-drift over T
    double quantisation = 0;  ///< 8-bit steps, correlated over the time the signal needs per count
    double rest_pin = 0;      ///< gravity directions known only to the rests' mean error
    double tilt = 0;          ///< tilt change between the rests the interpolation may misplace
    double interp = 0;        ///< sensitivity of the result to the tilt interpolation
    double posture = 0;       ///< slow postural tilt drift, linear in time through the stroke
    double drift = 0;         ///< residual of a non-constant bias after the linear de-drift
    double scale = 0;         ///< sensor scale / cross-axis / bias error, proportional to distance
    double weak = 0;          ///< signal lost under one count (peak near 1 LSB)
    double boundary = 0;      ///< motion under the threshold outside the window
    double edge = 0;          ///< motion still present at the window's ends
    double lost = 0;          ///< lost samples filled by linear interpolation
    double gaps = 0;          ///< what a filled gap does to the boundaries and the tilt timing
    double faults = 0;        ///< moving or short rests, saturation, time limit, too short
    double reference = 0;     ///< how far a better method's answer on the same record lies
    double floor = 0;         ///< the smallest error the model admits

    [[nodiscard]] double total() const noexcept;
};

/// Dimensionless constants of the error model (each multiplies one term's physical unit;
/// 1 would be the textbook propagation). Fitted by bench/fit_uncertainty.py: see
/// core/METHODS.md for how and on which recordings.
struct ErrorModel {
    double noise = 1.0;
    double quantisation = 1.0;
    double rest_pin = 1.0;
    double tilt = 0.0;
    double interp = 0.0;
    /// RMS rate of the slow postural tilt drift, rad/s (times posture_m_per_radps)
    double posture = 0.0;
    double drift = 0.0;
    double scale = 0.0;
    double weak = 0.0;
    double boundary = 0.0;
    double edge = 0.0;
    double lost = 1.0;
    /// Fraction of the distance when samples inside the window were filled in: the gap hides
    /// acceleration from the boundary search and puts velocity into the residual that the tilt
    /// timing reads as leak.
    double gaps = 0.0;
    /// Times reference_m: the thesis method judged by the default method on the same record.
    double reference = 0.0;
    double motion_in_rest = 0.0;  ///< fraction of the distance (plus drift) a moving rest adds
    double short_rest = 0.15;     ///< fraction of the distance: a short rest may still be motion
    double saturation = 0.3;      ///< fraction of the distance
    double time_limit = 0.3;      ///< fraction of the distance
    double floor_m = 0.0005;      ///< floor, metres
    /// Noise at this many counts and more makes quantisation white (dither).
    double dither_lsb = 0.5;
    /// 1-sigma error across the displacement over the one along it (horizontal_covariance):
    /// the largest errors (the tilt's leak, the postural drift) point anywhere.
    double cross_track = 1.0;
};

/// The constants for the `default` and the `thesis` method; for the thesis method judged by
/// the default method's answer on the same record (ErrorInputs::reference_m).
ErrorModel default_error_model() noexcept;
ErrorModel thesis_error_model() noexcept;
ErrorModel thesis_reference_error_model() noexcept;

/// Every term in metres (finite, >= 0 for any finite or non-finite input).
ErrorTerms error_terms(const ErrorInputs& in, const ErrorModel& model) noexcept;

/// The covariance of the horizontal displacement (m^2: xx, xy, yy, in the displacement's own
/// frame): `uncertainty_m` along the displacement's direction, `cross_track` times it across.
/// Without a direction (a zero displacement) it is round, with the mean of the two variances.
/// Finite and positive semi-definite for any input.
std::array<double, 3> horizontal_covariance(double dx_m,
                                            double dy_m,
                                            double uncertainty_m,
                                            double cross_track) noexcept;

/// confidence = 1 / (1 + (uncertainty / kConfidenceScaleM)^2): 1 for a perfect stroke, 0.9 at
/// 1.3 mm, 0.5 at 4 mm, 0.2 at 8 mm (documented in proto/PROTOCOL.md and core/METHODS.md).
inline constexpr double kConfidenceScaleM = 0.004;
/// The uncertainty of a stroke that could not be measured at all (confidence 0).
inline constexpr double kNoMeasurementUncertaintyM = 1.0;
double confidence_from_uncertainty(double uncertainty_m) noexcept;

}  // namespace zstar::core
