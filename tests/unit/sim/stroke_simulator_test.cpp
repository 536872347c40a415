// Unit tests of the stroke simulator: frames, determinism, button timing, truth ranges, physics.
#include "zstar/sim/stroke_simulator.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::sim {
namespace {

constexpr double kG = detail::kGravityMps2;
constexpr double kPi = std::numbers::pi;

/// Noise-free, error-free, tremor-free: only motion, attitude, low-pass, hold and quantisation.
SimConfig clean_config(Preset preset, std::uint64_t seed) {
    SimConfig config;
    config.preset = preset;
    config.seed = seed;
    config.noise_density_ug = 0;
    config.sensor_errors = false;
    config.tremor_max_mg = 0;
    return config;
}

std::vector<SimSample> run(StrokeSimulator& sim, std::size_t n) {
    std::vector<SimSample> out;
    out.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        out.push_back(sim.next());
    }
    return out;
}

bool same(const SimSample& a, const SimSample& b) {
    return a.counts == b.counts && a.buttons == b.buttons;
}

TEST(StrokeSimulatorTest, LevelRestReadsOneGOnZ) {
    SimConfig config = clean_config(Preset::Replica, 7);
    config.max_strokes = 0;
    config.fixed_attitude_deg = std::array<double, 3>{0, 0, 35};
    StrokeSimulator sim(config);
    for (int i = 0; i < 500; ++i) {
        const SimSample s = sim.next();
        EXPECT_EQ(s.counts[0], 0);
        EXPECT_EQ(s.counts[1], 0);
        EXPECT_EQ(s.counts[2], 63);
        EXPECT_EQ(s.buttons, 0);
    }
    EXPECT_TRUE(sim.strokes().empty());
}

TEST(StrokeSimulatorTest, LevelRestWithNoiseAveragesToOneG) {
    SimConfig config;
    config.sensor_errors = false;
    config.max_strokes = 0;
    config.fixed_attitude_deg = std::array<double, 3>{0, 0, 0};
    StrokeSimulator sim(config);
    double sum_z = 0;
    double sum_x = 0;
    constexpr int kN = 12000;
    for (int i = 0; i < kN; ++i) {
        const SimSample s = sim.next();
        sum_x += s.counts[0];
        sum_z += s.counts[2];
    }
    EXPECT_NEAR(sum_z / kN, 63.0, 0.1);
    EXPECT_NEAR(sum_x / kN, 0.0, 0.1);
}

TEST(StrokeSimulatorTest, NinetyDegreeRollMovesGravityToY) {
    const auto f = detail::specific_force_body(kPi / 2, 0, 0.3, {0, 0, 0});
    EXPECT_NEAR(f[0], 0, 1e-12);
    EXPECT_NEAR(f[1], kG, 1e-12);
    EXPECT_NEAR(f[2], 0, 1e-12);

    SimConfig config = clean_config(Preset::Replica, 3);
    config.max_strokes = 0;
    config.fixed_attitude_deg = std::array<double, 3>{90, 0, 0};
    StrokeSimulator sim(config);
    const SimSample s = sim.next();
    EXPECT_EQ(s.counts[0], 0);
    EXPECT_EQ(s.counts[1], 63);
    EXPECT_EQ(s.counts[2], 0);
}

TEST(StrokeSimulatorTest, PitchUpMovesGravityToMinusX) {
    const auto f = detail::specific_force_body(0, kPi / 2, 0, {0, 0, 0});
    EXPECT_NEAR(f[0], -kG, 1e-12);
    EXPECT_NEAR(f[2], 0, 1e-12);
}

TEST(StrokeSimulatorTest, SpecificForceRotatesNavigationAccelerationIntoBody) {
    // Level, yaw 90 deg: the body x axis points along navigation +y.
    const auto f = detail::specific_force_body(0, 0, kPi / 2, {0, 1.0, 0});
    EXPECT_NEAR(f[0], 1.0, 1e-12);
    EXPECT_NEAR(f[1], 0.0, 1e-12);
    EXPECT_NEAR(f[2], kG, 1e-12);
}

TEST(StrokeSimulatorTest, TiltFormulasRecoverInitialAttitudeAtRest) {
    SimConfig config = clean_config(Preset::Full, 11);
    config.max_strokes = 0;
    StrokeSimulator sim(config);
    (void)sim.next();
    const SimProbe p = sim.probe();
    const auto& f = p.sensor_output_mps2;
    const double roll = std::atan2(f[1], f[2]);
    const double pitch = std::atan2(-f[0], std::hypot(f[1], f[2]));
    EXPECT_NEAR(roll, p.attitude_rad[0], 1e-9);
    EXPECT_NEAR(pitch, p.attitude_rad[1], 1e-9);
    EXPECT_NEAR(std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]), kG, 1e-9);
}

TEST(StrokeSimulatorTest, MinimumJerkProfile) {
    EXPECT_DOUBLE_EQ(detail::min_jerk(-1), 0.0);
    EXPECT_DOUBLE_EQ(detail::min_jerk(0), 0.0);
    EXPECT_DOUBLE_EQ(detail::min_jerk(0.5), 0.5);
    EXPECT_DOUBLE_EQ(detail::min_jerk(1), 1.0);
    EXPECT_DOUBLE_EQ(detail::min_jerk(2), 1.0);
}

TEST(StrokeSimulatorTest, SameSeedGivesIdenticalSamples) {
    for (const Preset preset : {Preset::Replica, Preset::Full}) {
        SimConfig config;
        config.preset = preset;
        config.seed = 42;
        config.button_bounce = true;
        StrokeSimulator a(config);
        StrokeSimulator b(config);
        const auto sa = run(a, 5000);
        const auto sb = run(b, 5000);
        for (std::size_t i = 0; i < sa.size(); ++i) {
            ASSERT_TRUE(same(sa[i], sb[i])) << "sample " << i;
        }
        ASSERT_EQ(a.strokes().size(), b.strokes().size());
        for (std::size_t i = 0; i < a.strokes().size(); ++i) {
            EXPECT_EQ(a.strokes()[i].motion_start_s, b.strokes()[i].motion_start_s);
            EXPECT_EQ(a.strokes()[i].displacement_m, b.strokes()[i].displacement_m);
            EXPECT_EQ(a.strokes()[i].press_s, b.strokes()[i].press_s);
        }
    }
}

