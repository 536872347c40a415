// The `default` stroke method on strokes synthesised here: exact recovery without noise, tilt at
// rest, boundary refinement (widen only), progress-weighted tilt, and the degenerate inputs.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "zstar/core/stroke_solver.hpp"
#include "zstar/core/types.hpp"
#include "zstar/core/uncertainty.hpp"

namespace zstar::core::default_method_test {
namespace {

constexpr double kRateHz = 120.0;
constexpr double kDt = 1.0 / kRateHz;
constexpr double kLsb = 1.0 / 63.0;
constexpr double kDeg = std::numbers::pi / 180.0;

/// Minimum-jerk profile s(tau) and its second derivative, tau in [0, 1].
double min_jerk(double tau) {
    tau = std::clamp(tau, 0.0, 1.0);
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
}
double min_jerk_dd(double tau) {
    if (tau <= 0.0 || tau >= 1.0) {
        return 0.0;
    }
    return 60.0 * tau - 180.0 * tau * tau + 120.0 * tau * tau * tau;
}

Eigen::Matrix3d nav_from_body_rp(double roll, double pitch) {
    const Eigen::Matrix3d rx = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d ry =
        Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()).toRotationMatrix();
    return ry * rx;
}

/// One straight minimum-jerk stroke between rests, and its button.
struct StrokeSpec {
    double pre_s = 1.2;
    double duration_s = 0.6;
    double post_s = 0.6;
    double distance_m = 0.03;
    double heading_rad = 0.7;
    double roll_rad = 12.0 * kDeg;
    double pitch_rad = -20.0 * kDeg;
    double d_roll_rad = 0.0;  ///< rotation during the stroke, in step with the motion
    double d_pitch_rad = 0.0;
    double rotation_lag_s = 0.0;    ///< the rotation's profile runs this much after the motion's
    double drift_roll_radps = 0.0;  ///< postural drift: roll turning linearly in time throughout
    double press_lag_s = 0.0;       ///< button press minus motion onset
    double release_lag_s = 0.0;     ///< button release minus motion end
    bool quantise = false;
};

struct Synth {
    std::vector<BufferedSample> samples;
    std::size_t press = 0;
    std::size_t release = 0;
    Eigen::Vector3d displacement{0, 0, 0};  ///< truth, navigation frame of the stroke start
};

Synth synthesise(const StrokeSpec& spec) {
    Synth out;
    const double total = spec.pre_s + spec.duration_s + spec.post_s;
    const auto n = static_cast<std::size_t>(std::lround(total * kRateHz));
    const Eigen::Vector3d dir{std::cos(spec.heading_rad), std::sin(spec.heading_rad), 0.0};
    out.displacement = dir * spec.distance_m;
    out.samples.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
        const double t = static_cast<double>(k) * kDt;
        const double tau = (t - spec.pre_s) / spec.duration_s;
        const Eigen::Vector3d a_nav =
            dir * (spec.distance_m * min_jerk_dd(tau) / (spec.duration_s * spec.duration_s));
        const double s = min_jerk(tau - spec.rotation_lag_s / spec.duration_s);
        const Eigen::Matrix3d r =
            nav_from_body_rp(spec.roll_rad + spec.d_roll_rad * s + spec.drift_roll_radps * t,
                             spec.pitch_rad + spec.d_pitch_rad * s);
        Eigen::Vector3d f =
            r.transpose() * (a_nav + Eigen::Vector3d{0, 0, kGravityMps2}) / kGravityMps2;
        if (spec.quantise) {
            for (int i = 0; i < 3; ++i) {
                f[i] = std::round(f[i] / kLsb) * kLsb;
            }
        }
        out.samples[k].t_s = t;
        out.samples[k].accel_g = f;
    }
    const auto index = [&](double t_s) {
        return static_cast<std::size_t>(
            std::clamp<long>(std::lround(t_s * kRateHz), 0L, static_cast<long>(n)));
    };
    out.press = index(spec.pre_s + spec.press_lag_s);
    out.release = index(spec.pre_s + spec.duration_s + spec.release_lag_s);
    for (std::size_t k = out.press; k < out.release && k < n; ++k) {
        out.samples[k].pressed = true;
    }
    return out;
}

