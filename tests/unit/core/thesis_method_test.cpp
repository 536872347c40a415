// The `thesis` stroke method: synthetic strokes with known answers, degenerate inputs, and a
// numerical cross-check against the reference implementation (shared/sim/ref_pipeline.py).
#include <cmath>
#include <cstdint>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/core/attitude.hpp"
#include "zstar/core/fir_filter.hpp"
#include "zstar/core/stroke_solver.hpp"
#include "zstar/core/types.hpp"
#include "zstar/core/uncertainty.hpp"

namespace zstar::core::thesis_method_test {
namespace {

constexpr double kFs = 120.0;
constexpr double kDt = 1.0 / kFs;
constexpr double kDeg = std::numbers::pi / 180.0;

// --- synthetic noise-free strokes ----------------------------------------------------------------

struct Stroke {
    double length_m = 0.05;
    double duration_s = 0.6;
    double heading_rad = 40.0 * kDeg;
    double rest_before_s = 0.5;
    double rest_after_s = 0.5;
    Tilt tilt{10.0 * kDeg, -7.0 * kDeg};
    Tilt tilt_change{0.0, 0.0};  ///< applied linearly in time over the stroke
};

/// Samples of a minimum-jerk stroke, f_B = R^T (a_N + g z) / g, in both accel_g and causal_g.
/// `on` and `off` receive the first moving sample and the first sample after the motion.
std::vector<BufferedSample> synthesize(const Stroke& s, std::size_t& on, std::size_t& off) {
    const double total = s.rest_before_s + s.duration_s + s.rest_after_s;
    const auto n = static_cast<std::size_t>(std::lround(total * kFs));
    on = static_cast<std::size_t>(std::lround(s.rest_before_s * kFs));
    off = static_cast<std::size_t>(std::lround((s.rest_before_s + s.duration_s) * kFs));
    std::vector<BufferedSample> out(n);
    const Eigen::Vector3d dir(std::cos(s.heading_rad), std::sin(s.heading_rad), 0.0);
    for (std::size_t k = 0; k < n; ++k) {
        const double t = static_cast<double>(k) * kDt;
        const double tau = std::clamp((t - s.rest_before_s) / s.duration_s, 0.0, 1.0);
        const double sdd = 60 * tau - 180 * tau * tau + 120 * tau * tau * tau;
        const Eigen::Vector3d a_n = dir * (s.length_m * sdd / (s.duration_s * s.duration_s));
        const Tilt tilt{s.tilt.roll_rad + tau * s.tilt_change.roll_rad,
                        s.tilt.pitch_rad + tau * s.tilt_change.pitch_rad};
        const Eigen::Vector3d f = nav_from_body(tilt).transpose() *
                                  (a_n + Eigen::Vector3d(0, 0, kGravityMps2)) / kGravityMps2;
        out[k].t_s = t;
        out[k].accel_g = f;
        out[k].causal_g = f;
    }
    return out;
}

StrokeInput input_for(const std::vector<BufferedSample>& samples,
                      std::size_t press,
                      std::size_t release) {
    StrokeInput in;
    in.sensor = 2;
    in.stroke = 7;
    in.samples = samples;
    in.press = press;
    in.release = release;
    return in;
}

TEST(ThesisMethodTest, RecoversNoiseFreeMinimumJerkStroke) {
    const Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    scratch.reserve(samples.size());
    // The window holds some rest on each side (an early press, a late release cost nothing).
    const StrokeResult r = solve_thesis(input_for(samples, on - 10, off + 10), {}, scratch);
    const Eigen::Vector3d truth =
        stroke.length_m *
        Eigen::Vector3d(std::cos(stroke.heading_rad), std::sin(stroke.heading_rad), 0);
    EXPECT_LT((r.displacement_m - truth).norm(), 1e-3) << r.displacement_m.transpose();
    EXPECT_NEAR(r.distance_m, stroke.length_m, 1e-3);
    EXPECT_EQ(r.sensor, 2);
    EXPECT_EQ(r.stroke, 7U);
    EXPECT_DOUBLE_EQ(r.t_start, samples[on - 10].t_s);
    EXPECT_DOUBLE_EQ(r.t_end, samples[off + 10].t_s);
    EXPECT_DOUBLE_EQ(r.press_t, r.t_start);
    EXPECT_DOUBLE_EQ(r.release_t, r.t_end);
    EXPECT_TRUE(r.reasons.empty());
    // The confidence follows from the uncertainty, which for the thesis method carries its
    // window and filter-delay error (about a centimetre, as the method measures on the sets).
    EXPECT_DOUBLE_EQ(r.confidence, confidence_from_uncertainty(r.uncertainty_m));
    EXPECT_GT(r.uncertainty_m, 1e-3);
    EXPECT_LT(r.uncertainty_m, 0.05);
    // Peak |a| = 5.7735 D / T^2 = 0.80 m/s^2, about 5.2 counts.
    EXPECT_NEAR(r.peak_accel_lsb, 5.7735 * 0.05 / 0.36 / (kGravityMps2 / 63.0), 0.05);
    // One path point per window sample, ending at the displacement.
    ASSERT_EQ(r.path.size(), off - on + 21U);
    EXPECT_DOUBLE_EQ(r.path.front().t_s, r.t_start);
    EXPECT_DOUBLE_EQ(r.path.back().t_s, r.t_end);
    EXPECT_EQ(r.path.back().position_m, r.displacement_m);
    EXPECT_LT(r.path.front().position_m.norm(), 1e-9);
    // Midway the pen is half-way (minimum jerk is symmetric).
    const Eigen::Vector3d mid = r.path[(off - on) / 2 + 10].position_m;
    EXPECT_LT((mid - 0.5 * truth).norm(), 1e-3);
}

TEST(ThesisMethodTest, ExactButtonWindowAndOtherDirections) {
    for (const double heading : {0.0, 90.0, -135.0, 170.0}) {
        Stroke stroke;
        stroke.heading_rad = heading * kDeg;
        stroke.length_m = 0.08;
        stroke.duration_s = 0.9;
        stroke.tilt = Tilt{-20.0 * kDeg, 25.0 * kDeg};
        std::size_t on = 0;
        std::size_t off = 0;
        const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
        SolverScratch scratch;
        const StrokeResult r = solve_thesis(input_for(samples, on, off), {}, scratch);
        const Eigen::Vector3d truth =
            stroke.length_m *
            Eigen::Vector3d(std::cos(stroke.heading_rad), std::sin(stroke.heading_rad), 0);
        EXPECT_LT((r.displacement_m - truth).norm(), 1e-3) << heading;
    }
}

TEST(ThesisMethodTest, PureTiltAtRestGivesNoDisplacement) {
    Stroke stroke;
    stroke.length_m = 0.0;
    std::size_t on = 0;
    std::size_t off = 0;
    SolverScratch scratch;
    {
        const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
        const StrokeResult r = solve_thesis(input_for(samples, on, off), {}, scratch);
        EXPECT_LT(r.displacement_m.norm(), 1e-12);
        EXPECT_TRUE(r.reasons.has(ConfidenceReason::LowSignal));  // nothing moved
        EXPECT_GT(r.uncertainty_m, 0.0);                          // ... that it could see
        EXPECT_LT(r.confidence, 1.0);
    }
    // The pen tilts by (3, -2) degrees, linearly in time across the window, without moving: the
    // thesis's linear-in-time interpolation is then exact.
    stroke.tilt_change = Tilt{3.0 * kDeg, -2.0 * kDeg};
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    // The tilt ramp spans [on, off]; the rest windows see the end attitudes.
    const StrokeResult r = solve_thesis(input_for(samples, on, off), {}, scratch);
    EXPECT_LT(r.displacement_m.norm(), 1e-9) << r.displacement_m.transpose();
    EXPECT_TRUE(r.displacement_m.allFinite());
}

TEST(ThesisMethodTest, ShortRestGivesZeroConfidenceAndNoNaN) {
    Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    const auto check_zero = [](const StrokeResult& r) {
        EXPECT_EQ(r.confidence, 0.0);
        EXPECT_EQ(r.uncertainty_m, kNoMeasurementUncertaintyM);
        EXPECT_EQ(r.displacement_m, Eigen::Vector3d::Zero());
        EXPECT_EQ(r.distance_m, 0.0);
        EXPECT_TRUE(r.path.empty());
    };
    // Two samples of rest before: fewer than min_rest_samples = 3.
    StrokeResult r = solve_thesis(input_for(samples, 2, off), {}, scratch);
    check_zero(r);
    EXPECT_EQ(r.reasons, ConfidenceReason::ShortPreRest);
    EXPECT_DOUBLE_EQ(r.t_start, samples[2].t_s);
    // Three are enough.
    r = solve_thesis(input_for(samples, 3, off), {}, scratch);
    EXPECT_GT(r.confidence, 0.0);
    EXPECT_TRUE(r.displacement_m.allFinite());
    // Release two samples before the end.
    r = solve_thesis(input_for(samples, on, samples.size() - 2), {}, scratch);
    check_zero(r);
    EXPECT_EQ(r.reasons, ConfidenceReason::ShortPostRest);
    // Release past the end of the record, and no rest at all.
    r = solve_thesis(input_for(samples, 0, samples.size()), {}, scratch);
    check_zero(r);
    EXPECT_EQ(r.reasons, ConfidenceReason::ShortPreRest | ConfidenceReason::ShortPostRest);
    // A configurable minimum.
    ThesisMethodConfig strict;
    strict.min_rest_samples = 100;
    r = solve_thesis(input_for(samples, on, off), strict, scratch);
    check_zero(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::ShortPreRest));
    // Release not after press.
    r = solve_thesis(input_for(samples, on, on), {}, scratch);
    check_zero(r);
    EXPECT_TRUE(r.reasons.has(ConfidenceReason::TooShort));
    // An empty record.
    r = solve_thesis(input_for({}, 0, 0), {}, scratch);
    check_zero(r);
}

TEST(ThesisMethodTest, ConfidenceReasons) {
    const Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    const StrokeResult clean = solve_thesis(input_for(samples, on, off), {}, scratch);
    samples[on + 5].interpolated = true;
    samples[1].saturated = true;
    StrokeInput in = input_for(samples, on, off);
    in.by_time_limit = true;
    in.want_path = false;
    const StrokeResult r = solve_thesis(in, {}, scratch);
    EXPECT_EQ(
        r.reasons,
        ConfidenceReason::LostFrames | ConfidenceReason::Saturation | ConfidenceReason::TimeLimit);
    EXPECT_GT(r.uncertainty_m, clean.uncertainty_m);
    EXPECT_LT(r.confidence, clean.confidence);
    EXPECT_TRUE(r.path.empty());
    EXPECT_LT(r.displacement_m.norm() - stroke.length_m, 1e-3);  // still solved

    // A 1 cm stroke over 1.5 s peaks at 0.26 m/s^2 = 0.17 counts: low signal.
    Stroke slow;
    slow.length_m = 0.01;
    slow.duration_s = 1.5;
    const std::vector<BufferedSample> weak = synthesize(slow, on, off);
    const StrokeResult w = solve_thesis(input_for(weak, on, off), {}, scratch);
    EXPECT_EQ(w.reasons, ConfidenceReason::LowSignal);
    EXPECT_GT(w.uncertainty_m, 0.0);
    EXPECT_DOUBLE_EQ(w.confidence, confidence_from_uncertainty(w.uncertainty_m));
    EXPECT_LT(w.peak_accel_lsb, 1.5);
}

// With the default method as reference (as the pipeline solves it), the thesis's uncertainty is
// the gap between the two answers plus 0.47 of the default's uncertainty; its own answer does
// not move. A button that cuts the stroke short moves the thesis's answer away from the truth
// and from the default's (which widens the window): the uncertainty follows.
TEST(ThesisMethodTest, ReferenceUncertaintyIsTheGapToTheDefaultMethod) {
    const Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    const DefaultMethodConfig reference;
    for (const std::size_t cut : {0U, 12U}) {
        SCOPED_TRACE("button cut by " + std::to_string(cut) + " samples");
        StrokeInput in = input_for(samples, on + cut, off - cut);
        in.want_path = false;
        const StrokeResult alone = solve_thesis(in, {}, scratch);
        const StrokeResult judged = solve_thesis(in, {}, scratch, &reference);
        const StrokeResult ref = solve_default(in, reference, scratch);
        EXPECT_EQ(judged.displacement_m, alone.displacement_m);
        EXPECT_EQ(alone.error_inputs.reference_m, 0.0);
        const double expected =
            std::abs(judged.distance_m - ref.distance_m) + 0.47 * ref.uncertainty_m;
        EXPECT_NEAR(judged.error_inputs.reference_m, expected, 1e-15);
        EXPECT_NEAR(judged.uncertainty_m, expected, 1e-15);  // the only term of a clean stroke
        EXPECT_DOUBLE_EQ(judged.confidence, confidence_from_uncertainty(judged.uncertainty_m));
        // The covariance follows the reference model's cross-track ratio.
        EXPECT_NEAR(judged.covariance_m2[0] + judged.covariance_m2[2],
                    expected * expected * (1.0 + 0.88 * 0.88),
                    1e-12);
        const double error = std::abs(judged.distance_m - stroke.length_m);
        if (cut > 0) {
            EXPECT_GT(error, 0.005);  // the cut costs the thesis method millimetres
            EXPECT_GT(judged.uncertainty_m, 0.5 * error);
            EXPECT_LT(judged.uncertainty_m, 2.0 * error);
        }
    }
    // A stroke the thesis method cannot solve keeps its "no measurement" uncertainty.
    const StrokeResult none = solve_thesis(input_for(samples, 2, off), {}, scratch, &reference);
    EXPECT_EQ(none.uncertainty_m, kNoMeasurementUncertaintyM);
    EXPECT_EQ(none.confidence, 0.0);
}

TEST(ThesisMethodTest, ScratchIsReusedWithoutReallocation) {
    const Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    scratch.reserve(samples.size());
    const Eigen::Vector3d* a = scratch.a.data();
    const Eigen::Vector3d* b = scratch.b.data();
    const StrokeResult first = solve_thesis(input_for(samples, on, off), {}, scratch);
    const StrokeResult second = solve_thesis(input_for(samples, on, off), {}, scratch);
    EXPECT_EQ(scratch.a.data(), a);
    EXPECT_EQ(scratch.b.data(), b);
    EXPECT_EQ(first.displacement_m, second.displacement_m);
    EXPECT_GE(scratch.c.capacity(), samples.size());
    EXPECT_GE(scratch.d.capacity(), samples.size());
}

TEST(ThesisMethodTest, OtherIntegratorsAgreeOnSmoothStrokes) {
    const Stroke stroke;
    std::size_t on = 0;
    std::size_t off = 0;
    const std::vector<BufferedSample> samples = synthesize(stroke, on, off);
    SolverScratch scratch;
    for (const IntegratorKind kind :
         {IntegratorKind::Trapezoid, IntegratorKind::Simpson38, IntegratorKind::RunningSum}) {
        ThesisMethodConfig config;
        config.integrator = kind;
        const StrokeResult r = solve_thesis(input_for(samples, on - 6, off + 6), config, scratch);
        EXPECT_NEAR(r.distance_m, stroke.length_m, 1e-3) << static_cast<int>(kind);
    }
}

// --- cross-check against the reference implementation ------------------------------------------

// Two synthetic records (counts from a minimum-jerk stroke simulation with tilt change, noise and
// an 8 Hz tremor, quantised at 63 counts/g; generated once offline) and what
// ref_pipeline.thesis(counts, button, delay_comp=False) returned for them (/usr/bin/python3,
// numpy + scipy 1.10.1, printed with '%.17g'). The test needs neither Python nor shared/.
//
// Counts: x y z per sample, in order.
constexpr const char* kRecordA = R"(
6 9 63 5 10 63 6 9 62 6 9 62 6 9 62 6 9 62 6 8 62 6 9 62 5 8 62 5 8 62 5 8 62 5 8 62 5 8
63 5 9 63 5 9 63 6 9 63 6 10 63 6 10 62 6 9 62 6 9 62 6 9 61 6 9 61 6 8 61 5 8 62 5 8 62
5 8 62 5 8 63 5 8 62 5 9 63 5 9 63 6 9 63 6 10 62 6 9 62 6 9 62 6 9 62 6 9 61 6 8 61 6 8
62 5 8 61 5 8 62 5 8 62 5 9 62 5 9 62 5 9 63 5 9 63 5 9 63 6 9 62 6 9 62 6 9 62 6 9 62 6
9 61 6 8 62 5 8 61 5 8 62 5 8 62 5 9 62 5 8 62 5 9 63 5 9 63 5 9 63 6 9 63 6 10 62 6 9
62 6 9 62 6 8 62 6 9 62 6 8 62 6 8 62 5 8 61 6 8 62 5 8 62 5 8 62 5 9 63 5 9 63 5 10 63
5 10 63 5 11 62 6 11 62 6 12 61 6 11 61 6 12 61 6 12 61 5 12 61 5 11 61 5 11 62 5 11 62
5 12 62 5 12 62 5 12 62 5 13 62 5 13 62 7 13 62 6 13 61 6 13 62 6 12 61 6 12 61 6 11 61
6 11 61 6 11 61 6 11 61 5 10 62 5 10 62 6 10 62 6 10 63 6 10 62 6 10 63 6 11 62 6 10 62
7 9 62 7 9 62 7 9 62 6 8 61 6 8 61 6 7 62 6 7 62 6 7 62 6 7 62 5 8 63 6 7 63 6 8 63 7 8
63 7 8 63 7 7 63 7 8 62 7 7 62 7 7 62 7 7 62 7 6 62 6 6 62 6 7 62 6 7 62 6 7 62 6 7 63 6
7 63 6 9 62 7 9 63 7 9 62 7 9 62 7 10 62 7 10 62 7 10 61 7 10 61 7 10 61 7 10 61 7 10 61
6 10 62 6 10 62 6 10 63 6 11 62 6 11 63 7 11 62 7 11 62 7 11 62 7 11 62 8 11 61 7 10 61
7 10 61 7 10 61 7 10 61 6 10 61 6 10 62 6 11 62 6 10 62 6 10 62 7 11 62 7 11 62 7 11 62
8 11 62 7 11 62 7 11 62 7 10 62 7 10 61 7 10 61 6 10 61 6 10 62 6 10 62 6 10 62 6 10 62
6 10 62 7 11 63 7 11 62 7 11 62 7 11 62 7 11 62 7 10 62 7 11 61 7 10 61 7 10 61 6 10 61
7 10 61 6 10 62 6 10 62 6 10 62 6 11 62 7 11 62 7 11 62 7 11 62 7 11 62 7 11 62 7 11 61
)";