// A bounded truth list keeps the newest strokes and changes nothing in the samples.
/// FNV-1a over the samples and the truth of a run: a fingerprint of the whole stream.
std::uint64_t fingerprint(const SimConfig& config, std::size_t n) {
    std::uint64_t h = 0xCBF29CE484222325ULL;
    const auto mix = [&h](std::uint64_t word) {
        for (int i = 0; i < 8; ++i) {
            h = (h ^ ((word >> (8 * i)) & 0xFFU)) * 0x100000001B3ULL;
        }
    };
    const auto mix_double = [&mix](double x) {
        std::uint64_t bits = 0;
        std::memcpy(&bits, &x, sizeof bits);
        mix(bits);
    };
    StrokeSimulator sim(config);
    for (std::size_t i = 0; i < n; ++i) {
        const SimSample s = sim.next();
        mix(static_cast<std::uint16_t>(s.counts[0]) |
            (static_cast<std::uint64_t>(static_cast<std::uint16_t>(s.counts[1])) << 16U) |
            (static_cast<std::uint64_t>(static_cast<std::uint16_t>(s.counts[2])) << 32U) |
            (static_cast<std::uint64_t>(s.buttons) << 48U));
    }
    for (const TruthStroke& t : sim.strokes()) {
        for (const double x : {t.motion_start_s,
                               t.motion_end_s,
                               t.press_s,
                               t.release_s,
                               t.displacement_m[0],
                               t.displacement_m[1],
                               t.displacement_m[2],
                               t.distance_m,
                               t.peak_lsb}) {
            mix_double(x);
        }
    }
    return h;
}

// The default motion (all minimum jerk, half the rotations shifted) gives the samples and truth
// it gave before stroke shapes existed: fingerprints recorded on that code (commit a8729b8), so
// that recordings and goldens made from the simulator stay valid. The bits are those of x86-64
// (SSE2 doubles, no fused multiply-add) with glibc's libm.
TEST(StrokeSimulatorTest, DefaultShapesReproduceTheSamplesOfBeforeShapes) {
#if !defined(__x86_64__)
    GTEST_SKIP() << "fingerprints recorded on x86-64";
#endif
    struct Case {
        Preset preset;
        std::uint64_t seed;
        bool bounce;
        std::uint64_t expected;
    };
    const std::vector<Case> cases{
        {Preset::Replica, 1, false, 0x7401f7f1de8eb0fcULL},
        {Preset::Replica, 42, true, 0x3a19153c32aaa86fULL},
        {Preset::Full, 1, false, 0x6d645f7dccaf7054ULL},
        {Preset::Full, 9100, false, 0xee589eef58a841caULL},
        {Preset::Full, 3, true, 0x09a2fa34c15f02b2ULL},
    };
    for (const Case& c : cases) {
        SimConfig config;
        config.preset = c.preset;
        config.seed = c.seed;
        config.button_bounce = c.bounce;
        const std::uint64_t got = fingerprint(config, 30000);
        EXPECT_EQ(got, c.expected) << std::hex << "0x" << got << "ULL preset "
                                   << static_cast<int>(c.preset) << std::dec << " seed " << c.seed;
        // The explicit default mix is the same as leaving it alone.
        config.motion = preset_motion(c.preset);
        EXPECT_EQ(fingerprint(config, 30000), got);
    }
}

TEST(StrokeSimulatorTest, TruthKeptBoundsTheListNotTheSamples) {
    SimConfig all;
    all.seed = 7;
    SimConfig last3 = all;
    last3.truth_kept = 3;
    SimConfig none = all;
    none.truth_kept = 0;
    StrokeSimulator a(all);
    StrokeSimulator b(last3);
    StrokeSimulator c(none);
    const auto sa = run(a, 20000);
    const auto sb = run(b, 20000);
    const auto sc = run(c, 20000);
    for (std::size_t i = 0; i < sa.size(); ++i) {
        ASSERT_TRUE(same(sa[i], sb[i])) << "sample " << i;
        ASSERT_TRUE(same(sa[i], sc[i])) << "sample " << i;
    }
    ASSERT_GT(a.strokes().size(), 5U);
    ASSERT_EQ(b.strokes().size(), 3U);
    EXPECT_TRUE(c.strokes().empty());
    const std::size_t offset = a.strokes().size() - 3;
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_EQ(b.strokes()[i].motion_start_s, a.strokes()[offset + i].motion_start_s);
        EXPECT_EQ(b.strokes()[i].displacement_m, a.strokes()[offset + i].displacement_m);
    }
}

TEST(StrokeSimulatorTest, DifferentSeedsGiveDifferentSamples) {
    SimConfig config;
    config.seed = 1;
    StrokeSimulator a(config);
    config.seed = 2;
    StrokeSimulator b(config);
    const auto sa = run(a, 2000);
    const auto sb = run(b, 2000);
    std::size_t differing = 0;
    for (std::size_t i = 0; i < sa.size(); ++i) {
        differing += same(sa[i], sb[i]) ? 0U : 1U;
    }
    EXPECT_GT(differing, sa.size() / 2);
    EXPECT_NE(a.strokes().front().motion_start_s, b.strokes().front().motion_start_s);
}

TEST(StrokeSimulatorTest, CopyContinuesIndependentlyAndIdentically) {
    SimConfig config;
    config.preset = Preset::Full;
    StrokeSimulator a(config);
    (void)run(a, 777);
    StrokeSimulator b = a;  // NOLINT(performance-unnecessary-copy-initialization)
    const auto sa = run(a, 3000);
    const auto sb = run(b, 3000);
    for (std::size_t i = 0; i < sa.size(); ++i) {
        ASSERT_TRUE(same(sa[i], sb[i])) << "sample " << i;
    }
    EXPECT_EQ(a.samples_emitted(), 3777U);
    StrokeSimulator c = std::move(b);
    EXPECT_EQ(c.samples_emitted(), 3777U);
}