StrokeInput input_of(const Synth& synth) {
    StrokeInput in;
    in.samples = synth.samples;
    in.press = synth.press;
    in.release = synth.release;
    in.dt_s = kDt;
    in.lsb_g = kLsb;
    in.want_path = true;
    return in;
}

StrokeResult solve(const Synth& synth, const DefaultMethodConfig& config = {}) {
    SolverScratch scratch;
    scratch.reserve(synth.samples.size());
    return solve_default(input_of(synth), config, scratch);
}

double horizontal_error(const StrokeResult& r, const Synth& s) {
    return (r.displacement_m - s.displacement).head<2>().norm();
}

void expect_finite(const StrokeResult& r) {
    EXPECT_TRUE(r.displacement_m.allFinite());
    EXPECT_TRUE(std::isfinite(r.distance_m));
    EXPECT_TRUE(std::isfinite(r.confidence));
    EXPECT_GE(r.confidence, 0.0);
    EXPECT_LE(r.confidence, 1.0);
    EXPECT_TRUE(std::isfinite(r.t_start));
    EXPECT_TRUE(std::isfinite(r.t_end));
    EXPECT_TRUE(std::isfinite(r.peak_accel_lsb));
    for (const PathPoint& p : r.path) {
        EXPECT_TRUE(p.position_m.allFinite());
    }
}

TEST(DefaultMethodTest, RecoversNoiseFreeStrokeAtAnyFixedTilt) {
    for (const double roll : {0.0, 12.0, -35.0, 170.0}) {
        for (const double pitch : {0.0, -20.0, 50.0}) {
            StrokeSpec spec;
            spec.roll_rad = roll * kDeg;
            spec.pitch_rad = pitch * kDeg;
            const Synth synth = synthesise(spec);
            const StrokeResult r = solve(synth);
            SCOPED_TRACE(testing::Message() << "roll " << roll << " pitch " << pitch);
            EXPECT_LT((r.displacement_m - synth.displacement).norm(), 1e-4);
            EXPECT_NEAR(r.distance_m, spec.distance_m, 1e-4);
            // The error model cannot tell these readings from 8-bit ones: its one-count
            // quantisation term alone is some 1.7 mm on this stroke.
            EXPECT_GT(r.confidence, 0.8);
            EXPECT_LT(r.uncertainty_m, 2e-3);
            EXPECT_TRUE(r.reasons.empty());
        }
    }
}

TEST(DefaultMethodTest, PureTiltAtRestGivesNoDisplacement) {
    for (const double roll : {0.0, 25.0, -90.0, 179.0}) {
        for (const double pitch : {0.0, 30.0, -80.0}) {
            StrokeSpec spec;
            spec.distance_m = 0.0;
            spec.roll_rad = roll * kDeg;
            spec.pitch_rad = pitch * kDeg;
            spec.quantise = true;
            const StrokeResult r = solve(synthesise(spec));
            SCOPED_TRACE(testing::Message() << "roll " << roll << " pitch " << pitch);
            expect_finite(r);
            EXPECT_LT(r.displacement_m.norm(), 1e-9);
            EXPECT_TRUE(r.reasons.has(ConfidenceReason::LowSignal));
            // Zero measured, but a motion under half a count would not have shown: the
            // uncertainty stays at the size of such a motion, not at zero.
            EXPECT_GT(r.uncertainty_m, 1e-3);
            EXPECT_DOUBLE_EQ(r.confidence, confidence_from_uncertainty(r.uncertainty_m));
        }
    }
}