constexpr const char* kRecordB = R"(
6 9 63 5 10 63 6 10 62 6 9 62 6 9 62 6 9 62 6 8 62 6 8 62 5 8 62 5 8 62 5 8 62 5 8 62 5
9 62 5 9 63 5 9 63 6 9 63 5 10 63 6 9 63 6 9 63 6 9 62 6 9 62 6 9 61 5 8 62 5 8 62 5 8
62 5 8 62 5 8 62 5 9 63 5 9 63 5 9 63 6 9 63 6 9 63 6 9 62 6 9 62 6 9 62 7 9 62 6 8 62 5
8 61 6 8 61 5 8 62 5 8 62 5 9 62 5 8 62 5 9 63 6 9 63 5 10 63 6 9 62 6 9 62 6 9 62 6 9
62 6 9 61 6 9 61 6 8 62 5 8 61 5 8 62 5 8 62 5 8 62 5 9 62 5 9 62 5 9 63 6 9 63 10 12 62
14 14 61 16 15 60 19 16 60 22 17 59 23 18 59 24 19 58 25 19 58 24 19 59 25 19 59 25 19
59 24 20 60 23 20 60 23 18 60 22 18 60 21 17 60 20 17 60 18 16 60 16 14 60 14 13 60 12
11 61 9 9 61 7 8 62 4 7 62 2 6 63 0 4 63 -3 4 63 -4 2 64 -6 1 64 -8 1 65 -9 0 65 -10 -1
65 -11 -2 65 -13 -4 64 -14 -4 64 -15 -4 65 -15 -5 65 -16 -5 64 -16 -5 65 -15 -5 65 -15
-4 65 -13 -3 65 -11 -2 65 -9 -1 65 -7 1 64 -3 3 64 1 5 63 5 7 63 5 7 62 5 6 62 5 6 62 4
6 62 4 6 62 4 6 62 4 6 63 4 6 63 4 7 63 4 7 63 4 7 63 4 7 63 5 7 63 5 7 62 5 7 62 5 6 62
5 7 62 5 6 62 4 6 62 4 6 62 4 6 62 4 6 63 4 6 63 4 6 63 4 6 63 4 7 63 4 7 63 5 7 62 5 7
63 5 7 62 5 7 62 5 7 62 5 6 62 5 6 62 5 6 62 4 6 62 4 6 63 4 6 63 4 6 63 4 6 63 4 7 63 4
7 63 5 7 63 5 7 63 5 7 63 5 7 62 5 7 62 5 6 62 5 7 62 4 6 62 4 6 62 4 6 63 4 6 63 4 6 63
4 7 63 4 7 63 4 6 63 4 6 63 4 6 63 5 6 63 4 5 62 4 5 62 4 4 62 3 5 62 3 4 62 3 4 62 3 4
63 2 4 63 2 4 64 3 5 64 3 5 64 3 5 63 3 5 63 3 5 63 3 5 63 4 5 62 3 4 62 3 4 62 3 3 62 3
4 62 2 4 63 3 4 63 2 5 63 2 4 63 2 5 63 3 5 64 3 5 63 3 6 63 3 6 63 3 6 62 3 6 62 4 6 62
3 6 62 3 5 62 3 6 62 2 5 62 3 5 63 3 6 63 2 7 63 3 8 63 3 8 63 3 7 63 3 8 63 4 8 63 4 8
62 4 8 62 4 8 62 4 8 62 4 8 62 3 8 62 3 8 62 3 8 63 3 8 62 3 9 63 3 9 63 4 9 63 4 10 63
4 10 63 4 10 62 5 10 62 5 10 62 5 10 62 4 10 61 4 9 62 4 9 62 4 9 62 3 9 62 3 10 62 3 10
63 3 10 63 3 10 63 4 11 63 4 11 62 4 11 62 4 10 62 4 10 62 4 10 62 4 10 61 3 9 61 3 9 62
3 9 62 3 9 63 3 9 63 2 9 63 3 9 63 3 9 62 2 9 63 3 9 63 3 9 63 3 8 62 3 8 62 3 8 62 3 7
62 2 7 62 2 7 62 2 7 62 1 7 62 1 7 62 2 8 63 2 8 63 2 8 63 2 8 63 3 8 63 3 8 63 3 8 63 3
8 62 3 7 62 2 8 63 2 8 62 2 7 62 2 7 62 1 7 63 2 7 63 2 7 63 1 8 63 2 8 63 2 8 63 2 8 63
3 8 63 3 8 62 3 8 62 3 8 62 2 7 62 2 8 62 3 7 62 2 7 62 1 7 62 1 7 63 2 8 63 2 8 63 2 8
63 2 8 63 3 9 63 3 8 63 3 8 63 3 8 62 3 8 62 3 7 62 2 7 62 2 7 62 2 7 62 2 7 62 2 8 63 1
7 63 2 8 63 1 8 63 2 9 63 3 8 63 3 9 63
)";