TEST(StrokeSimulatorTest, NoiseAndErrorsDoNotChangeTheStrokes) {
    StrokeSimulator noisy(SimConfig{});
    StrokeSimulator clean(clean_config(Preset::Replica, 1));
    (void)run(noisy, 3000);
    (void)run(clean, 3000);
    ASSERT_EQ(noisy.strokes().size(), clean.strokes().size());
    for (std::size_t i = 0; i < noisy.strokes().size(); ++i) {
        EXPECT_EQ(noisy.strokes()[i].motion_start_s, clean.strokes()[i].motion_start_s);
        EXPECT_EQ(noisy.strokes()[i].release_s, clean.strokes()[i].release_s);
    }
}

/// The button at the middle of each stroke is pressed; it is released somewhere between
/// consecutive strokes; press precedes release; truth intervals are ordered.
void check_button(Preset preset, std::uint64_t seed, bool bounce) {
    SimConfig config;
    config.preset = preset;
    config.seed = seed;
    config.button_bounce = bounce;
    StrokeSimulator sim(config);
    const double rate = config.sample_rate_hz;
    const auto samples = run(sim, 120 * 120);
    const auto& strokes = sim.strokes();
    ASSERT_GT(strokes.size(), 20U);
    const auto sample_at = [&](double t) {
        return static_cast<std::size_t>(std::ceil(t * rate - 1e-9));
    };
    for (std::size_t i = 0; i < strokes.size(); ++i) {
        const TruthStroke& s = strokes[i];
        EXPECT_LT(s.press_s, s.release_s);
        EXPECT_LT(s.motion_start_s, s.motion_end_s);
        EXPECT_LT(s.press_s, 0.5 * (s.motion_start_s + s.motion_end_s));
        EXPECT_GT(s.release_s, 0.5 * (s.motion_start_s + s.motion_end_s));
        const std::size_t mid = sample_at(0.5 * (s.motion_start_s + s.motion_end_s));
        if (mid < samples.size()) {
            EXPECT_EQ(samples[mid].buttons & 1U, 1U) << "stroke " << i;
        }
        if (i + 1 < strokes.size()) {
            const TruthStroke& n = strokes[i + 1];
            EXPECT_LT(s.release_s, n.press_s);
            EXPECT_LT(s.motion_end_s, n.motion_start_s);
            // Some sample between the strokes reads released (several, in fact).
            std::size_t released = 0;
            for (std::size_t k = sample_at(s.release_s);
                 k < sample_at(n.press_s) && k < samples.size();
                 ++k) {
                released += (samples[k].buttons & 1U) == 0 ? 1U : 0U;
            }
            EXPECT_GE(released, 8U) << "between strokes " << i << " and " << i + 1;
        }
        if (!bounce) {
            // Every sample inside [press, release) reads pressed, and just outside reads released.
            for (std::size_t k = sample_at(s.press_s);
                 k < sample_at(s.release_s) && k < samples.size();
                 ++k) {
                ASSERT_EQ(samples[k].buttons & 1U, 1U) << "stroke " << i << " sample " << k;
            }
            const std::size_t after = sample_at(s.release_s);
            if (after < samples.size()) {
                EXPECT_EQ(samples[after].buttons & 1U, 0U);
            }
        }
    }
}

TEST(StrokeSimulatorTest, ButtonHeldDuringEachStrokeAndReleasedBetween) {
    check_button(Preset::Replica, 1, false);
    check_button(Preset::Full, 2, false);
    check_button(Preset::Full, 3, true);
}

TEST(StrokeSimulatorTest, BounceChattersAfterEdges) {
    SimConfig config;
    config.button_bounce = true;
    StrokeSimulator sim(config);
    const auto samples = run(sim, 120 * 60);
    std::size_t edges = 0;
    for (std::size_t k = 1; k < samples.size(); ++k) {
        edges += (samples[k].buttons != samples[k - 1].buttons) ? 1U : 0U;
    }
    // Each stroke has at least 2 clean edges plus at least 2 chatter edges at each end.
    EXPECT_GE(edges, 6 * (sim.strokes().size() - 1));
}

TEST(StrokeSimulatorTest, ReplicaTruthMatchesThesisStrokes) {
    StrokeSimulator sim(SimConfig{});
    (void)run(sim, 120 * 300);
    const auto& strokes = sim.strokes();
    ASSERT_GT(strokes.size(), 100U);
    double sum_t = 0;
    for (const TruthStroke& s : strokes) {
        const double t = s.motion_end_s - s.motion_start_s;
        sum_t += t;
        EXPECT_GE(t, 0.35 - 1e-12);
        EXPECT_LE(t, 0.9 + 1e-12);
        EXPECT_NEAR(s.distance_m, 0.03, 1e-9);
        // Along the sensor's +y axis, in the heading frame.
        EXPECT_NEAR(s.displacement_m[0], 0.0, 1e-9);
        EXPECT_NEAR(s.displacement_m[1], 0.03, 1e-9);
        EXPECT_NEAR(s.peak_lsb, 5.7735 * 0.03 / (t * t) / kG * 63.0, 1e-3);
    }
    EXPECT_NEAR(sum_t / static_cast<double>(strokes.size()), 0.57, 0.03);
}