TEST(DefaultMethodTest, LatePressAndEarlyReleaseAreWidenedToTheMotion) {
    // Exact readings, then 8-bit quantised (no dither: sub-LSB detail is lost, hence the looser
    // bound). Button-only, the cut-off motion costs some v(t1) Tw / 2 (B.0-2): several mm.
    for (const bool quantise : {false, true}) {
        SCOPED_TRACE(quantise ? "quantised" : "exact");
        StrokeSpec spec;
        spec.press_lag_s = 0.12;
        spec.release_lag_s = -0.12;
        spec.quantise = quantise;
        const Synth synth = synthesise(spec);
        const StrokeResult refined = solve(synth);
        DefaultMethodConfig button_only;
        button_only.threshold_lsb = 1e9;  // nothing is ever motion: the button window + margins
        const StrokeResult plain = solve(synth, button_only);
        EXPECT_LT(horizontal_error(refined, synth), quantise ? 2e-3 : 2e-4);
        EXPECT_GT(horizontal_error(plain, synth), 4e-3);
        EXPECT_LE(refined.t_start, spec.pre_s);
        EXPECT_GE(refined.t_end, spec.pre_s + spec.duration_s);
        EXPECT_LE(refined.t_start, refined.press_t);
        EXPECT_GE(refined.t_end, refined.release_t);
    }
}

TEST(DefaultMethodTest, WindowNeverNarrowsBelowTheButton) {
    StrokeSpec spec;
    spec.press_lag_s = -0.3;
    spec.release_lag_s = 0.25;
    const Synth synth = synthesise(spec);
    const StrokeResult r = solve(synth);
    EXPECT_LE(r.t_start, r.press_t);
    EXPECT_GE(r.t_end, synth.samples[synth.release].t_s);
    EXPECT_DOUBLE_EQ(r.press_t, synth.samples[synth.press].t_s);
    EXPECT_LT(horizontal_error(r, synth), 1e-4);
}

TEST(DefaultMethodTest, ATremblingRestIsNotReferencedToAnEarlierAttitude) {
    // The pen rests still in one attitude, turns 5 degrees 0.6 s before the press, then rests
    // again with a 2-count, 8 Hz tremor: no slice before the press is quiet any more (1 count).
    // The quietest slice of the whole record is the early, still rest; referenced to it every
    // sample since the turn would look like motion, and the window would reach the search's
    // full 0.25 s before the press. The reference stays next to the press instead: the result is
    // that of the same record without the earlier attitude.
    StrokeSpec spec;
    spec.pre_s = 1.6;
    spec.quantise = true;
    StrokeSpec turned = spec;
    turned.roll_rad += 5.0 * kDeg;
    const Synth before = synthesise(turned);
    Synth trembling = synthesise(spec);
    const double turn_s = spec.pre_s - 0.6;
    for (BufferedSample& x : trembling.samples) {
        const double phase = 2.0 * std::numbers::pi * 8.0 * x.t_s;
        x.accel_g += Eigen::Vector3d{std::sin(phase), std::cos(phase), 0.0} * (2.0 * kLsb);
    }
    Synth synth = trembling;
    for (std::size_t k = 0; k < synth.samples.size(); ++k) {
        if (synth.samples[k].t_s < turn_s) {
            synth.samples[k].accel_g = before.samples[k].accel_g;  // the earlier attitude, still
        }
    }
    const StrokeResult r = solve(synth);
    const StrokeResult same = solve(trembling);
    expect_finite(r);
    DefaultMethodConfig config;
    EXPECT_GE(r.t_start, r.press_t - config.margin_s - 0.05)
        << "the window reached back " << r.press_t - r.t_start << " s before the press";
    EXPECT_DOUBLE_EQ(r.t_start, same.t_start);
    EXPECT_NEAR((r.displacement_m - same.displacement_m).norm(), 0.0, 1e-9);
    // The tremor's velocity at the window's ends is what is left (a/omega: some 6 mm/s).
    EXPECT_LT(horizontal_error(r, synth), 3e-3);
    // The whole record's search finds the early rest and widens the window as described.
    config.ref_search_s = 10.0;
    const StrokeResult wide = solve(synth, config);
    EXPECT_LT(wide.t_start, r.press_t - config.ref_slice_near_s);
    EXPECT_GT((wide.displacement_m - same.displacement_m).norm(), 1e-4);
}

/// A 6 cm, 1 s stroke during which the wrist turns 5 degrees, in step with the motion.
StrokeSpec rotating_stroke() {
    StrokeSpec spec;
    spec.distance_m = 0.06;
    spec.duration_s = 1.0;
    spec.d_roll_rad = 4.0 * kDeg;
    spec.d_pitch_rad = -3.0 * kDeg;
    return spec;
}

