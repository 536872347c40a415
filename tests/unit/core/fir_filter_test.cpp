// FIR low-pass: taps against scipy, frequency response, linear phase, causal and centred output.
#include "zstar/core/fir_filter.hpp"

#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::core {
namespace {

constexpr double kFs = 120.0;

/// scipy.signal.firwin(21, 10.0, fs=120.0), scipy 1.10.1 (Debian 12 /usr/bin/python3), printed
/// with '%.17g'. The same taps as MATLAB's fir1(20, 10/60).
constexpr std::array<double, 21> kScipyTaps = {
    -0.0022183273231998124, -0.0036470833651830199, -0.0058179856701973138, -0.0061663350654743232,
    2.6000778767056382e-18, 0.017290150342201521,   0.047288348182100308,   0.086491438642463198,
    0.12646515163519786,    0.15648962827869148,    0.16765002868680032,    0.15648962827869148,
    0.12646515163519786,    0.086491438642463198,   0.047288348182100308,   0.017290150342201521,
    2.6000778767056382e-18, -0.0061663350654743232, -0.0058179856701973138, -0.0036470833651830199,
    -0.0022183273231998124,
};

double db(double magnitude) {
    return 20.0 * std::log10(magnitude);
}

std::vector<double> thesis_taps() {
    return design_lowpass(FirConfig{});
}

TEST(FirFilterTest, TapsMatchScipyFirwin) {
    const std::vector<double> taps = thesis_taps();
    ASSERT_EQ(taps.size(), kScipyTaps.size());
    for (std::size_t i = 0; i < taps.size(); ++i) {
        EXPECT_NEAR(taps[i], kScipyTaps[i], 1e-15) << "tap " << i;
    }
}

TEST(FirFilterTest, UnitDcGain) {
    const std::vector<double> taps = thesis_taps();
    double sum = 0.0;
    for (const double t : taps) {
        sum += t;
    }
    EXPECT_NEAR(sum, 1.0, 1e-15);
    EXPECT_NEAR(magnitude_response(taps, 0.0, kFs), 1.0, 1e-15);
}

TEST(FirFilterTest, PassBandAndCutOff) {
    const std::vector<double> taps = thesis_taps();
    // Values from scipy.signal.freqz on the taps above.
    EXPECT_NEAR(magnitude_response(taps, 5.0, kFs), 0.8855745238161228, 1e-12);
    // The window method puts the cut-off at -6 dB (0.5) before the DC normalisation; after it
    // the gain at 10 Hz is 0.5022 (-5.98 dB).
    const double h10 = magnitude_response(taps, 10.0, kFs);
    EXPECT_NEAR(h10, 0.5022074642898541, 1e-12);
    EXPECT_NEAR(h10, 0.5, 2.5e-3);
    EXPECT_NEAR(db(h10), -6.0, 0.05);
    // Monotonic pass band up to the cut-off, no ripple above 0 dB.
    double previous = 1.0;
    for (double f = 0.05; f <= 10.0; f += 0.05) {
        const double h = magnitude_response(taps, f, kFs);
        EXPECT_LE(h, previous + 1e-12) << f;
        previous = h;
    }
}

TEST(FirFilterTest, StopBand) {
    const std::vector<double> taps = thesis_taps();
    // At 20 Hz the response is -48.3 dB and falls below -50 dB at about 20.12 Hz; the first
    // side lobe (23.7 Hz) rises again to -48.6 dB, the later Hamming side lobes lie between
    // -52.2 dB (31 Hz) and -54.7 dB (54 Hz): "-52 dB stop band" in the thesis.
    EXPECT_NEAR(db(magnitude_response(taps, 20.0, kFs)), -48.27, 0.02);
    double first_below_50 = 0.0;
    double max_from_20 = -std::numeric_limits<double>::infinity();
    double max_from_28 = -std::numeric_limits<double>::infinity();
    double min_peak_from_28 = std::numeric_limits<double>::infinity();
    double prev2 = 0.0;
    double prev1 = 0.0;
    for (int i = 0; i <= 4000; ++i) {
        const double f = 20.0 + 0.01 * i;
        const double m = db(magnitude_response(taps, f, kFs));
        if (first_below_50 == 0.0 && m < -50.0) {
            first_below_50 = f;
        }
        max_from_20 = std::max(max_from_20, m);
        if (f >= 28.0) {
            max_from_28 = std::max(max_from_28, m);
            if (i >= 2 && prev1 > prev2 && prev1 > m) {  // a side-lobe peak at f - 0.01
                min_peak_from_28 = std::min(min_peak_from_28, prev1);
            }
        }
        prev2 = prev1;
        prev1 = m;
    }
    EXPECT_GT(first_below_50, 20.05);
    EXPECT_LT(first_below_50, 20.25);
    EXPECT_LT(max_from_20, -48.0);
    EXPECT_NEAR(max_from_20, -48.28, 0.05);
    EXPECT_LT(max_from_28, -52.0);  // Hamming side lobes: about -53 dB
    EXPECT_GT(min_peak_from_28, -55.0);
    // Nyquist.
    EXPECT_LT(db(magnitude_response(taps, 60.0, kFs)), -52.0);
}

TEST(FirFilterTest, LinearPhaseSymmetricTaps) {
    const std::vector<double> taps = thesis_taps();
    const std::size_t n = taps.size();
    // Exactly, not to rounding: filter_centered() folds the taps in pairs.
    for (std::size_t i = 0; i < n; ++i) {
        EXPECT_EQ(taps[i], taps[n - 1 - i]) << i;
    }
    // H(w) e^{j w (N-1)/2} is real: the phase is exactly -10 w (or off by pi in the stop band).
    for (const double f : {1.0, 3.0, 7.5, 12.0, 25.0, 40.0}) {
        const double w = 2.0 * std::numbers::pi * f / kFs;
        std::complex<double> h{0.0, 0.0};
        for (std::size_t i = 0; i < n; ++i) {
            h += taps[i] * std::polar(1.0, -w * (static_cast<double>(i) - 10.0));
        }
        EXPECT_NEAR(h.imag(), 0.0, 1e-15) << f;
    }
}

TEST(FirFilterTest, ImpulseResponseEqualsTaps) {
    FirFilter fir{FirConfig{}};
    EXPECT_EQ(fir.delay_samples(), 10U);
    const std::vector<double>& taps = fir.taps();
    for (std::size_t k = 0; k < taps.size() + 5U; ++k) {
        const Eigen::Vector3d x =
            (k == 0) ? Eigen::Vector3d(1.0, -2.0, 0.5) : Eigen::Vector3d::Zero();
        const Eigen::Vector3d y = fir.process(x);
        const double h = k < taps.size() ? taps[k] : 0.0;
        EXPECT_DOUBLE_EQ(y.x(), h) << k;
        EXPECT_DOUBLE_EQ(y.y(), -2.0 * h) << k;
        EXPECT_DOUBLE_EQ(y.z(), 0.5 * h) << k;
    }
}

TEST(FirFilterTest, CausalOutputDelaysRampByTenSamples) {
    FirFilter fir{FirConfig{}};
    for (int k = 0; k < 100; ++k) {
        const double t = static_cast<double>(k);
        const Eigen::Vector3d y = fir.process(Eigen::Vector3d(t, 2.0 * t, 1.0));
        if (k >= 20) {  // the ring is full: zero initial state no longer shows
            EXPECT_NEAR(y.x(), t - 10.0, 1e-12) << k;
            EXPECT_NEAR(y.y(), 2.0 * (t - 10.0), 1e-12) << k;
            EXPECT_NEAR(y.z(), 1.0, 1e-15) << k;
        }
    }
}

TEST(FirFilterTest, ZeroInitialStateAndReset) {
    FirFilter fir{FirConfig{}};
    std::vector<Eigen::Vector3d> first;
    for (int k = 0; k < 40; ++k) {
        first.push_back(fir.process(Eigen::Vector3d(1.0, std::sin(0.3 * k), -1.0)));
    }
    // Constant input from zero state: the output ramps through the taps' running sum.
    double cumulative = 0.0;
    for (std::size_t k = 0; k < 21; ++k) {
        cumulative += fir.taps()[k];
        EXPECT_NEAR(first[k].x(), cumulative, 1e-15) << k;
    }
    fir.reset();
    for (int k = 0; k < 40; ++k) {
        const Eigen::Vector3d y = fir.process(Eigen::Vector3d(1.0, std::sin(0.3 * k), -1.0));
        EXPECT_EQ(y, first[static_cast<std::size_t>(k)]) << k;
    }
}

TEST(FirFilterTest, CenteredEqualsCausalShiftedInTheInterior) {
    FirFilter fir{FirConfig{}};
    std::vector<Eigen::Vector3d> in(200);
    for (std::size_t k = 0; k < in.size(); ++k) {
        const double t = static_cast<double>(k) / kFs;
        in[k] = Eigen::Vector3d(std::sin(2 * std::numbers::pi * 3 * t), std::cos(17.0 * t), t * t);
    }
    std::vector<Eigen::Vector3d> centred(in.size());
    fir.filter_centered(in, centred);
    std::vector<Eigen::Vector3d> causal(in.size());
    for (std::size_t k = 0; k < in.size(); ++k) {
        causal[k] = fir.process(in[k]);
    }
    for (std::size_t k = 20; k < in.size(); ++k) {
        EXPECT_LT((centred[k - 10] - causal[k]).norm(), 1e-12) << k;
    }
}

TEST(FirFilterTest, CenteredFoldedTapsEqualTheDirectSumForOtherDesigns) {
    // The interior of filter_centered() multiplies each pair of mirrored inputs once; that is
    // the textbook sum only because every design's taps are exactly symmetric.
    for (const FirConfig config : {FirConfig{2, 20.0, kFs},
                                   FirConfig{40, 4.0, kFs},
                                   FirConfig{64, 1.5, 200.0},
                                   FirConfig{20, 10.0, kFs}}) {
        FirFilter fir{config};
        const std::vector<double> taps = design_lowpass(config);
        const std::size_t n = taps.size();
        for (std::size_t i = 0; i < n; ++i) {
            ASSERT_EQ(taps[i], taps[n - 1 - i]) << config.order << " tap " << i;
        }
        std::vector<Eigen::Vector3d> in(150);
        for (std::size_t k = 0; k < in.size(); ++k) {
            const double t = static_cast<double>(k) / kFs;
            in[k] = Eigen::Vector3d(std::sin(9.0 * t), std::cos(31.0 * t) + t, 1.0 - t * t);
        }
        std::vector<Eigen::Vector3d> out(in.size());
        fir.filter_centered(in, out);
        const std::size_t d = n / 2;
        for (std::size_t k = d; k + d < in.size(); ++k) {
            Eigen::Vector3d direct = Eigen::Vector3d::Zero();
            for (std::size_t i = 0; i < n; ++i) {
                direct += taps[i] * in[k + d - i];
            }
            EXPECT_LT((out[k] - direct).norm(), 1e-14) << config.order << " sample " << k;
        }
    }
}

TEST(FirFilterTest, CenteredStepIsSymmetricAroundTheStep) {
    const FirFilter fir{FirConfig{}};
    constexpr std::size_t kStep = 50;
    std::vector<Eigen::Vector3d> in(100, Eigen::Vector3d::Zero());
    for (std::size_t k = kStep; k < in.size(); ++k) {
        in[k] = Eigen::Vector3d(1.0, -3.0, 2.0);
    }
    std::vector<Eigen::Vector3d> out(in.size());
    fir.filter_centered(in, out);
    // The step lies between samples kStep - 1 and kStep: out[kStep + m] + out[kStep - 1 - m] is
    // the step height, and the response is flat 10 samples away.
    for (std::size_t m = 0; m < 15; ++m) {
        const Eigen::Vector3d sum = out[kStep + m] + out[kStep - 1 - m];
        EXPECT_LT((sum - Eigen::Vector3d(1.0, -3.0, 2.0)).norm(), 1e-14) << m;
    }
    EXPECT_LT(out[kStep - 11].norm(), 1e-15);
    EXPECT_LT((out[kStep + 10] - Eigen::Vector3d(1.0, -3.0, 2.0)).norm(), 1e-14);
    EXPECT_GT(out[kStep + 3].x(), out[kStep].x());  // rises through the step
}

TEST(FirFilterTest, CenteredPadsEdgesWithFirstAndLastSample) {
    const FirFilter fir{FirConfig{}};
    // A constant record stays constant up to the edges (no zero padding dip).
    std::vector<Eigen::Vector3d> in(30, Eigen::Vector3d(0.1, 0.2, 1.0));
    std::vector<Eigen::Vector3d> out(in.size());
    fir.filter_centered(in, out);
    for (const Eigen::Vector3d& y : out) {
        EXPECT_LT((y - Eigen::Vector3d(0.1, 0.2, 1.0)).norm(), 1e-15);
    }
    // A linear ramp passes unchanged in the interior; records shorter than the filter work too.
    std::vector<Eigen::Vector3d> ramp(5);
    for (std::size_t k = 0; k < ramp.size(); ++k) {
        ramp[k] = Eigen::Vector3d::Constant(static_cast<double>(k));
    }
    std::vector<Eigen::Vector3d> ramp_out(ramp.size());
    fir.filter_centered(ramp, ramp_out);
    for (const Eigen::Vector3d& y : ramp_out) {
        EXPECT_TRUE(y.allFinite());
        EXPECT_GE(y.x(), 0.0);
        EXPECT_LE(y.x(), 4.0);
    }
    EXPECT_NEAR(ramp_out[2].x(), 2.0, 1e-15);  // symmetric padding around the middle
    // Empty record: nothing happens.
    fir.filter_centered({}, {});
}

TEST(FirFilterTest, OtherDesignsKeepDcGainAndLength) {
    for (const unsigned order : {2U, 10U, 40U}) {
        const std::vector<double> taps = design_lowpass(FirConfig{order, 15.0, 250.0});
        ASSERT_EQ(taps.size(), order + 1U);
        EXPECT_NEAR(magnitude_response(taps, 0.0, 250.0), 1.0, 1e-14);
    }
    EXPECT_EQ(design_lowpass(FirConfig{0U, 10.0, 120.0}), std::vector<double>{1.0});
}

TEST(FirFilterTest, InvalidConfigsThrow) {
    EXPECT_THROW(design_lowpass(FirConfig{21U, 10.0, 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 0.0, 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, -1.0, 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 60.0, 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 70.0, 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 10.0, 0.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 10.0, -120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, std::nan(""), 120.0}), std::invalid_argument);
    EXPECT_THROW(design_lowpass(FirConfig{20U, 10.0, std::nan("")}), std::invalid_argument);
    EXPECT_THROW(FirFilter(FirConfig{3U, 10.0, 120.0}), std::invalid_argument);
}

}  // namespace
}  // namespace zstar::core