TEST(StrokeSimulatorTest, FullTruthCoversThePresetRanges) {
    SimConfig config;
    config.preset = Preset::Full;
    StrokeSimulator sim(config);
    (void)run(sim, 120 * 600);
    const auto& strokes = sim.strokes();
    ASSERT_GT(strokes.size(), 150U);
    double min_d = 1;
    double max_d = 0;
    double min_t = 10;
    double max_t = 0;
    bool negative_x = false;
    bool negative_y = false;
    for (std::size_t i = 0; i < strokes.size(); ++i) {
        const TruthStroke& s = strokes[i];
        const double t = s.motion_end_s - s.motion_start_s;
        min_d = std::min(min_d, s.distance_m);
        max_d = std::max(max_d, s.distance_m);
        min_t = std::min(min_t, t);
        max_t = std::max(max_t, t);
        negative_x = negative_x || s.displacement_m[0] < 0;
        negative_y = negative_y || s.displacement_m[1] < 0;
        if (i > 0) {
            const double rest = s.motion_start_s - strokes[i - 1].motion_end_s;
            EXPECT_GE(rest, 0.6 - 1e-9);
        }
    }
    EXPECT_GE(min_d, 0.01);
    EXPECT_LE(max_d, 0.10);
    EXPECT_LT(min_d, 0.015);
    EXPECT_GT(max_d, 0.095);
    EXPECT_GE(min_t, 0.3);
    EXPECT_LE(max_t, 1.5);
    EXPECT_TRUE(negative_x && negative_y);
}

TEST(StrokeSimulatorTest, MaxStrokesThenRestsForever) {
    SimConfig config;
    config.preset = Preset::Full;
    config.max_strokes = 3;
    StrokeSimulator sim(config);
    const auto samples = run(sim, 120 * 60);
    EXPECT_EQ(sim.strokes().size(), 3U);
    for (std::size_t k = samples.size() - 120 * 30; k < samples.size(); ++k) {
        EXPECT_EQ(samples[k].buttons, 0);
    }
}

TEST(StrokeSimulatorTest, ReorientationPutsThePenDownInNewAttitudesBetweenStrokes) {
    SimConfig config;
    config.preset = Preset::Full;
    config.max_strokes = 8;
    MotionParams motion = preset_motion(Preset::Full);
    motion.reorient_max_deg = 40;
    config.motion = motion;
    SimConfig plain = config;
    plain.motion->reorient_max_deg = 0;
    StrokeSimulator sim(config);
    StrokeSimulator same(plain);
    // The attitude at each stroke's onset: tens of degrees apart with the put-down, a few
    // without; the button stays released while the pen is put down.
    std::vector<std::array<double, 3>> onsets;
    std::vector<std::array<double, 3>> plain_onsets;
    std::size_t next = 0;
    for (int k = 0; k < 120 * 60 && next < 8; ++k) {
        const SimSample s = sim.next();
        static_cast<void>(same.next());
        if (sim.strokes().size() > next) {
            onsets.push_back(sim.probe().attitude_rad);
            ++next;
        }
        if (same.strokes().size() > plain_onsets.size()) {
            plain_onsets.push_back(same.probe().attitude_rad);
        }
        static_cast<void>(s);
    }
    ASSERT_EQ(onsets.size(), 8U);
    ASSERT_GE(plain_onsets.size(), 8U);
    double largest = 0;
    double plain_largest = 0;
    for (std::size_t i = 1; i < 8; ++i) {
        largest = std::max({largest,
                            std::abs(onsets[i][0] - onsets[i - 1][0]),
                            std::abs(onsets[i][1] - onsets[i - 1][1])});
        plain_largest = std::max({plain_largest,
                                  std::abs(plain_onsets[i][0] - plain_onsets[i - 1][0]),
                                  std::abs(plain_onsets[i][1] - plain_onsets[i - 1][1])});
        EXPECT_LT(std::abs(onsets[i][0]), 40.5 * std::numbers::pi / 180);
    }
    EXPECT_GT(largest * 180 / std::numbers::pi, 20.0);
    EXPECT_LT(plain_largest * 180 / std::numbers::pi, 10.0);
    motion.reorient_max_deg = 81;
    config.motion = motion;
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
}

/// Rough physics cross-check: rotate the noise-free sensor output into the navigation frame
/// with the true attitude, remove gravity, integrate twice, and compare with the truth.
/// Sensor timing for the cross-check. The real one (125 Hz hold read at 120 Hz) jitters the
/// sample age by 0..8 ms in a 5 Hz beat, which alone moves a double integral by 1..2 mm; its
/// ~6 ms mean lag against the true attitude leaks g * Delta * lag of gravity while the pen
/// rotates (up to ~6 mm for the Full preset's rotations). Both are real, not model errors.
enum class Timing {
    Real,
    Locked,    ///< conversions at the host rate, no clock error: constant age
    WideBand,  ///< 7.2 kHz conversions, 3 kHz low-pass: lag ~0.1 ms, so no gravity leak
    Fine,      ///< WideBand sampled at 7.2 kHz: integration error far below a micrometre
};

