// The per-stroke error model (uncertainty.hpp): units, monotonicity in the inputs that should
// raise the error, the textbook propagation of its physical terms, robustness, and the
// confidence mapping.
#include "zstar/core/uncertainty.hpp"

#include <array>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "zstar/core/types.hpp"

namespace zstar::core {
namespace {

/// An ordinary 3 cm stroke as the default method measures it.
ErrorInputs ordinary() {
    ErrorInputs in;
    in.dt_s = 1.0 / 120.0;
    in.window_s = 0.8;
    in.lsb_mps2 = kGravityMps2 / 63.0;
    in.rest_noise_mps2 = 0.05;
    in.pre_rest_samples = 42;
    in.post_rest_samples = 42;
    in.tilt_change_rad = 0.05;
    in.rest_norm_error = 0.02;
    in.drift_velocity_mps = 0.01;
    in.interp_change_m = 0.001;
    in.peak_accel_mps2 = 1.0;
    in.mean_jerk_mps3 = 5.0;
    in.threshold_mps2 = 0.16;
    in.edge_accel_mps2 = 0.02;
    in.distance_m = 0.03;
    return in;
}

double sigma(const ErrorInputs& in) {
    return error_terms(in, default_error_model()).total();
}

TEST(UncertaintyTest, OrdinaryStrokeIsMillimetres) {
    const double s = sigma(ordinary());
    EXPECT_GT(s, 2e-4);  // metres: not a fraction of a micrometre ...
    EXPECT_LT(s, 1e-2);  // ... nor centimetres for a clean 3 cm stroke
}

TEST(UncertaintyTest, NoiseTermIsTheDoubleIntegratedBrownianBridge) {
    // White noise s per sample through two integrations with the linear de-drift: the end
    // position has variance s^2 dt T^3 / 12 (constant 1 in the unit model).
    ErrorModel unit;
    unit.noise = 1.0;
    ErrorInputs in = ordinary();
    in.rest_noise_mps2 = 0.1;
    in.window_s = 1.2;
    const double expected = 0.1 * std::sqrt(in.dt_s * 1.2 * 1.2 * 1.2 / 12.0);
    EXPECT_NEAR(error_terms(in, unit).noise, expected, 1e-12);
    // T^1.5: twice the window, 2.83 times the noise term.
    in.window_s = 2.4;
    EXPECT_NEAR(error_terms(in, unit).noise, expected * std::pow(2.0, 1.5), 1e-12);
}

TEST(UncertaintyTest, GrowsWithNoiseWindowDriftAndEdgeMotion) {
    const double base = sigma(ordinary());
    ErrorInputs in = ordinary();
    in.rest_noise_mps2 *= 3;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.window_s *= 2;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.drift_velocity_mps *= 5;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.edge_accel_mps2 *= 5;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.distance_m *= 3;  // scale error acts on the distance
    EXPECT_GT(sigma(in), base);
}

TEST(UncertaintyTest, PostureTermIsTheDriftRateTimesTheSensitivity) {
    ErrorInputs in = ordinary();
    in.posture_m_per_radps = 0;
    const ErrorTerms none = error_terms(in, default_error_model());
    EXPECT_EQ(none.posture, 0.0);
    in.posture_m_per_radps = 0.5;  // m per rad/s
    const ErrorTerms some = error_terms(in, default_error_model());
    EXPECT_GT(default_error_model().posture, 0.0);
    EXPECT_NEAR(some.posture, default_error_model().posture * 0.5, 1e-15);
    EXPECT_GT(some.total(), none.total());
    in.posture_m_per_radps = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(error_terms(in, default_error_model()).posture, 0.0);
}

TEST(UncertaintyTest, ReferenceTermCarriesTheThesisMethodAlone) {
    ErrorInputs in = ordinary();
    // The default method never solves a reference: the term is 0 whatever its constant.
    EXPECT_EQ(error_terms(in, default_error_model()).reference, 0.0);
    in.reference_m = 0.012;
    EXPECT_EQ(error_terms(in, default_error_model()).reference, 0.0);
    // The thesis method judged by the default: the gap (plus 0.47 sigma_ref) is the band, and
    // the measured terms add nothing to a clean stroke.
    const ErrorModel judged = thesis_reference_error_model();
    const ErrorTerms t = error_terms(in, judged);
    EXPECT_DOUBLE_EQ(t.reference, 0.012);
    EXPECT_DOUBLE_EQ(t.total(), 0.012);
    // A fault keeps its prior on top.
    in.saturated = true;
    EXPECT_GT(error_terms(in, judged).total(), 0.012);
    in.saturated = false;
    in.reference_m = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(error_terms(in, judged).reference, 0.0);
}

TEST(UncertaintyTest, CovarianceIsTheUncertaintyAlongAndTheCrossTrackShareAcross) {
    const double sigma = 0.002;
    const double k = 0.5;
    // Along x: the variances sit on the diagonal.
    auto c = horizontal_covariance(0.03, 0.0, sigma, k);
    EXPECT_NEAR(c[0], sigma * sigma, 1e-18);
    EXPECT_NEAR(c[1], 0.0, 1e-18);
    EXPECT_NEAR(c[2], k * k * sigma * sigma, 1e-18);
    // Any direction: the variance along the displacement is the uncertainty squared, across it
    // k^2 of that, and the matrix is a rotation of the diagonal one (same trace, determinant).
    for (const double angle : {0.3, 1.9, -2.6}) {
        SCOPED_TRACE(angle);
        const double ux = std::cos(angle);
        const double uy = std::sin(angle);
        c = horizontal_covariance(0.05 * ux, 0.05 * uy, sigma, k);
        EXPECT_NEAR(ux * ux * c[0] + 2 * ux * uy * c[1] + uy * uy * c[2], sigma * sigma, 1e-18);
        EXPECT_NEAR(
            uy * uy * c[0] - 2 * ux * uy * c[1] + ux * ux * c[2], k * k * sigma * sigma, 1e-18);
        EXPECT_NEAR(c[0] * c[2] - c[1] * c[1], k * k * std::pow(sigma, 4), 1e-24);
    }
    // No direction: round, with the mean variance; nonsense in: finite and semi-definite out.
    c = horizontal_covariance(0.0, 0.0, sigma, k);
    EXPECT_NEAR(c[0], (1 + k * k) / 2 * sigma * sigma, 1e-18);
    EXPECT_EQ(c[1], 0.0);
    EXPECT_EQ(c[0], c[2]);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (const auto& in : {std::array<double, 4>{nan, 0.01, sigma, k},
                           std::array<double, 4>{0.01, 0.02, nan, k},
                           std::array<double, 4>{0.01, 0.02, -sigma, -k},
                           std::array<double, 4>{1e300, 1e300, sigma, k}}) {
        c = horizontal_covariance(in[0], in[1], in[2], in[3]);
        EXPECT_TRUE(std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]));
        EXPECT_GE(c[0], 0.0);
        EXPECT_GE(c[2], 0.0);
        EXPECT_LE(c[1] * c[1], c[0] * c[2] * (1 + 1e-12));
    }
}

