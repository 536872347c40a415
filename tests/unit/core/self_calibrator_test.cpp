// SelfCalibrator: recovers a known bias/scale/cross-axis error from simulated rests with enough
// spread, refuses with too little spread or nothing to correct, rejects outliers, deterministic,
// bounded storage, defers the fit only for near-duplicates while the gate is closed; the
// self-calibration file's round trip and errors.
#include "zstar/core/self_calibrator.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

namespace zstar::core {
namespace self_calibrator_test {
namespace {

/// raw = bias + gain a, a the specific force in g (gain: scale and cross-axis of the sensor).
struct Sensor {
    Eigen::Vector3d bias{0.04, -0.03, 0.05};
    Eigen::Matrix3d gain = (Eigen::Matrix3d() << 1.025,
                            0.008,
                            -0.006,  //
                            -0.004,
                            0.975,
                            0.010,  //
                            0.007,
                            -0.009,
                            1.03)
                               .finished();
    [[nodiscard]] Eigen::Vector3d read(const Eigen::Vector3d& a) const { return bias + gain * a; }
};

/// Gravity in the body frame for roll/pitch in degrees.
Eigen::Vector3d gravity(double roll_deg, double pitch_deg) {
    const double r = roll_deg * std::numbers::pi / 180.0;
    const double p = pitch_deg * std::numbers::pi / 180.0;
    return {-std::sin(p), std::sin(r) * std::cos(p), std::cos(r) * std::cos(p)};
}

/// `n` rests of `sensor` with roll and pitch uniform in +-`tilt_deg`, reading noise `noise_g`.
std::vector<RestObservation> rests(
    const Sensor& sensor, int n, double tilt_deg, double noise_g, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> tilt(-tilt_deg, tilt_deg);
    // Unit noise scaled by noise_g: a normal_distribution's sigma must be > 0, and noise_g may be
    // 0 (a noise-free case).
    std::normal_distribution<double> unit_noise(0.0, 1.0);
    const auto noise = [&] {
        return noise_g * unit_noise(rng);
    };
    std::vector<RestObservation> out;
    for (int i = 0; i < n; ++i) {
        const double roll = tilt(rng);
        const double pitch = tilt(rng);
        const Eigen::Vector3d raw =
            sensor.read(gravity(roll, pitch)) + Eigen::Vector3d(noise(), noise(), noise());
        out.push_back(RestObservation{raw, 0.006, 90});
    }
    return out;
}

SelfCalibrator feed(const std::vector<RestObservation>& rs, const SelfCalibrationConfig& config) {
    SelfCalibrator cal(config, SensorCalibration{});
    for (const auto& r : rs) {
        cal.add_rest(r);
    }
    return cal;
}

/// How far the calibrated sensor is from a rotation: max |singular value - 1| of C.matrix gain.
double scale_error(const SensorCalibration& c, const Sensor& sensor) {
    const Eigen::Matrix3d m = c.matrix * sensor.gain;
    const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(m).singularValues();
    return (sv - Eigen::Vector3d::Ones()).cwiseAbs().maxCoeff();
}

TEST(SelfCalibratorTest, RecoversBiasAndScaleFromRestsWithSpread) {
    const Sensor sensor;
    const auto rs = rests(sensor, 40, 50.0, 0.002, 1);
    const SelfCalibrator cal = feed(rs, SelfCalibrationConfig{});
    const SelfCalibrationReport& r = cal.report();
    EXPECT_EQ(r.state, SelfCalibrationState::Ready);
    EXPECT_TRUE(r.engaged);
    EXPECT_EQ(r.rests, 40U);
    EXPECT_EQ(r.rejected, 0U);
    EXPECT_GT(r.spread_deg, 60.0);
    EXPECT_GT(r.before_g, 0.02);
    EXPECT_LT(r.heldout_g, 0.25 * r.before_g);
    EXPECT_GT(r.confidence, 0.9);
    EXPECT_GE(r.determined, 6U);
    // Before: a 2.5-3 % scale error and a 71 mg bias; after, the corrected axes are within
    // 1.5 % of a rotation and a zero reading within 20 mg of zero (in a cap of +-50 degrees a
    // bias along the mean attitude and a scale along it nearly trade off: the prior holds that
    // combination back), and without noise within 1 % and 10 mg.
    EXPECT_GT(scale_error(SensorCalibration{}, sensor), 0.024);
    EXPECT_LT(scale_error(cal.calibration(), sensor), 0.015);
    EXPECT_LT(cal.calibration().apply(sensor.read(Eigen::Vector3d::Zero())).norm(), 0.02);
    const SelfCalibrator exact = feed(rests(sensor, 40, 50.0, 0.0, 1), SelfCalibrationConfig{});
    EXPECT_LT(scale_error(exact.calibration(), sensor), 0.01);
    EXPECT_LT(exact.calibration().apply(sensor.read(Eigen::Vector3d::Zero())).norm(), 0.01);
    EXPECT_LT(exact.report().heldout_g, 0.001);
    // Fresh attitudes inside the cap read 1 g within a few mg.
    for (const auto& t : rests(sensor, 20, 45.0, 0.0, 99)) {
        EXPECT_NEAR(cal.calibration().apply(t.mean_g).norm(), 1.0, 0.003);
    }
    EXPECT_EQ(r.bias_change_g, cal.calibration().bias_g);
}

TEST(SelfCalibratorTest, RefusesWithTooLittleSpread) {
    const Sensor sensor;
    const SelfCalibrator cal = feed(rests(sensor, 40, 3.0, 0.002, 2), SelfCalibrationConfig{});
    EXPECT_EQ(cal.report().state, SelfCalibrationState::Collecting);
    EXPECT_FALSE(cal.report().engaged);
    EXPECT_LT(cal.report().spread_deg, 8.0);
    EXPECT_EQ(cal.report().fits, 0U);
    EXPECT_TRUE(cal.calibration().is_identity());
}

TEST(SelfCalibratorTest, CollectsUntilEnoughRests) {
    const Sensor sensor;
    const auto rs = rests(sensor, 11, 50.0, 0.002, 3);
    const SelfCalibrator cal = feed(rs, SelfCalibrationConfig{});
    EXPECT_EQ(cal.report().state, SelfCalibrationState::Collecting);
    EXPECT_EQ(cal.report().rests, 11U);
    EXPECT_TRUE(cal.calibration().is_identity());
}

TEST(SelfCalibratorTest, RefusesWhenThereIsNothingToCorrect) {
    Sensor perfect;
    perfect.bias.setZero();
    perfect.gain.setIdentity();
    const SelfCalibrator cal = feed(rests(perfect, 40, 50.0, 0.002, 4), SelfCalibrationConfig{});
    EXPECT_EQ(cal.report().state, SelfCalibrationState::Refused);
    EXPECT_FALSE(cal.report().engaged);
    EXPECT_LT(cal.report().before_g, 0.004);
    EXPECT_TRUE(cal.calibration().is_identity());
}

TEST(SelfCalibratorTest, RejectsAMovingRestAndOneAt1point3g) {
    const Sensor sensor;
    const auto clean = rests(sensor, 30, 50.0, 0.002, 5);
    std::vector<RestObservation> dirty = clean;
    dirty.insert(dirty.begin() + 10, RestObservation{Eigen::Vector3d(0.1, 0.2, 1.28), 0.006, 90});
    dirty.insert(dirty.begin() + 20, RestObservation{Eigen::Vector3d(0.3, 0.1, 0.9), 0.09, 90});
    const SelfCalibrator a = feed(clean, SelfCalibrationConfig{});
    const SelfCalibrator b = feed(dirty, SelfCalibrationConfig{});
    EXPECT_EQ(b.report().rejected, 2U);
    EXPECT_EQ(b.report().rests, 30U);
    ASSERT_TRUE(b.report().engaged);
    // The outliers take no part: the same usable rests in the same order, the same fit.
    EXPECT_EQ(a.calibration().matrix, b.calibration().matrix);
    EXPECT_EQ(a.calibration().bias_g, b.calibration().bias_g);
}

TEST(SelfCalibratorTest, IsDeterministicAndRestoresFromItsRests) {
    const Sensor sensor;
    const auto rs = rests(sensor, 50, 40.0, 0.003, 6);
    const SelfCalibrator a = feed(rs, SelfCalibrationConfig{});
    const SelfCalibrator b = feed(rs, SelfCalibrationConfig{});
    EXPECT_EQ(a.calibration().matrix, b.calibration().matrix);
    EXPECT_EQ(a.calibration().bias_g, b.calibration().bias_g);
    EXPECT_EQ(a.report().heldout_g, b.report().heldout_g);
    SelfCalibrator c(SelfCalibrationConfig{}, SensorCalibration{});
    EXPECT_TRUE(c.restore(a.rests()));
    EXPECT_EQ(c.report().state, a.report().state);
    EXPECT_TRUE(c.report().engaged);
    // A restart fits once on all the rests; the running one kept a fit within 0.5 mg of it.
    for (const auto& r : a.rests()) {
        EXPECT_LT((c.calibration().apply(r.mean_g) - a.calibration().apply(r.mean_g)).norm(),
                  0.001);
    }
    c.clear();
    EXPECT_TRUE(c.rests().empty());
    EXPECT_TRUE(c.calibration().is_identity());
}

TEST(SelfCalibratorTest, StorageIsBoundedAndKeepsTheSpread) {
    SelfCalibrationConfig config;
    config.capacity = 16;
    const Sensor sensor;
    // 16 spread rests, then 40 more in one attitude: the spread ones are kept.
    auto rs = rests(sensor, 16, 50.0, 0.002, 7);
    const auto same = rests(sensor, 40, 0.5, 0.002, 8);
    rs.insert(rs.end(), same.begin(), same.end());
    const SelfCalibrator cal = feed(rs, config);
    EXPECT_EQ(cal.rests().size(), 16U);
    EXPECT_GT(cal.report().spread_deg, 40.0);
    EXPECT_EQ(cal.rests().back(), rs.back());  // the newest is always kept
}

/// 12 attitudes 2 degrees apart (roll -3..3, pitch -2..2): a spread of about 6 degrees, too
/// little for the gate, and no two within the 1 degree of a near-duplicate.
std::vector<Eigen::Vector2d> grid_attitudes() {
    std::vector<Eigen::Vector2d> out;
    for (const double roll : {-3.0, -1.0, 1.0, 3.0}) {
        for (const double pitch : {-2.0, 0.0, 2.0}) {
            out.emplace_back(roll, pitch);
        }
    }
    return out;
}

RestObservation rest_at(const Sensor& sensor, double roll_deg, double pitch_deg) {
    return RestObservation{sensor.read(gravity(roll_deg, pitch_deg)), 0.006, 90};
}

SelfCalibrationConfig small_store() {
    SelfCalibrationConfig config;
    config.capacity = 12;
    config.min_rests = 12;
    return config;
}

TEST(SelfCalibratorTest, DefersTheFitWhileAFullStoreOnlyGetsNearDuplicates) {
    const Sensor sensor;
    const auto grid = grid_attitudes();
    SelfCalibrator cal(small_store(), SensorCalibration{});
    for (const auto& a : grid) {
        cal.add_rest(rest_at(sensor, a(0), a(1)));
    }
    ASSERT_EQ(cal.rests().size(), 12U);
    ASSERT_EQ(cal.report().state, SelfCalibrationState::Collecting);
    ASSERT_EQ(cal.report().rests, 12U);
    const double before_g = cal.report().before_g;
    const double spread_deg = cal.report().spread_deg;
    ASSERT_LT(spread_deg, 15.0);
    // The store is full: each new rest 0.3 degrees from a stored one replaces it (stored), but
    // the first 7 leave the report as the last fit made it: no fit ran.
    for (std::size_t k = 0; k < 7; ++k) {
        const RestObservation dup = rest_at(sensor, grid[k](0) + 0.3, grid[k](1));
        EXPECT_FALSE(cal.add_rest(dup));
        EXPECT_EQ(cal.rests().back(), dup);
        EXPECT_EQ(cal.rests().size(), 12U);
        EXPECT_EQ(cal.report().before_g, before_g) << "near-duplicate " << k + 1;
        EXPECT_EQ(cal.report().spread_deg, spread_deg) << "near-duplicate " << k + 1;
    }
    // The 8th refits: the report is then that of a fresh fit of the rests now stored.
    cal.add_rest(rest_at(sensor, grid[7](0) + 0.3, grid[7](1)));
    EXPECT_NE(cal.report().before_g, before_g);
    SelfCalibrator fresh(small_store(), SensorCalibration{});
    fresh.restore(cal.rests());
    EXPECT_EQ(cal.report().before_g, fresh.report().before_g);
    EXPECT_EQ(cal.report().spread_deg, fresh.report().spread_deg);
    EXPECT_EQ(cal.report().state, SelfCalibrationState::Collecting);
    // ... and the count starts again: the next near-duplicate waits.
    const double refitted_g = cal.report().before_g;
    cal.add_rest(rest_at(sensor, grid[8](0) + 0.3, grid[8](1)));
    EXPECT_EQ(cal.report().before_g, refitted_g);
}

TEST(SelfCalibratorTest, ARestThatWidensTheSpreadRefitsAtOnce) {
    const Sensor sensor;
    auto grid = grid_attitudes();
    // The store fills with 11 of the attitudes and a second rest 0.3 degrees from the first:
    // it holds a near-duplicate pair, which the next rest thins out.
    grid.back() = grid.front() + Eigen::Vector2d(0.3, 0.0);
    SelfCalibrator cal(small_store(), SensorCalibration{});
    for (const auto& a : grid) {
        cal.add_rest(rest_at(sensor, a(0), a(1)));
    }
    ASSERT_EQ(cal.rests().size(), 12U);
    ASSERT_EQ(cal.report().state, SelfCalibrationState::Collecting);
    const double spread_deg = cal.report().spread_deg;
    // A new attitude 20 degrees out along the narrow (pitch) direction: the store drops the
    // older of the near-duplicate pair, and the fit runs now: the spread it reports includes the
    // new rest, wider than before.
    const RestObservation wide = rest_at(sensor, 0.0, 20.0);
    cal.add_rest(wide);
    EXPECT_EQ(cal.rests().back(), wide);
    EXPECT_GT(cal.report().spread_deg, spread_deg + 1.0);
    SelfCalibrator fresh(small_store(), SensorCalibration{});
    fresh.restore(cal.rests());
    EXPECT_EQ(cal.report().spread_deg, fresh.report().spread_deg);
    EXPECT_EQ(cal.report().before_g, fresh.report().before_g);
}

TEST(SelfCalibratorTest, ANearDuplicateRefitsOnceTheGateIsOpen) {
    SelfCalibrationConfig config;
    config.capacity = 16;
    const Sensor sensor;
    const auto rs = rests(sensor, 16, 50.0, 0.002, 10);
    const SelfCalibrator filled = feed(rs, config);
    ASSERT_NE(filled.report().state, SelfCalibrationState::Collecting);
    SelfCalibrator cal = filled;
    // Full store, gate open: every near-duplicate (0.1 degree from a stored rest) is fitted.
    for (std::size_t k = 0; k < 3; ++k) {
        const std::uint64_t fits = cal.report().fits;
        cal.add_rest(RestObservation{rs[k].mean_g + Eigen::Vector3d(0.002, 0, 0), 0.006, 90});
        EXPECT_EQ(cal.report().fits, fits + 1) << "near-duplicate " << k + 1;
    }
}

TEST(SelfCalibratorTest, RefusesABadConfiguration) {
    SelfCalibrationConfig config;
    config.capacity = SelfCalibrator::kMaxRests + 1;
    EXPECT_THROW(SelfCalibrator(config, SensorCalibration{}), std::invalid_argument);
    config = SelfCalibrationConfig{};
    config.min_rests = config.capacity + 1;
    EXPECT_THROW(SelfCalibrator(config, SensorCalibration{}), std::invalid_argument);
    SensorCalibration singular;
    singular.matrix.setZero();
    EXPECT_THROW(SelfCalibrator(SelfCalibrationConfig{}, singular), std::invalid_argument);
}

TEST(SelfCalibrationFileTest, RoundTripsExactly) {
    const Sensor sensor;
    const SelfCalibrator cal = feed(rests(sensor, 20, 50.0, 0.002, 9), SelfCalibrationConfig{});
    std::vector<SelfCalibrationRecord> records(2);
    records[0].sensor = 0;
    records[0].rests.assign(cal.rests().begin(), cal.rests().end());
    records[0].refined = cal.calibration();
    records[1].sensor = 3;
    records[1].base.bias_g = Eigen::Vector3d(0.1, 1.0 / 3.0, -2e-17);
    records[1].base.matrix(0, 1) = 0.01;
    const std::string text = format_self_calibration(records);
    const auto back = parse_self_calibration_text(text, "x.self");
    ASSERT_EQ(back.size(), 2U);
    EXPECT_EQ(back[0].rests, records[0].rests);
    ASSERT_TRUE(back[0].refined.has_value());
    EXPECT_EQ(back[0].refined->matrix, records[0].refined->matrix);
    EXPECT_EQ(back[0].refined->bias_g, records[0].refined->bias_g);
    EXPECT_EQ(back[1].sensor, 3U);
    EXPECT_EQ(back[1].base.bias_g, records[1].base.bias_g);
    EXPECT_EQ(back[1].base.matrix, records[1].base.matrix);
    EXPECT_TRUE(back[1].rests.empty());
    EXPECT_FALSE(back[1].refined.has_value());
}

TEST(SelfCalibrationFileTest, NamesTheLineOfAnError) {
    const std::string head = "sensor = 0\nbase_bias = 0 0 0\nbase_matrix = 1 0 0 0 1 0 0 0 1\n";
    const auto error_of = [](const std::string& text) {
        try {
            static_cast<void>(parse_self_calibration_text(text, "f.self"));
        } catch (const std::runtime_error& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_EQ(error_of(head + "rest = 0 0 1 0.01\n"), "f.self:4: 'rest' needs 5 numbers, got 4");
    EXPECT_EQ(error_of(head + "rest = 0 0 x 0.01 9\n"),
              "f.self:4: 'rest': not a number: 'x 0.01 9'");
    EXPECT_EQ(error_of("rest = 0 0 1 0 9\n"), "f.self:1: 'rest' before any 'sensor ='");
    EXPECT_EQ(error_of(head + "colour = red\n"), "f.self:4: unknown key 'colour'");
    EXPECT_EQ(error_of("sensor = 16\n"), "f.self:1: 'sensor' must be 0..15");
    EXPECT_EQ(error_of("sensor = 1\nbase_bias = 0 0 0\n"),
              "f.self:2: sensor 1: missing 'base_bias' or 'base_matrix'");
    EXPECT_EQ(error_of(head + "bias = 0 0 0\n"),
              "f.self:4: sensor 0: 'bias' and 'matrix' go together");
    EXPECT_EQ(error_of(head + head), "f.self:4: sensor 0 appears twice");
    EXPECT_EQ(error_of("garbage\n"), "f.self:1: expected 'key = value', got 'garbage'");
    EXPECT_TRUE(parse_self_calibration_text("# nothing yet\n", "f.self").empty());
}

}  // namespace
}  // namespace self_calibrator_test
}  // namespace zstar::core