TEST(DefaultMethodTest, ProgressInterpolationBeatsLinearForInStepRotation) {
    const Synth synth = synthesise(rotating_stroke());
    DefaultMethodConfig linear;
    linear.passes = 1;
    const double e_linear = horizontal_error(solve(synth, linear), synth);
    const double e_progress = horizontal_error(solve(synth), synth);
    EXPECT_GT(e_linear, 3e-3);  // B.3: ~0.024 g delta Tw^2
    EXPECT_LT(e_progress, e_linear / 4.0);
    EXPECT_LT(e_progress, 1e-4);  // converged by the third pass
}

TEST(DefaultMethodTest, TiltTimingCorrectsARotationThatLagsOrLeadsTheMotion) {
    // The wrist turns 0.15 s after (or before) the hand moves: the progress profile is
    // off in time, and the gravity it leaks shows in the velocity that the de-drift removes.
    for (const double lag : {0.15, -0.15}) {
        StrokeSpec spec = rotating_stroke();
        spec.rotation_lag_s = lag;
        const Synth synth = synthesise(spec);
        DefaultMethodConfig off;
        off.timing_steps = 0;
        const double e_off = horizontal_error(solve(synth, off), synth);
        const double e_on = horizontal_error(solve(synth), synth);
        EXPECT_GT(e_off, 2e-3) << "lag " << lag;
        EXPECT_LT(e_on, e_off / 3.0) << "lag " << lag;
    }
}

TEST(DefaultMethodTest, TiltTimingLeavesAnInStepRotationAlone) {
    const Synth synth = synthesise(rotating_stroke());
    DefaultMethodConfig off;
    off.timing_steps = 0;
    const StrokeResult a = solve(synth, off);
    const StrokeResult b = solve(synth);
    EXPECT_LT((a.displacement_m - b.displacement_m).norm(), 2e-5);
    EXPECT_LT(horizontal_error(b, synth), 1e-4);
}

TEST(DefaultMethodTest, PathEndsAtTheDisplacement) {
    const Synth synth = synthesise(StrokeSpec{});
    const StrokeResult r = solve(synth);
    ASSERT_FALSE(r.path.empty());
    EXPECT_DOUBLE_EQ(r.path.front().t_s, r.t_start);
    EXPECT_DOUBLE_EQ(r.path.back().t_s, r.t_end);
    EXPECT_LT(r.path.front().position_m.norm(), 1e-12);
    EXPECT_LT((r.path.back().position_m - r.displacement_m).norm(), 1e-12);
    EXPECT_EQ(r.path.size(),
              static_cast<std::size_t>(std::lround((r.t_end - r.t_start) * kRateHz)) + 1);
    StrokeInput in = input_of(synth);
    in.want_path = false;
    SolverScratch scratch;
    EXPECT_TRUE(solve_default(in, DefaultMethodConfig{}, scratch).path.empty());
}

TEST(DefaultMethodTest, NoRestAtAllIsLowConfidence) {
    StrokeSpec spec;
    spec.pre_s = 0.0;
    spec.post_s = 0.0;
    const Synth synth = synthesise(spec);
    StrokeInput in = input_of(synth);
    in.press = 0;
    in.release = synth.samples.size();
    SolverScratch scratch;
    const StrokeResult r = solve_default(in, DefaultMethodConfig{}, scratch);
    expect_finite(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::ShortPreRest));
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::ShortPostRest));
    EXPECT_LT(r.confidence, 0.1);
}

TEST(DefaultMethodTest, StrokeAtTheStartOfTheRecordIsFlagged) {
    StrokeSpec spec;
    spec.pre_s = 0.05;
    const StrokeResult r = solve(synthesise(spec));
    expect_finite(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::ShortPreRest));
    EXPECT_FALSE(r.reasons.has(ConfidenceReason::ShortPostRest));
    EXPECT_LE(r.confidence, 0.5);
}