TEST(UncertaintyTest, ShorterRestsPinTheTiltLess) {
    const double base = sigma(ordinary());
    ErrorInputs in = ordinary();
    in.pre_rest_samples = 5;
    in.post_rest_samples = 5;
    const double short_rests = sigma(in);
    EXPECT_GT(short_rests, base);
    in.pre_rest_samples = 0;  // no rest at all on one side: the direction is borrowed
    EXPECT_GT(sigma(in), short_rests);
}

TEST(UncertaintyTest, WeakerSignalIsLessCertain) {
    double last = 0;
    for (const double peak_lsb : {20.0, 6.0, 3.0, 1.5, 1.0, 0.5}) {
        ErrorInputs in = ordinary();
        in.rest_noise_mps2 = 0.01;  // undithered
        in.peak_accel_mps2 = peak_lsb * in.lsb_mps2;
        const double s = sigma(in);
        SCOPED_TRACE(peak_lsb);
        EXPECT_GE(s, last);
        last = s;
    }
}

TEST(UncertaintyTest, NothingMeasuredIsNotZeroUncertainty) {
    // No signal (peak 0, distance 0): a motion under half a count over the window would not
    // show, so the uncertainty stays at the size of such a motion.
    ErrorInputs in = ordinary();
    in.rest_noise_mps2 = 0;
    in.peak_accel_mps2 = 0;
    in.distance_m = 0;
    in.drift_velocity_mps = 0;
    in.edge_accel_mps2 = 0;
    in.interp_change_m = 0;
    const ErrorTerms e = error_terms(in, default_error_model());
    EXPECT_GT(e.weak, 0.0);
    EXPECT_GT(e.total(), 1e-3);
}