void check_integration(Preset preset,
                       std::uint64_t seed,
                       bool rotate,
                       Timing timing,
                       double tolerance_m,
                       const ShapeMix& shapes = ShapeMix{}) {
    SimConfig config = clean_config(preset, seed);
    config.motion = preset_motion(preset);
    config.motion->shapes = shapes;
    if (timing != Timing::Real) {
        config.conversion_rate_hz = config.sample_rate_hz;
        config.clock_error_max = 0;
    }
    if (timing == Timing::Fine) {
        config.sample_rate_hz = 7200;
    }
    if (timing == Timing::WideBand || timing == Timing::Fine) {
        config.conversion_rate_hz = timing == Timing::Fine ? 7200 : 60 * config.sample_rate_hz;
        config.lowpass_hz = 3000;
        config.substeps = 1;
    }
    if (!rotate) {
        config.motion->rotation_sigma_deg = 0;
        config.motion->drift_sigma_deg_s = 0;
    }
    StrokeSimulator sim(config);
    const double dt = 1.0 / sim.config().sample_rate_hz;
    struct Row {
        double t;
        std::array<double, 3> accel_nav;
        std::array<double, 3> position_nav;
        double yaw;
    };
    std::vector<Row> rows;
    const auto samples = static_cast<int>(40 * sim.config().sample_rate_hz);
    for (int k = 0; k < samples; ++k) {
        (void)sim.next();
        const SimProbe p = sim.probe();
        const auto& f = p.sensor_output_mps2;
        const double cr = std::cos(p.attitude_rad[0]);
        const double sr = std::sin(p.attitude_rad[0]);
        const double cp = std::cos(p.attitude_rad[1]);
        const double sp = std::sin(p.attitude_rad[1]);
        const double cy = std::cos(p.attitude_rad[2]);
        const double sy = std::sin(p.attitude_rad[2]);
        // a_N = Rz Ry Rx f - g e_z.
        const double y1 = cr * f[1] - sr * f[2];
        const double z1 = sr * f[1] + cr * f[2];
        const double x2 = cp * f[0] + sp * z1;
        const double z2 = -sp * f[0] + cp * z1;
        rows.push_back({p.time_s,
                        {cy * x2 - sy * y1, sy * x2 + cy * y1, z2 - kG},
                        p.position_nav_m,
                        p.attitude_rad[2]});
    }
    const auto& strokes = sim.strokes();
    ASSERT_GT(strokes.size(), 10U);
    std::size_t checked = 0;
    double worst = 0;
    for (const TruthStroke& s : strokes) {
        // From mid-rest before to mid-rest after, with zero velocity at both ends.
        const auto first = static_cast<std::size_t>(std::floor((s.motion_start_s - 0.15) / dt));
        const auto last = static_cast<std::size_t>(std::ceil((s.motion_end_s + 0.15) / dt));
        if (last >= rows.size()) {
            break;
        }
        std::array<double, 3> v{};
        std::array<double, 3> p{};
        for (std::size_t k = first + 1; k <= last; ++k) {
            for (std::size_t i = 0; i < 3; ++i) {
                const double v_next =
                    v[i] + 0.5 * (rows[k - 1].accel_nav[i] + rows[k].accel_nav[i]) * dt;
                p[i] += 0.5 * (v[i] + v_next) * dt;
                v[i] = v_next;
            }
        }
        // Into the heading frame at onset (the probe's yaw at the onset sample).
        const auto onset = static_cast<std::size_t>(std::ceil(s.motion_start_s / dt));
        const double yaw = rows[onset].yaw;
        const double px = std::cos(yaw) * p[0] + std::sin(yaw) * p[1];
        const double py = -std::sin(yaw) * p[0] + std::cos(yaw) * p[1];
        EXPECT_NEAR(px, s.displacement_m[0], tolerance_m) << "stroke at " << s.motion_start_s;
        EXPECT_NEAR(py, s.displacement_m[1], tolerance_m) << "stroke at " << s.motion_start_s;
        EXPECT_NEAR(p[2], 0.0, tolerance_m);
        EXPECT_NEAR(std::hypot(px, py), s.distance_m, tolerance_m);
        worst = std::max(worst, std::hypot(px - s.displacement_m[0], py - s.displacement_m[1]));
        // The probe's truth position moved by the same amount.
        const auto& p0 = rows[first].position_nav;
        const auto& p1 = rows[last].position_nav;
        EXPECT_NEAR(std::hypot(p1[0] - p0[0], p1[1] - p0[1]), s.distance_m, 1e-9);
        ++checked;
    }
    EXPECT_GT(checked, 10U);
    std::printf(
        "integration check: worst endpoint error %.2f mm over %zu strokes\n", 1e3 * worst, checked);
}

TEST(StrokeSimulatorTest, IntegratedSpecificForceReproducesTruthDisplacement) {
    // Exact physics: translation only, or rotation with negligible sensor lag.
    check_integration(Preset::Replica, 5, false, Timing::Locked, 0.0002);
    check_integration(Preset::Full, 6, false, Timing::Locked, 0.0002);
    check_integration(Preset::Replica, 5, true, Timing::WideBand, 0.0005);
    check_integration(Preset::Full, 6, true, Timing::WideBand, 0.0005);
    // The real sensor timing: a few millimetres, as an accelerometer-only daemon will see.
    check_integration(Preset::Replica, 5, true, Timing::Real, 0.004);
    check_integration(Preset::Full, 6, true, Timing::Real, 0.008);
}

ShapeMix only(StrokeShape shape) {
    ShapeMix mix;
    mix.minimum_jerk = shape == StrokeShape::MinimumJerk ? 1 : 0;
    mix.fast_start = shape == StrokeShape::FastStart ? 1 : 0;
    mix.slow_start = shape == StrokeShape::SlowStart ? 1 : 0;
    mix.two_submovements = shape == StrokeShape::TwoSubmovements ? 1 : 0;
    mix.bowed = shape == StrokeShape::Bowed ? 1 : 0;
    return mix;
}

RotationMix only(RotationProfile profile) {
    RotationMix mix;
    mix.in_step = profile == RotationProfile::InStep ? 1 : 0;
    mix.shifted = profile == RotationProfile::Shifted ? 1 : 0;
    mix.linear = profile == RotationProfile::Linear ? 1 : 0;
    mix.early = profile == RotationProfile::Early ? 1 : 0;
    mix.late = profile == RotationProfile::Late ? 1 : 0;
    return mix;
}

constexpr std::array kAllShapes{StrokeShape::MinimumJerk,
                                StrokeShape::FastStart,
                                StrokeShape::SlowStart,
                                StrokeShape::TwoSubmovements,
                                StrokeShape::Bowed};

/// The hidden truth of a run sampled finely: the sensor origin and attitude at every sample.
struct Trace {
    double dt = 0;
    std::vector<std::array<double, 3>> position;
    std::vector<std::array<double, 3>> attitude;
    std::vector<TruthStroke> strokes;

    [[nodiscard]] std::size_t index(double t) const {
        return std::min(position.size() - 1, static_cast<std::size_t>(std::lround(t / dt)));
    }
    /// Central second difference of the position at sample k (1 <= k < size - 1), in m/s^2.
    [[nodiscard]] std::array<double, 3> accel(std::size_t k) const {
        std::array<double, 3> a{};
        for (std::size_t i = 0; i < 3; ++i) {
            a[i] = (position[k + 1][i] - 2.0 * position[k][i] + position[k - 1][i]) / (dt * dt);
        }
        return a;
    }
    [[nodiscard]] double speed(std::size_t k) const {
        return std::hypot(position[k + 1][0] - position[k - 1][0],
                          position[k + 1][1] - position[k - 1][1]) /
               (2.0 * dt);
    }
};