TEST(DefaultMethodTest, StrokeAtTheEndOfTheRecordIsFlagged) {
    StrokeSpec spec;
    spec.post_s = 0.05;
    spec.release_lag_s = 0.05;
    const StrokeResult r = solve(synthesise(spec));
    expect_finite(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::ShortPostRest));
    EXPECT_LE(r.confidence, 0.5);
}

TEST(DefaultMethodTest, ZeroLengthAndEmptyAreTooShort) {
    Synth synth = synthesise(StrokeSpec{});
    synth.release = synth.press;
    const StrokeResult zero = solve(synth);
    expect_finite(zero);
    EXPECT_TRUE(zero.reasons.has(ConfidenceReason::TooShort));
    EXPECT_LE(zero.confidence, 0.05);

    StrokeInput empty;
    SolverScratch scratch;
    const StrokeResult none = solve_default(empty, DefaultMethodConfig{}, scratch);
    expect_finite(none);
    EXPECT_EQ(none.confidence, 0.0);
    EXPECT_TRUE(none.reasons.has(ConfidenceReason::TooShort));

    // Indices past the end of the record.
    StrokeInput past = input_of(synth);
    past.press = synth.samples.size() + 5;
    past.release = synth.samples.size() + 9;
    const StrokeResult clipped = solve_default(past, DefaultMethodConfig{}, scratch);
    expect_finite(clipped);
    EXPECT_LE(clipped.confidence, 0.05);

    // A single sample.
    StrokeInput one = input_of(synth);
    one.samples = std::span<const BufferedSample>(synth.samples.data(), 1);
    one.press = 0;
    one.release = 1;
    const StrokeResult single = solve_default(one, DefaultMethodConfig{}, scratch);
    expect_finite(single);
    EXPECT_LE(single.confidence, 0.05);
}

TEST(DefaultMethodTest, NonFiniteReadingsNeverGiveNaN) {
    Synth synth = synthesise(StrokeSpec{});
    synth.samples[synth.press + 10].accel_g.x() = std::numeric_limits<double>::quiet_NaN();
    synth.samples[5].accel_g.z() = std::numeric_limits<double>::infinity();
    const StrokeResult r = solve(synth);
    expect_finite(r);

    // All zero (free fall / a dead sensor): no gravity direction.
    for (BufferedSample& s : synth.samples) {
        s.accel_g.setZero();
    }
    const StrokeResult dead = solve(synth);
    expect_finite(dead);
    EXPECT_TRUE(dead.reasons.has(ConfidenceReason::MotionInRest));
}

TEST(DefaultMethodTest, SaturationLostFramesAndTimeLimitAreFlagged) {
    Synth synth = synthesise(StrokeSpec{});
    const StrokeResult clean = solve(synth);
    synth.samples[synth.press + 20].saturated = true;
    const StrokeResult sat = solve(synth);
    EXPECT_TRUE(sat.reasons.has(ConfidenceReason::Saturation));
    EXPECT_LT(sat.confidence, clean.confidence);

    synth.samples[synth.press + 20].saturated = false;
    for (std::size_t k = synth.press + 8; k < synth.press + 12; ++k) {
        synth.samples[k].interpolated = true;
    }
    const StrokeResult lost = solve(synth);
    EXPECT_TRUE(lost.reasons.has(ConfidenceReason::LostFrames));
    EXPECT_LT(lost.confidence, clean.confidence);

    const Synth fresh = synthesise(StrokeSpec{});  // the input views its samples: keep them alive
    StrokeInput in = input_of(fresh);
    in.by_time_limit = true;
    SolverScratch scratch;
    const StrokeResult limited = solve_default(in, DefaultMethodConfig{}, scratch);
    EXPECT_TRUE(limited.reasons.has(ConfidenceReason::TimeLimit));
    EXPECT_LT(limited.confidence, 0.5);
}