struct Segment {
    std::size_t press;    ///< first pressed sample
    std::size_t release;  ///< first released sample
    Eigen::Vector3d expected_m;
};

/// What the pipeline does in production, by hand: counts / 63, the causal FIR from zero state,
/// then the first 20 filtered samples replaced by the 21st (the filter's start-up transient).
std::vector<BufferedSample> filter_record(const char* text) {
    std::istringstream in(text);
    std::vector<BufferedSample> out;
    FirFilter fir{FirConfig{}};
    int x = 0;
    int y = 0;
    int z = 0;
    while (in >> x >> y >> z) {
        BufferedSample s;
        s.t_s = static_cast<double>(out.size()) * kDt;
        s.accel_g = Eigen::Vector3d(x, y, z) / 63.0;
        s.causal_g = fir.process(s.accel_g);
        out.push_back(s);
    }
    if (out.size() > 20) {
        for (std::size_t k = 0; k < 20; ++k) {
            out[k].causal_g = out[20].causal_g;
        }
    }
    return out;
}

void check_against_reference(const char* text, std::size_t n, const std::vector<Segment>& segs) {
    std::vector<BufferedSample> record = filter_record(text);
    ASSERT_EQ(record.size(), n);
    for (const Segment& seg : segs) {
        for (std::size_t k = seg.press; k < seg.release; ++k) {
            record[k].pressed = true;
        }
    }
    SolverScratch scratch;
    scratch.reserve(record.size());
    for (std::size_t i = 0; i < segs.size(); ++i) {
        // The whole gap between strokes is rest, as the pipeline passes it.
        const std::size_t r0 = i > 0 ? segs[i - 1].release : 0U;
        const std::size_t r1 = i + 1 < segs.size() ? segs[i + 1].press : record.size();
        StrokeInput in;
        in.samples = std::span<const BufferedSample>(record).subspan(r0, r1 - r0);
        in.press = segs[i].press - r0;
        in.release = segs[i].release - r0;
        const StrokeResult r = solve_thesis(in, {}, scratch);
        const Eigen::Vector3d& e = segs[i].expected_m;
        EXPECT_LT((r.displacement_m - e).norm(), 1e-15 + 1e-11 * e.norm())
            << "stroke " << i << ": got " << r.displacement_m.transpose() << ", reference "
            << e.transpose();
        EXPECT_NEAR(r.distance_m, std::hypot(e.x(), e.y()), 1e-12);
        EXPECT_DOUBLE_EQ(r.t_start, static_cast<double>(segs[i].press) * kDt);
        EXPECT_DOUBLE_EQ(r.t_end, static_cast<double>(segs[i].release) * kDt);
    }
}

TEST(ThesisMethodTest, MatchesReferenceOnRecordA) {
    // One 3 cm stroke along y, 0.57 s, 1.5 deg roll change; the button 50 ms late, 30 ms early.
    check_against_reference(
        kRecordA,
        200,
        {{78,
          137,
          Eigen::Vector3d(
              -0.00097967283693571475, 0.016403822752292099, -0.00027391758583530012)}});
}

TEST(ThesisMethodTest, MatchesReferenceOnRecordB) {
    // Two strokes sharing the rest between them: 10 cm at 30 deg in 0.4 s, then 5 cm at -120
    // deg in 0.8 s, with 1-2 deg tilt changes.
    check_against_reference(
        kRecordB,
        318,
        {{56,
          116,
          Eigen::Vector3d(0.083604890341542712, 0.049287656164950441, -0.0012784404028232746)},
         {172,
          253,
          Eigen::Vector3d(-0.013020600394723488, -0.028595518738887882, -0.00087525726441096247)}});
}

}  // namespace
}  // namespace zstar::core::thesis_method_test