/// `strokes` strokes of the Full preset with the given mixes, sampled at 6 kHz, clean, no drift,
/// until half a second after the last motion ends.
Trace trace_strokes(const ShapeMix& shapes,
                    std::optional<RotationMix> rotation,
                    std::uint64_t seed,
                    std::size_t strokes) {
    SimConfig config = clean_config(Preset::Full, seed);
    config.sample_rate_hz = 6000;
    config.max_strokes = strokes;
    config.motion = preset_motion(Preset::Full);
    config.motion->shapes = shapes;
    config.motion->rotation_mix = rotation;
    config.motion->drift_sigma_deg_s = 0;
    config.motion->rotation_sigma_deg = 3;
    StrokeSimulator sim(config);
    Trace trace;
    trace.dt = 1.0 / config.sample_rate_hz;
    for (;;) {
        (void)sim.next();
        const SimProbe p = sim.probe();
        trace.position.push_back(p.position_nav_m);
        trace.attitude.push_back(p.attitude_rad);
        if (sim.strokes().size() == strokes && p.time_s > sim.strokes().back().motion_end_s + 0.5) {
            break;
        }
    }
    trace.strokes = sim.strokes();
    return trace;
}

// Every shape starts and ends at rest, with a continuous acceleration, and moves the sensor by
// exactly the truth displacement; peak_lsb is its real peak acceleration.
TEST(StrokeSimulatorTest, EveryShapeStartsAndEndsAtRestWithTheTruthDisplacement) {
    for (const StrokeShape shape : kAllShapes) {
        SCOPED_TRACE(std::string(name(shape)));
        const Trace trace = trace_strokes(only(shape), std::nullopt, 21, 8);
        ASSERT_EQ(trace.strokes.size(), 8U);
        for (const TruthStroke& s : trace.strokes) {
            EXPECT_EQ(s.shape, shape);
            const double peak = s.peak_lsb / 63.0 * kG;
            const std::size_t k0 = trace.index(s.motion_start_s - 0.1);
            const std::size_t k1 = trace.index(s.motion_end_s + 0.1);
            const std::size_t on = trace.index(s.motion_start_s);
            const std::size_t off = trace.index(s.motion_end_s);
            double max_accel = 0;
            double max_accel_step = 0;
            std::array<double, 3> prev = trace.accel(k0);
            for (std::size_t k = k0; k <= k1; ++k) {
                const auto a = trace.accel(k);
                const double norm = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
                max_accel = std::max(max_accel, norm);
                max_accel_step = std::max(
                    max_accel_step, std::hypot(a[0] - prev[0], a[1] - prev[1], a[2] - prev[2]));
                prev = a;
                if (k + 1 < on || k > off + 1) {
                    // At rest: the position does not move at all.
                    ASSERT_EQ(trace.position[k], trace.position[k + 1]) << "sample " << k;
                }
            }
            // Continuous acceleration (no step at the ends or anywhere): at 6 kHz a sample
            // changes it by a small share of its peak.
            EXPECT_LT(max_accel_step, 0.02 * peak) << "stroke at " << s.motion_start_s;
            EXPECT_NEAR(max_accel, peak, 2e-3 * peak) << "stroke at " << s.motion_start_s;
            // Near each end the acceleration has fallen to (almost) nothing.
            for (const std::size_t k : {on, off}) {
                const auto a = trace.accel(k);
                EXPECT_LT(std::hypot(a[0], a[1], a[2]), 0.05 * peak) << "sample " << k;
            }
            const auto& p0 = trace.position[k0];
            const auto& p1 = trace.position[k1];
            EXPECT_NEAR(std::hypot(p1[0] - p0[0], p1[1] - p0[1]), s.distance_m, 1e-12);
            EXPECT_EQ(p1[2], p0[2]);
        }
    }
}

TEST(StrokeSimulatorTest, ShapesHaveTheirCharacter) {
    for (const StrokeShape shape : kAllShapes) {
        SCOPED_TRACE(std::string(name(shape)));
        const Trace trace = trace_strokes(only(shape), std::nullopt, 22, 10);
        for (const TruthStroke& s : trace.strokes) {
            const std::size_t on = trace.index(s.motion_start_s);
            const std::size_t off = trace.index(s.motion_end_s);
            const double span = s.motion_end_s - s.motion_start_s;
            std::size_t fastest = on;
            std::vector<std::size_t> maxima;
            for (std::size_t k = on + 1; k < off; ++k) {
                fastest = trace.speed(k) > trace.speed(fastest) ? k : fastest;
                if (trace.speed(k) > trace.speed(k - 1) && trace.speed(k) >= trace.speed(k + 1)) {
                    maxima.push_back(k);
                }
            }
            const double peak_share = static_cast<double>(fastest - on) * trace.dt / span;
            // Largest distance from the chord, over the length.
            const auto& a = trace.position[on];
            const auto& b = trace.position[off];
            const double dx = b[0] - a[0];
            const double dy = b[1] - a[1];
            double bow = 0;
            for (std::size_t k = on; k <= off; ++k) {
                const auto& p = trace.position[k];
                bow = std::max(bow,
                               std::abs((p[0] - a[0]) * dy - (p[1] - a[1]) * dx) /
                                   (s.distance_m * s.distance_m));
            }
            switch (shape) {
                case StrokeShape::MinimumJerk:
                    EXPECT_NEAR(peak_share, 0.5, 0.01);
                    EXPECT_EQ(maxima.size(), 1U);
                    EXPECT_LT(bow, 1e-9);
                    break;
                case StrokeShape::FastStart:
                    EXPECT_GT(peak_share, 0.29);
                    EXPECT_LT(peak_share, 0.44);
                    EXPECT_EQ(maxima.size(), 1U);
                    break;
                case StrokeShape::SlowStart:
                    EXPECT_GT(peak_share, 0.56);
                    EXPECT_LT(peak_share, 0.71);
                    EXPECT_EQ(maxima.size(), 1U);
                    break;
                case StrokeShape::TwoSubmovements: {
                    ASSERT_EQ(maxima.size(), 2U) << "stroke at " << s.motion_start_s;
                    double dip = trace.speed(maxima[0]);
                    for (std::size_t k = maxima[0]; k <= maxima[1]; ++k) {
                        dip = std::min(dip, trace.speed(k));
                    }
                    EXPECT_LT(dip, 0.9 * std::min(trace.speed(maxima[0]), trace.speed(maxima[1])));
                    break;
                }
                case StrokeShape::Bowed:
                    // (Its speed may dip at the apex, where the sideways motion stops.)
                    EXPECT_GE(bow, 0.05 - 1e-6);
                    EXPECT_LE(bow, 0.25 + 1e-6);
                    break;
            }
            if (shape != StrokeShape::Bowed) {
                EXPECT_LT(bow, 1e-9);  // straight along the chord
            }
        }
    }
}

