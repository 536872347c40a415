// Unit tests of the stroke simulator: frames, determinism, button timing, truth ranges, physics.
#include "zstar/sim/stroke_simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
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
};

void check_integration(
    Preset preset, std::uint64_t seed, bool rotate, Timing timing, double tolerance_m) {
    SimConfig config = clean_config(preset, seed);
    config.motion = preset_motion(preset);
    if (timing != Timing::Real) {
        config.conversion_rate_hz = config.sample_rate_hz;
        config.clock_error_max = 0;
    }
    if (timing == Timing::WideBand) {
        config.conversion_rate_hz = 60 * config.sample_rate_hz;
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
    for (int k = 0; k < 120 * 40; ++k) {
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