TEST(DefaultMethodTest, MotionInTheRestIsFlagged) {
    // A second motion right after the stroke, inside the rest used for the tilt.
    StrokeSpec spec;
    spec.post_s = 0.6;
    Synth synth = synthesise(spec);
    const std::size_t end = synth.release;
    for (std::size_t k = end + 14; k < synth.samples.size(); ++k) {
        const double t = static_cast<double>(k - end - 14) * kDt;
        synth.samples[k].accel_g.x() += 0.1 * std::sin(2.0 * std::numbers::pi * 3.0 * t);
    }
    const StrokeResult r = solve(synth);
    expect_finite(r);
    EXPECT_TRUE(
        r.reasons.has_any(ConfidenceReason::MotionInRest | ConfidenceReason::ShortPostRest));
    EXPECT_LT(r.confidence, 0.6);
}

TEST(DefaultMethodTest, WeakSlowStrokeIsLowSignal) {
    StrokeSpec spec;
    spec.distance_m = 0.01;
    spec.duration_s = 1.5;
    spec.quantise = true;
    const StrokeResult r = solve(synthesise(spec));
    expect_finite(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::LowSignal));
    EXPECT_LT(r.confidence, 0.7);
}

TEST(DefaultMethodTest, UncertaintyIsMeasuredOnTheStroke) {
    // A clean stroke: a millimetre-level uncertainty, in metres, and the confidence from it.
    Synth synth = synthesise(StrokeSpec{});
    const StrokeResult clean = solve(synth);
    EXPECT_GT(clean.uncertainty_m, 1e-5);
    EXPECT_LT(clean.uncertainty_m, 2e-3);
    EXPECT_DOUBLE_EQ(clean.confidence, confidence_from_uncertainty(clean.uncertainty_m));
    EXPECT_NEAR(clean.error_inputs.distance_m, clean.distance_m, 1e-15);
    EXPECT_GT(clean.error_inputs.window_s, 0.6);
    // The horizontal covariance: the uncertainty along the displacement, less across it.
    const Eigen::Vector2d u = clean.displacement_m.head<2>().normalized();
    const auto& c = clean.covariance_m2;
    const double along = u.x() * u.x() * c[0] + 2 * u.x() * u.y() * c[1] + u.y() * u.y() * c[2];
    const double across = u.y() * u.y() * c[0] - 2 * u.x() * u.y() * c[1] + u.x() * u.x() * c[2];
    EXPECT_NEAR(along, clean.uncertainty_m * clean.uncertainty_m, 1e-15);
    EXPECT_GT(across, 0.0);
    EXPECT_LT(across, along);

    // Noise on every reading (a fixed pseudo-random sequence, about one count RMS): the rests
    // measure it, and the uncertainty grows. (Less noise can lower it: noise under a count
    // dithers the quantisation, whose term then shrinks more than the noise term grows.)
    Synth noisy = synthesise(StrokeSpec{});
    unsigned state = 12345;
    for (BufferedSample& s : noisy.samples) {
        for (int a = 0; a < 3; ++a) {
            state = state * 1103515245U + 12345U;
            s.accel_g[a] += 0.03 * (static_cast<double>((state >> 8) % 2001) / 1000.0 - 1.0);
        }
    }
    const StrokeResult n = solve(noisy);
    EXPECT_GT(n.error_inputs.rest_noise_mps2, clean.error_inputs.rest_noise_mps2);
    EXPECT_GT(n.uncertainty_m, clean.uncertainty_m);

    // Lost samples inside the window (filled in): counted, and the uncertainty grows.
    for (std::size_t k = synth.press + 20; k < synth.press + 28; ++k) {
        synth.samples[k].interpolated = true;
    }
    const StrokeResult lost = solve(synth);
    EXPECT_EQ(lost.error_inputs.lost_samples, 8U);
    EXPECT_GT(lost.uncertainty_m, clean.uncertainty_m);

    // A longer, slower stroke of the same length: weaker signal, longer window, less certain.
    StrokeSpec slow;
    slow.duration_s = 1.4;
    slow.quantise = true;
    StrokeSpec fast;
    fast.quantise = true;
    EXPECT_GT(solve(synthesise(slow)).uncertainty_m, solve(synthesise(fast)).uncertainty_m);
}