// The rotation's share done, r(tau), on the axis that turns most, for each profile.
TEST(StrokeSimulatorTest, RotationProfilesUnfoldAsDescribed) {
    for (const RotationProfile profile : {RotationProfile::InStep,
                                          RotationProfile::Linear,
                                          RotationProfile::Early,
                                          RotationProfile::Late}) {
        SCOPED_TRACE(std::string(name(profile)));
        const ShapeMix shapes = only(StrokeShape::TwoSubmovements);
        const Trace trace = trace_strokes(shapes, only(profile), 23, 10);
        std::size_t checked = 0;
        for (const TruthStroke& s : trace.strokes) {
            EXPECT_EQ(s.rotation, profile);
            const double span = s.motion_end_s - s.motion_start_s;
            const auto at = [&](double tau) {
                return trace.index(s.motion_start_s + tau * span);
            };
            // Every profile runs inside tau in [-0.1, 1.1], and the rests are longer than that.
            const auto& before = trace.attitude[at(-0.11)];
            const auto& after = trace.attitude[at(1.11)];
            std::size_t axis = 0;
            for (std::size_t i = 1; i < 3; ++i) {
                axis = std::abs(after[i] - before[i]) > std::abs(after[axis] - before[axis]) ? i
                                                                                             : axis;
            }
            const double total = after[axis] - before[axis];
            if (std::abs(total) < 0.5 * kPi / 180) {
                continue;
            }
            ++checked;
            const auto share = [&](double tau) {
                return (trace.attitude[at(tau)][axis] - before[axis]) / total;
            };
            const auto along = [&](double tau) {
                const auto& p0 = trace.position[at(-0.11)];
                const auto& p = trace.position[at(tau)];
                return std::hypot(p[0] - p0[0], p[1] - p0[1]) / s.distance_m;
            };
            switch (profile) {
                case RotationProfile::InStep:
                    for (double tau = 0; tau <= 1.0; tau += 0.05) {
                        EXPECT_NEAR(share(tau), along(tau), 1e-9) << tau;
                    }
                    break;
                case RotationProfile::Linear:
                    for (double tau = 0; tau <= 1.0; tau += 0.05) {
                        const double exact =
                            (static_cast<double>(at(tau)) * trace.dt - s.motion_start_s) / span;
                        EXPECT_NEAR(share(tau), std::clamp(exact, 0.0, 1.0), 1e-9) << tau;
                    }
                    break;
                case RotationProfile::Early:
                    EXPECT_GT(share(0.5), 0.9);
                    EXPECT_NEAR(share(0.61), 1.0, 1e-12);
                    break;
                case RotationProfile::Late:
                    EXPECT_LT(share(0.5), 0.1);
                    EXPECT_NEAR(share(0.39), 0.0, 1e-12);
                    break;
                case RotationProfile::Shifted:
                    break;
            }
        }
        EXPECT_GE(checked, 5U);
    }
}

// A mix picks every shape and profile about as often as its weight says, and changes nothing
// else that is drawn: the k-th stroke has the same length whatever the mix.
TEST(StrokeSimulatorTest, MixesPickByWeightAndKeepTheOtherDraws) {
    SimConfig config;
    config.preset = Preset::Full;
    config.seed = 5;
    config.max_strokes = 400;
    StrokeSimulator plain(config);
    config.motion = preset_motion(Preset::Full);
    config.motion->shapes = ShapeMix{1, 1, 1, 1, 0};
    config.motion->rotation_mix = RotationMix{1, 1, 1, 1, 1};
    StrokeSimulator mixed(config);
    while (plain.strokes().size() < 400 || mixed.strokes().size() < 400) {
        (void)plain.next();
        (void)mixed.next();
    }
    std::array<int, 5> shapes{};
    std::array<int, 5> profiles{};
    for (std::size_t i = 0; i < 400; ++i) {
        const TruthStroke& a = plain.strokes()[i];
        const TruthStroke& b = mixed.strokes()[i];
        // The same drawn length (its truth passes through the heading frame: a few ulp).
        EXPECT_NEAR(a.distance_m, b.distance_m, 1e-15) << "stroke " << i;
        EXPECT_EQ(a.shape, StrokeShape::MinimumJerk);
        EXPECT_TRUE(a.rotation == RotationProfile::InStep ||
                    a.rotation == RotationProfile::Shifted);
        ++shapes[static_cast<std::size_t>(b.shape)];
        ++profiles[static_cast<std::size_t>(b.rotation)];
    }
    for (std::size_t i = 0; i < 4; ++i) {
        EXPECT_NEAR(shapes[i], 100, 30) << name(kAllShapes[i]);
    }
    EXPECT_EQ(shapes[4], 0);  // a zero weight is never drawn
    for (const int n : profiles) {
        EXPECT_NEAR(n, 80, 25);
    }
}

TEST(StrokeSimulatorTest, IntegratedSpecificForceReproducesTruthForEveryShape) {
    for (const StrokeShape shape : kAllShapes) {
        SCOPED_TRACE(std::string(name(shape)));
        // The sensor's acceleration is the second derivative of the truth path, to the
        // micrometre; at 120 Hz the trapezoid's own error on the shorter sub-movements is what
        // takes the translation-only check to 0.3 mm.
        check_integration(Preset::Full, 7, false, Timing::Fine, 2e-6, only(shape));
        check_integration(Preset::Full, 7, false, Timing::Locked, 0.0003, only(shape));
        check_integration(Preset::Full, 7, true, Timing::WideBand, 0.0005, only(shape));
    }
}