TEST(UncertaintyTest, LostSamplesIncreaseIt) {
    ErrorInputs in = ordinary();
    const ErrorTerms clean = error_terms(in, default_error_model());
    EXPECT_EQ(clean.gaps, 0.0);
    in.lost_samples = 8;
    in.lost_cubed_s3 = std::pow(8 * in.dt_s, 3);  // one run of 8 samples
    const ErrorTerms filled = error_terms(in, default_error_model());
    EXPECT_NEAR(filled.gaps, default_error_model().gaps * in.distance_m, 1e-15);
    EXPECT_GT(filled.total(), clean.total());
    // The curvature term (its constant fitted to 0 on the simulated sets: runs of 4 samples are
    // harmless there) with the textbook constant: the same samples lost in two runs of 4 miss
    // less curvature than in one run of 8.
    ErrorModel textbook = default_error_model();
    textbook.lost = 1.0;
    const ErrorTerms one_run = error_terms(in, textbook);
    EXPECT_GT(one_run.lost, 0.0);
    in.lost_cubed_s3 = 2 * std::pow(4 * in.dt_s, 3);
    EXPECT_LT(error_terms(in, textbook).lost, one_run.lost);
}

TEST(UncertaintyTest, FaultsAndTimeLimitRaiseIt) {
    const double base = sigma(ordinary());
    ErrorInputs in = ordinary();
    in.saturated = true;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.time_limit = true;
    EXPECT_GT(sigma(in), base);
    in = ordinary();
    in.too_short = true;
    EXPECT_GT(sigma(in), in.distance_m);
}

TEST(UncertaintyTest, NonFiniteInputsGiveAFiniteNonNegativeResult) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    ErrorInputs in = ordinary();
    in.rest_noise_mps2 = nan;
    in.window_s = inf;
    in.drift_velocity_mps = -1;
    in.distance_m = nan;
    in.dt_s = 0;
    in.lsb_mps2 = -3;
    const double s = sigma(in);
    EXPECT_TRUE(std::isfinite(s));
    EXPECT_GE(s, 0.0);
    EXPECT_TRUE(std::isfinite(sigma(ErrorInputs{})));
}

TEST(UncertaintyTest, ATermThatOverflowsIsNoMeasurementNotPerfect) {
    ErrorTerms e;
    e.noise = 1e200;  // squared: inf
    EXPECT_EQ(e.total(), kNoMeasurementUncertaintyM);
    e.noise = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(e.total(), kNoMeasurementUncertaintyM);
    EXPECT_EQ(confidence_from_uncertainty(e.total()), confidence_from_uncertainty(1.0));
}

TEST(UncertaintyTest, ConfidenceMappingIsDocumentedAndMonotonic) {
    EXPECT_DOUBLE_EQ(confidence_from_uncertainty(0.0), 1.0);
    EXPECT_DOUBLE_EQ(confidence_from_uncertainty(kConfidenceScaleM), 0.5);
    EXPECT_NEAR(confidence_from_uncertainty(2 * kConfidenceScaleM), 0.2, 1e-12);
    double last = 1.0;
    for (double u = 1e-4; u < 0.1; u *= 1.5) {
        const double c = confidence_from_uncertainty(u);
        EXPECT_LT(c, last);
        EXPECT_GT(c, 0.0);
        last = c;
    }
    EXPECT_EQ(confidence_from_uncertainty(std::numeric_limits<double>::quiet_NaN()), 0.0);
    EXPECT_EQ(confidence_from_uncertainty(-1.0), 0.0);
}

}  // namespace
}  // namespace zstar::core
