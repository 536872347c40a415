// From a buffered stroke (rest, motion, rest) to a displacement: the `thesis` method as the
// 2010 thesis wrote it, and the `default` method (docs/algorithm.md B.0-B.10).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "zstar/core/fir_filter.hpp"
#include "zstar/core/integrator.hpp"
#include "zstar/core/types.hpp"
#include "zstar/core/uncertainty.hpp"

namespace zstar::core {

/// One sample as the pipeline buffers it.
struct BufferedSample {
    double t_s = 0;
    Eigen::Vector3d accel_g{0, 0, 0};  ///< calibrated specific force, body frame, in g
    /// Causal FIR output at this sample (no delay alignment). Pipeline fills it for the thesis
    /// method only, the one that reads it; with the default method it stays zero.
    Eigen::Vector3d causal_g{0, 0, 0};
    bool pressed = false;       ///< stroke button after debounce
    bool interpolated = false;  ///< filled in for a lost sample
    bool saturated = false;     ///< a raw count at the sensor's limits
};

/// The record a solver works on: rest before, the button-held part, rest after.
struct StrokeInput {
    std::uint8_t sensor = 0;
    std::uint32_t stroke = 0;
    std::span<const BufferedSample> samples;
    std::size_t press = 0;      ///< index of the first pressed sample
    std::size_t release = 0;    ///< index of the first released sample after the stroke
    double dt_s = 1.0 / 120.0;  ///< sample interval
    double lsb_g = 1.0 / 63.0;  ///< one count, in g
    bool by_time_limit = false;
    bool want_path = true;
};

/// The thesis as written (chapter 3): causal FIR output (no delay alignment), button boundaries,
/// tilt from the mean roll/pitch over the whole rest before and after (the input's samples before
/// `press` and from `release` on), linear interpolation of roll and pitch over the stroke, yaw 0,
/// constant zero-velocity correction, Simpson 1/3 integration twice; the window is
/// [press, release] inclusive. Choices the thesis leaves open follow the reference
/// implementation: integrators start from zero, the first 20 filtered samples of a recording
/// repeat the 21st (done by the pipeline), rests shorter than 3 samples give no result.
struct ThesisMethodConfig {
    IntegratorKind integrator = IntegratorKind::Simpson13;
    std::size_t min_rest_samples = 3;
    /// The error model's constants for this method (uncertainty.hpp), on its own ...
    ErrorModel error_model = thesis_error_model();
    /// ... and when the default method's answer on the same record is known (solve_thesis
    /// with a reference, as the pipeline calls it).
    ErrorModel reference_error_model = thesis_reference_error_model();
};

/// Tunables of the default method (docs/algorithm.md B.1-B.6). Times in seconds (converted to whole
/// samples with the input's dt), accelerations in counts (LSB, the input's lsb_g).
struct DefaultMethodConfig {
    FirConfig fir;  ///< the zero-phase low-pass run centred on the whole record (B.2)
    /// Both integration stages (B.6); Trapezoid is exact for band-limited rest-to-rest data.
    IntegratorKind integrator = IntegratorKind::Trapezoid;
    // Boundary refinement (B.1): widen the button window out to the true rest, never narrow it.
    /// The reference slice before the press spans [press - far, press - near], the one after the
    /// release [release + near, release + far]: far enough from the button edges that a human
    /// timing error of up to ~0.2 s keeps them at rest. When the preferred slice is not quiet
    /// (see ref_quiet_lsb), the quietest slice of that length starting within ref_search_s of
    /// it is used instead.
    double ref_slice_near_s = 0.25;
    double ref_slice_far_s = 0.40;  ///< see ref_slice_near_s
    double ref_quiet_lsb = 1.0;     ///< a reference slice is quiet if no filtered sample deviates
                                    ///< from its mean by more than this many counts
    /// How far a reference slice that is not quiet may move to find a quieter one. Tremor of
    /// 1-1.3 counts makes most slices "not quiet"; searching the whole record before the press
    /// then found the rest before the previous stroke, in another attitude, and the whole search
    /// range looked like motion (held-out `full` corpora A+B+C: 0.641 -> 0.624 cm RMS with this
    /// bound alone).
    double ref_search_s = 0.10;
    double threshold_lsb = 1.0;    ///< motion threshold on the filtered |f - f_ref|: at least
                                   ///< this many counts ...
    double threshold_sigma = 3.5;  ///< ... and at least this many RMS deviations of the slice
    unsigned consecutive = 3;      ///< samples in a row above the threshold that mark motion
    /// From a threshold crossing, trace |f - f_ref| back (onset) or on (end) to this fraction of
    /// the threshold and extrapolate linearly to zero; 0 takes the crossing itself. Off by
    /// default: on the simulated sets it did not beat a plain margin and made outliers worse.
    double trace_fraction = 0.0;
    /// Added on both sides of the refined window. B.1 suggests 0.10-0.15 s (the threshold is
    /// crossed some 30 ms after a minimum-jerk onset); every extra rest sample also brings attitude
    /// drift and noise into the window, and 0.05 s was the better trade on the simulated sets
    /// (0.06 before ref_search_s: windows widened by a wrong reference needed less of it).
    double margin_s = 0.05;
    // Rest windows and gravity directions (B.4, B.5).
    double rest_window_s = 0.35;  ///< rest averaged for the gravity direction on each side,
                                  ///< next to the window minus the FIR half-length (guard)
    double min_rest_s = 0.15;     ///< less usable rest than this on a side sets
                                  ///< ShortPreRest / ShortPostRest
    /// Each rest sample counts with weight (its distance from the rest's far end)^power, so
    /// that the mean stands nearer the window (0 = the plain mean). The attitude drifts and the
    /// wrist turns between the rest and the motion; 0.5 brings the mean's centre from half to 0.4
    /// of the rest away from the window, at 6 % more noise (held-out `full` corpora A+B+C: 0.606
    /// -> 0.580 cm RMS; 1 was no better and noisier).
    double rest_weight_power = 0.5;
    bool progress_interpolation = true;  ///< B.3: the gravity direction follows path progress
    /// Integration passes: 1 = tilt linear in time only; each further pass re-derives the
    /// progress from the last pass's path (B.3 uses 2; in-step rotation converges by the 3rd).
    unsigned passes = 4;
    /// A pass after the second is kept only if it moves the endpoint less than this times the
    /// previous pass did (a contracting iteration); otherwise the previous pass stands.
    double pass_contraction = 0.5;
    double progress_min_chord_m = 0.003;  ///< below this horizontal chord, keep linear in time
    /// Tilt timing from the velocity residual (METHODS.md "Tilt timing"): a tilt profile that is
    /// early or late leaks gravity, and the leak's velocity along the tilt direction says by how
    /// much; the kept profile is shifted in time to cancel it. A shift of more than this fraction
    /// of the window is taken for no timing error (a filled gap, a cut boundary) and not made;
    /// 0 turns the step off.
    double timing_max_shift = 0.5;
    /// Only when the rests' gravity directions differ by at least this (degrees): below, the
    /// leak is too small against noise to time anything.
    double timing_min_tilt_deg = 0.5;
    /// Only when the residual across the tilt direction is at most this times the part along it:
    /// what is across (noise, a cut boundary, a filled gap) is as large along it, and then the
    /// along part is no leak either.
    double timing_max_across = 1.0;
    unsigned timing_steps = 2;  ///< Newton steps on the residual, one integration pass each
    bool scale_trim = false;    ///< B.4: divide by |mean rest reading| (interpolated), so the
                                ///< rest reads exactly 1 g on both sides
    // Uncertainty and confidence.
    double low_signal_lsb = 1.5;  ///< peak horizontal motion acceleration below this many
                                  ///< counts sets LowSignal
    /// The error model's constants (uncertainty.hpp); confidence follows from the uncertainty.
    ErrorModel error_model = default_error_model();
};

/// Scratch buffers, sized once (reserve) so solving allocates nothing but the result's path.
struct SolverScratch {
    /// a-d: both methods' working arrays; e, f: the default method's second navigation-frame
    /// acceleration and position, so that a rejected integration pass need not be recomputed.
    std::vector<Eigen::Vector3d> a, b, c, d, e, f;
    /// The default method's zero-phase filter, designed once at set-up (prepare()). A solver
    /// given a scratch without it, or with another design, builds its own (and allocates).
    std::optional<FirFilter> fir;

    void reserve(std::size_t n);
    /// reserve(n) and design the filter: after this, solving allocates only the result's path.
    void prepare(std::size_t n, const FirConfig& fir_config);
};

/// Both return a result with confidence and reasons; a stroke that cannot be solved (no rest at
/// all, too short) has confidence 0 and its reasons set, never NaN.
/// With `reference`, the thesis method's uncertainty also measures how far the default method's
/// answer on the same record lies (ErrorInputs::reference_m; the pipeline passes its default
/// configuration); the thesis's own result does not change.
StrokeResult solve_thesis(const StrokeInput& input,
                          const ThesisMethodConfig& config,
                          SolverScratch& scratch,
                          const DefaultMethodConfig* reference = nullptr);
StrokeResult solve_default(const StrokeInput& input,
                           const DefaultMethodConfig& config,
                           SolverScratch& scratch);

}  // namespace zstar::core