TEST(StrokeSimulatorTest, ShapeAndProfileNamesAreStable) {
    EXPECT_EQ(name(StrokeShape::MinimumJerk), "minimum_jerk");
    EXPECT_EQ(name(StrokeShape::FastStart), "fast_start");
    EXPECT_EQ(name(StrokeShape::SlowStart), "slow_start");
    EXPECT_EQ(name(StrokeShape::TwoSubmovements), "two_submovements");
    EXPECT_EQ(name(StrokeShape::Bowed), "bowed");
    EXPECT_EQ(name(RotationProfile::InStep), "in_step");
    EXPECT_EQ(name(RotationProfile::Shifted), "shifted");
    EXPECT_EQ(name(RotationProfile::Linear), "linear");
    EXPECT_EQ(name(RotationProfile::Early), "early");
    EXPECT_EQ(name(RotationProfile::Late), "late");
}

TEST(StrokeSimulatorTest, CountsStayInRangeAndFinite) {
    SimConfig config;
    config.preset = Preset::Full;
    config.noise_density_ug = 700;
    config.tremor_max_mg = 35;
    config.motion = preset_motion(Preset::Full);
    config.motion->distance_m = {0.10, 0.15};
    config.motion->duration_s = {0.2, 0.25};  // up to ~2 g of motion: clipping must hold
    config.motion->tilt_max_deg = 70;
    config.motion->lift_sigma_m = 0.002;
    StrokeSimulator sim(config);
    bool clipped = false;
    for (int k = 0; k < 120 * 120; ++k) {
        const SimSample s = sim.next();
        for (const std::int16_t c : s.counts) {
            ASSERT_GE(c, -128);
            ASSERT_LE(c, 127);
            clipped = clipped || c == 127 || c == -128;
        }
        for (const double f : sim.probe().sensor_output_mps2) {
            ASSERT_TRUE(std::isfinite(f));
        }
    }
    EXPECT_TRUE(clipped);
    for (const TruthStroke& s : sim.strokes()) {
        EXPECT_TRUE(std::isfinite(s.peak_lsb) && std::isfinite(s.distance_m));
    }
}

TEST(StrokeSimulatorTest, NoiseHasTheLowPassedLevel) {
    SimConfig config;
    config.sensor_errors = false;
    config.tremor_max_mg = 0;
    config.max_strokes = 0;
    config.fixed_attitude_deg = std::array<double, 3>{0, 0, 0};
    config.counts_per_g = 6300;  // fine quantisation to measure the analogue noise
    StrokeSimulator sim(config);
    double sum = 0;
    double sum2 = 0;
    constexpr int kN = 60000;
    for (int k = 0; k < kN; ++k) {
        const double x = sim.next().counts[0] / 6300.0;  // clipped at 127 counts = 20 mg: ample
        sum += x;
        sum2 += x * x;
    }
    const double sigma_mg = 1e3 * std::sqrt(sum2 / kN - (sum / kN) * (sum / kN));
    EXPECT_NEAR(sigma_mg, 0.350 * std::sqrt(kPi * 62.5 / 2), 0.2);  // about 3.47 mg
}

TEST(StrokeSimulatorTest, SensorErrorsBiasTheRestReading) {
    SimConfig config;
    config.noise_density_ug = 0;
    config.tremor_max_mg = 0;
    config.max_strokes = 0;
    config.fixed_attitude_deg = std::array<double, 3>{0, 0, 0};
    bool any_offset = false;
    for (std::uint64_t seed = 1; seed <= 8; ++seed) {
        config.seed = seed;
        StrokeSimulator sim(config);
        const SimSample s = sim.next();
        // |bias| <= 150 mg (9.5 counts) plus 3 % scale and 2 % cross-axis of 1 g.
        EXPECT_LE(std::abs(s.counts[0]), 12);
        EXPECT_LE(std::abs(s.counts[2] - 63), 12);
        any_offset = any_offset || s.counts[0] != 0 || s.counts[2] != 63;
    }
    EXPECT_TRUE(any_offset);
}

TEST(StrokeSimulatorTest, RejectsInvalidConfig) {
    SimConfig config;
    config.sample_rate_hz = 0;
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
    config = SimConfig{};
    config.motion = preset_motion(Preset::Full);
    config.motion->duration_s = {1.0, 0.5};
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
    config = SimConfig{};
    config.substeps = 0;
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
    config = SimConfig{};
    config.motion = preset_motion(Preset::Full);
    config.motion->shapes = ShapeMix{0, 0, 0, 0, 0};
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
    config.motion->shapes = ShapeMix{1, -1, 0, 0, 0};
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
    config.motion->shapes = ShapeMix{};
    config.motion->rotation_mix = RotationMix{0, 0, std::nan(""), 0, 0};
    EXPECT_THROW(StrokeSimulator{config}, std::invalid_argument);
}

TEST(StrokeSimulatorTest, RunsFarFasterThanSixteenSensorsInRealTime) {
    SimConfig config;
    config.preset = Preset::Full;
    StrokeSimulator sim(config);
    constexpr int kN = 200000;
    const auto t0 = std::chrono::steady_clock::now();
    std::int64_t checksum = 0;
    for (int k = 0; k < kN; ++k) {
        const SimSample s = sim.next();
        checksum += s.counts[2] + s.buttons;
    }
    const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - t0;
    const double rate = kN / elapsed.count();
    RecordProperty("samples_per_second", std::to_string(static_cast<long long>(rate)));
    std::printf("stroke simulator: %.0f samples/s (checksum %lld)\n",
                rate,
                static_cast<long long>(checksum));
    // 16 sensors x 120 Hz in real time needs 1920 samples/s. Release reaches millions; keep the
    // bar low enough for Debug under sanitizers on a loaded CI machine.
    EXPECT_GT(rate, 10.0 * 1920.0);
}

}  // namespace
}  // namespace zstar::sim