TEST(DefaultMethodTest, PostureSensitivityPredictsWhatATimeLinearDriftDoes) {
    // The error model's `posture` input: how far a tilt drift of 1 rad/s, linear in time through
    // the rests and the stroke, moves the result. A drift the rests cannot tell from the
    // stroke's own rotation really moves it by about that much per rad/s.
    for (const double duration_s : {0.5, 1.2}) {
        SCOPED_TRACE(duration_s);
        StrokeSpec still;
        still.duration_s = duration_s;
        StrokeSpec drifting = still;
        drifting.drift_roll_radps = 0.004;  // 0.23 deg/s
        const StrokeResult a = solve(synthesise(still));
        const StrokeResult b = solve(synthesise(drifting));
        const double predicted = drifting.drift_roll_radps * a.error_inputs.posture_m_per_radps;
        const double moved = (b.displacement_m - a.displacement_m).head<2>().norm();
        EXPECT_GT(predicted, 1e-5);
        EXPECT_GT(moved, 0.5 * predicted);
        EXPECT_LT(moved, 1.5 * predicted);
    }
    // A longer stroke is more exposed: the drift acts longer and is carried further.
    StrokeSpec short_stroke;
    StrokeSpec long_stroke;
    long_stroke.duration_s = 1.4;
    EXPECT_GT(solve(synthesise(long_stroke)).error_inputs.posture_m_per_radps,
              2.0 * solve(synthesise(short_stroke)).error_inputs.posture_m_per_radps);
}

TEST(DefaultMethodTest, RestsWeightedTowardsTheWindowFollowADriftBetter) {
    // A tilt drifting linearly in time through the rests and the stroke: the plain mean of a
    // rest stands for the attitude half a rest away from the window, the weighted one (power
    // 0.5) for 0.4 of a rest away, nearer the attitude the stroke started and ended with.
    for (const double duration_s : {0.6, 1.2}) {
        SCOPED_TRACE(duration_s);
        StrokeSpec spec;
        spec.duration_s = duration_s;
        spec.drift_roll_radps = 0.004;  // 0.23 deg/s
        const Synth synth = synthesise(spec);
        DefaultMethodConfig plain;
        plain.rest_weight_power = 0.0;
        const StrokeResult weighted = solve(synth);
        const StrokeResult unweighted = solve(synth, plain);
        EXPECT_LT(horizontal_error(weighted, synth), 0.95 * horizontal_error(unweighted, synth));
        // The error model's posture input sees it: the weighted rests sit nearer the window ...
        EXPECT_LT(weighted.error_inputs.posture_m_per_radps,
                  unweighted.error_inputs.posture_m_per_radps);
        // ... and the error model averages the rest noise over fewer samples of equal weight.
        EXPECT_LT(weighted.error_inputs.pre_rest_samples, unweighted.error_inputs.pre_rest_samples);
        EXPECT_GT(weighted.error_inputs.pre_rest_samples,
                  unweighted.error_inputs.pre_rest_samples * 8 / 10);
    }
    // Without drift or rotation the weights change nothing but rounding.
    StrokeSpec still;
    DefaultMethodConfig plain;
    plain.rest_weight_power = 0.0;
    const Synth synth = synthesise(still);
    EXPECT_LT((solve(synth).displacement_m - solve(synth, plain).displacement_m).norm(), 1e-12);
}

TEST(DefaultMethodTest, PreparedAndUnpreparedScratchGiveTheSameResult) {
    // The pipeline prepares the scratch's filter once; a bare scratch designs its own.
    const Synth synth = synthesise(StrokeSpec{.quantise = true});
    DefaultMethodConfig config;
    SolverScratch bare;
    SolverScratch prepared;
    prepared.prepare(synth.samples.size(), config.fir);
    const StrokeResult a = solve_default(input_of(synth), config, bare);
    const StrokeResult b = solve_default(input_of(synth), config, prepared);
    EXPECT_EQ(a.displacement_m, b.displacement_m);
    EXPECT_EQ(a.t_start, b.t_start);
    // An undesignable filter degrades to unfiltered data, never to an exception.
    config.fir.order = 21;
    const StrokeResult c = solve_default(input_of(synth), config, prepared);
    EXPECT_TRUE(c.displacement_m.allFinite());
}

}  // namespace
}  // namespace zstar::core::default_method_test
