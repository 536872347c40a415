// Calibration: six-position method, ellipsoid fit on synthetic sensors, file round trip and
// validation.
#include "zstar/core/calibration.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

namespace zstar::core {
namespace {

/// A synthetic sensor: raw = bias + diag(scale) (I + M) a, a the specific force in g.
struct SyntheticSensor {
    Eigen::Vector3d bias{0, 0, 0};
    Eigen::Vector3d scale{1, 1, 1};
    Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();  ///< M, zero diagonal

    [[nodiscard]] Eigen::Vector3d read(const Eigen::Vector3d& a) const {
        return bias + scale.asDiagonal() * ((Eigen::Matrix3d::Identity() + cross) * a);
    }
    [[nodiscard]] SixPoses six_poses() const {
        return SixPoses{read(Eigen::Vector3d::UnitX()),
                        read(-Eigen::Vector3d::UnitX()),
                        read(Eigen::Vector3d::UnitY()),
                        read(-Eigen::Vector3d::UnitY()),
                        read(Eigen::Vector3d::UnitZ()),
                        read(-Eigen::Vector3d::UnitZ())};
    }
};

TEST(CalibrationTest, IdentityByDefault) {
    SensorCalibration cal;
    EXPECT_TRUE(cal.is_identity());
    EXPECT_EQ(cal.apply(Eigen::Vector3d(0.1, 0.2, 0.9)), Eigen::Vector3d(0.1, 0.2, 0.9));
    cal.bias_g.x() = 1e-9;
    EXPECT_FALSE(cal.is_identity());
    cal = SensorCalibration{};
    cal.matrix(1, 2) = 1e-9;
    EXPECT_FALSE(cal.is_identity());
}

TEST(CalibrationTest, SixPositionRecoversBiasAndScale) {
    SyntheticSensor sensor;
    sensor.bias = Eigen::Vector3d(0.12, -0.08, 0.15);
    sensor.scale = Eigen::Vector3d(1.03, 0.97, 1.01);
    const SixPoses poses = sensor.six_poses();
    const SensorCalibration cal = six_position_calibration(poses);
    EXPECT_LT((cal.bias_g - sensor.bias).norm(), 1e-9);
    for (Eigen::Index i = 0; i < 3; ++i) {
        EXPECT_NEAR(cal.matrix(i, i), 1.0 / sensor.scale(i), 1e-9) << i;
    }
    EXPECT_LT((cal.matrix - cal.matrix.diagonal().asDiagonal().toDenseMatrix()).norm(), 1e-12);
    EXPECT_LT((cal.apply(poses.x_up) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
    EXPECT_LT((cal.apply(poses.z_down) + Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    EXPECT_LT(cal.residual_g, 1e-12);
}

TEST(CalibrationTest, SixPositionWithCrossAxis) {
    SyntheticSensor sensor;
    sensor.bias = Eigen::Vector3d(-0.1, 0.05, 0.02);
    sensor.scale = Eigen::Vector3d(0.98, 1.02, 1.04);
    sensor.cross << 0.0, 0.02, -0.01,  //
        -0.015, 0.0, 0.012,            //
        0.008, -0.02, 0.0;
    const SixPoses poses = sensor.six_poses();
    const SensorCalibration cal = six_position_calibration(poses);
    // Bias and scale are exact even with cross-axis terms (they cancel in the up/down pairs).
    EXPECT_LT((cal.bias_g - sensor.bias).norm(), 1e-9);
    for (Eigen::Index i = 0; i < 3; ++i) {
        EXPECT_NEAR(cal.matrix(i, i), 1.0 / sensor.scale(i), 1e-9) << i;
        for (Eigen::Index j = 0; j < 3; ++j) {
            if (i != j) {  // first-order correction: matrix = (I - asin(M)) diag(1/S)
                EXPECT_NEAR(
                    cal.matrix(j, i), -std::asin(sensor.cross(j, i)) / sensor.scale(i), 1e-12)
                    << j << "," << i;
            }
        }
    }
    // A first-order correction leaves second-order errors: (2 %)^2 scale.
    for (const Eigen::Vector3d& a : {Eigen::Vector3d(1, 0, 0),
                                     Eigen::Vector3d(0, -1, 0),
                                     Eigen::Vector3d(0, 0.6, 0.8),
                                     Eigen::Vector3d(-0.6, 0, 0.8)}) {
        EXPECT_LT((cal.apply(sensor.read(a)) - a).norm(), 1e-3);
    }
    // Bias and scale alone would leave the cross-axis error (about 2 %).
    const Eigen::Vector3d a(0, 0.6, 0.8);
    const Eigen::Vector3d scaled_only = (sensor.read(a) - sensor.bias).cwiseQuotient(sensor.scale);
    EXPECT_GT((scaled_only - a).norm(), 1e-2);
    EXPECT_LT(cal.residual_g, 1e-3);
}

TEST(CalibrationTest, SixPositionThesisKitFigures) {
    // The thesis's own kit (docs/algorithm.md 1 step 1), in g; off-axis readings not given (0).
    SixPoses poses;
    poses.x_up = Eigen::Vector3d(1.0952, 0, 0);
    poses.x_down = Eigen::Vector3d(-1.0146, 0, 0);
    poses.y_up = Eigen::Vector3d(0, 1.0151, 0);
    poses.y_down = Eigen::Vector3d(0, -1.0071, 0);
    poses.z_up = Eigen::Vector3d(0, 0, 1.0341);
    poses.z_down = Eigen::Vector3d(0, 0, -0.9802);
    const SensorCalibration cal = six_position_calibration(poses);
    EXPECT_NEAR(cal.bias_g.x(), 0.0403, 1e-12);
    EXPECT_NEAR(cal.bias_g.y(), 0.0040, 1e-12);
    EXPECT_NEAR(cal.bias_g.z(), 0.02695, 1e-12);
    EXPECT_NEAR(1.0 / cal.matrix(0, 0), 1.0549, 1e-12);
    EXPECT_NEAR(1.0 / cal.matrix(1, 1), 1.0111, 1e-12);
    EXPECT_NEAR(1.0 / cal.matrix(2, 2), 1.00715, 1e-12);
    // Off-axis readings equal in the up and down poses carry no cross-axis term.
    EXPECT_EQ(cal.matrix(1, 0), 0.0);
    EXPECT_EQ(cal.matrix(0, 2), 0.0);
    EXPECT_NEAR(cal.apply(poses.x_up).x(), 1.0, 1e-12);
    EXPECT_NEAR(cal.apply(poses.z_down).z(), -1.0, 1e-12);
}

TEST(CalibrationTest, SixPositionRejectsDegeneratePoses) {
    SyntheticSensor sensor;
    SixPoses poses = sensor.six_poses();
    SixPoses same = poses;
    same.y_down = same.y_up;  // y never turned over
    EXPECT_THROW(six_position_calibration(same), std::invalid_argument);
    SixPoses swapped = poses;
    std::swap(swapped.z_up, swapped.z_down);  // up and down confused
    EXPECT_THROW(six_position_calibration(swapped), std::invalid_argument);
    SixPoses nan = poses;
    nan.x_up.y() = std::nan("");
    EXPECT_THROW(six_position_calibration(nan), std::invalid_argument);
}

// --- ellipsoid fit -----------------------------------------------------------------------------

Eigen::Vector3d random_direction(std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

/// Poses of a sensor whose true correction is k (r - b): r = b + k^-1 a for |a| = 1.
std::vector<Eigen::Vector3d> ellipsoid_poses(const Eigen::Matrix3d& k,
                                             const Eigen::Vector3d& b,
                                             std::size_t n,
                                             std::mt19937_64& rng,
                                             double noise_g = 0.0) {
    std::normal_distribution<double> noise(0.0, noise_g > 0.0 ? noise_g : 1.0);
    const Eigen::Matrix3d k_inv = k.inverse();
    std::vector<Eigen::Vector3d> poses;
    for (std::size_t i = 0; i < n; ++i) {
        // The six axis poses first, then random ones: a realistic calibration session.
        Eigen::Vector3d a;
        if (i < 6) {
            a = (i % 2 == 0 ? 1.0 : -1.0) * Eigen::Vector3d::Unit(static_cast<Eigen::Index>(i / 2));
            a += 0.05 * random_direction(rng);  // held by hand, a few degrees off
            a.normalize();
        } else {
            a = random_direction(rng);
        }
        Eigen::Vector3d r = b + k_inv * a;
        if (noise_g > 0.0) {
            r += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
        }
        poses.push_back(r);
    }
    return poses;
}

TEST(CalibrationTest, EllipsoidFitRecoversFullModelFromTwelvePoses) {
    std::mt19937_64 rng(7);
    Eigen::Matrix3d k;
    k << 1.03, 0.02, -0.015,  //
        0.0, 0.97, 0.01,      //
        0.0, 0.0, 1.02;
    const Eigen::Vector3d b(0.14, -0.11, 0.07);
    for (int trial = 0; trial < 5; ++trial) {
        const std::vector<Eigen::Vector3d> poses = ellipsoid_poses(k, b, 12, rng);
        const SensorCalibration cal = ellipsoid_fit(poses);
        EXPECT_LT((cal.bias_g - b).norm(), 1e-8) << trial;
        EXPECT_LT((cal.matrix - k).norm(), 1e-8) << trial;
        EXPECT_LT(cal.residual_g, 1e-10) << trial;
        for (const Eigen::Vector3d& r : poses) {
            EXPECT_NEAR(cal.apply(r).norm(), 1.0, 1e-10);
        }
    }
}

TEST(CalibrationTest, EllipsoidFitRecoversBiasAndScaleFromSixPoses) {
    // Six poses fix six unknowns: bias and diagonal scale (the cross-axis terms stay 0).
    std::mt19937_64 rng(11);
    const Eigen::Matrix3d k = Eigen::Vector3d(1.04, 0.96, 1.01).asDiagonal();
    const Eigen::Vector3d b(-0.15, 0.09, 0.12);
    for (int trial = 0; trial < 5; ++trial) {
        const std::vector<Eigen::Vector3d> poses = ellipsoid_poses(k, b, 6, rng);
        const SensorCalibration cal = ellipsoid_fit(poses);
        EXPECT_LT((cal.bias_g - b).norm(), 1e-8) << trial;
        EXPECT_LT((cal.matrix - k).norm(), 1e-8) << trial;
        EXPECT_LT(cal.residual_g, 1e-10) << trial;
    }
}

TEST(CalibrationTest, EllipsoidFitWithNoise) {
    std::mt19937_64 rng(3);
    Eigen::Matrix3d k;
    k << 0.98, -0.02, 0.01,  //
        0.0, 1.03, 0.015,    //
        0.0, 0.0, 0.99;
    const Eigen::Vector3d b(0.05, 0.12, -0.1);
    // 1 mg per axis: 2 s averages of 3.5 mg noise plus some quantisation left over.
    const std::vector<Eigen::Vector3d> poses = ellipsoid_poses(k, b, 24, rng, 1e-3);
    const SensorCalibration cal = ellipsoid_fit(poses);
    EXPECT_LT((cal.bias_g - b).cwiseAbs().maxCoeff(), 3e-3);
    EXPECT_LT((cal.matrix - k).cwiseAbs().maxCoeff(), 5e-3);
    EXPECT_GT(cal.residual_g, 1e-4);
    EXPECT_LT(cal.residual_g, 3e-3);
    // Far better than leaving the sensor uncorrected.
    const Eigen::Vector3d test = b + k.inverse() * Eigen::Vector3d(0.3, -0.5, 0.81).normalized();
    EXPECT_NEAR(cal.apply(test).norm(), 1.0, 3e-3);
}

TEST(CalibrationTest, EllipsoidFitRejectsDegenerateInput) {
    std::mt19937_64 rng(5);
    const std::vector<Eigen::Vector3d> five =
        ellipsoid_poses(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 5, rng);
    EXPECT_THROW(ellipsoid_fit(five), std::invalid_argument);
    // All poses in one plane (the pen only turned about z): z bias and scale are not observable.
    std::vector<Eigen::Vector3d> flat;
    for (int i = 0; i < 12; ++i) {
        const double a = 0.5 * i;
        flat.emplace_back(std::cos(a), std::sin(a), 0.0);
    }
    EXPECT_THROW(ellipsoid_fit(flat), std::invalid_argument);
    // Twelve times the same pose.
    const std::vector<Eigen::Vector3d> same(12, Eigen::Vector3d(0, 0, 1));
    EXPECT_THROW(ellipsoid_fit(same), std::invalid_argument);
    std::vector<Eigen::Vector3d> nan =
        ellipsoid_poses(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 12, rng);
    nan[4].x() = std::nan("");
    EXPECT_THROW(ellipsoid_fit(nan), std::invalid_argument);
}

// --- text ------------------------------------------------------------------------------------
// core parses and formats the calibration text; the programs open the files (zstar/text_file.hpp,
// tested in tests/unit/daemon/text_file_test.cpp).

/// Parses `text` and returns the exception message ("" if it parsed).
std::string parse_error(const std::string& text) {
    try {
        static_cast<void>(parse_calibration_text(text, "bad.cal"));
    } catch (const std::runtime_error& e) {
        return e.what();
    }
    return "";
}

TEST(CalibrationTextTest, FormatParseRoundTripIsExact) {
    SensorCalibration cal;
    cal.bias_g = Eigen::Vector3d(1.0 / 3.0, -0.1, 2.0e-17);
    cal.matrix << 1.0 / 1.0549, 1e-3 / 7.0, -0.0123456789012345678,  //
        0.0, 1.0 / 1.0111, std::nextafter(0.01, 1.0),                //
        -1.0 / 3e5, 0.0, 1.0 / 1.00715;
    cal.residual_g = 0.000123456789;
    const std::string text = format_calibration(cal);
    EXPECT_EQ(text.rfind("# zstard sensor calibration", 0), 0U) << text;
    EXPECT_EQ(text.back(), '\n');
    const SensorCalibration back = parse_calibration_text(text, "sensor0.cal");
    EXPECT_EQ(back.bias_g, cal.bias_g);
    EXPECT_EQ(back.matrix, cal.matrix);
    EXPECT_EQ(back.residual_g, cal.residual_g);
    // Extreme values still fit the formatted text whole.
    SensorCalibration extreme;
    extreme.bias_g = Eigen::Vector3d::Constant(-std::numeric_limits<double>::max());
    extreme.matrix = Eigen::Matrix3d::Identity() * -std::numeric_limits<double>::denorm_min();
    extreme.matrix(0, 0) = -1.2345678901234567e-300;
    extreme.matrix(1, 1) = -1.2345678901234567e300;
    extreme.matrix(2, 2) = -2.2250738585072014e-308;
    extreme.residual_g = std::numeric_limits<double>::max();
    const std::string big = format_calibration(extreme);
    EXPECT_NE(big.find("residual = 1.7976931348623157e+308\n"), std::string::npos) << big;
    // The whole text of a simple one, as users read and write it.
    SensorCalibration simple;
    simple.bias_g = Eigen::Vector3d(0.5, -0.25, 0.0);
    simple.residual_g = 0.125;
    EXPECT_EQ(format_calibration(simple),
              "# zstard sensor calibration: corrected = matrix * (raw - bias), in g\n"
              "bias = 0.5 -0.25 0\n"
              "matrix = 1 0 0 0 1 0 0 0 1\n"
              "residual = 0.125\n");
}

TEST(CalibrationTextTest, ParseAcceptsCommentsBlankLinesCrLfAndAnyOrder) {
    const SensorCalibration cal = parse_calibration_text(
        "# hand-written\r\n"
        "\n"
        "  matrix = 1 0 0  0 1 0  0 0 1   # id\r\n"
        "bias=0.01\t-0.02 0.03",
        "ok.cal");
    EXPECT_EQ(cal.bias_g, Eigen::Vector3d(0.01, -0.02, 0.03));
    EXPECT_EQ(cal.matrix, Eigen::Matrix3d::Identity());
    EXPECT_EQ(cal.residual_g, 0.0);
}

TEST(CalibrationTextTest, MalformedTextThrowsNamingTheLine) {
    const std::string good_bias = "bias = 0 0 0\n";
    const std::string good_matrix = "matrix = 1 0 0 0 1 0 0 0 1\n";
    struct Case {
        std::string text;
        std::string where;  // expected "file:line" prefix
        std::string what;   // expected part of the message
    };
    const std::vector<Case> cases = {
        {good_bias + "# c\ncolour = blue\n" + good_matrix, "bad.cal:3:", "unknown key"},
        {good_bias + "matrix = 1 0 0 0 1 0 0 0\n", "bad.cal:2:", "needs 9 numbers, got 8"},
        {good_bias + "matrix = 1 0 0 0 1 0 0 0 1 0\n", "bad.cal:2:", "got 10"},
        {"bias = 0 0 0x1\n" + good_matrix, "bad.cal:1:", "not a number"},
        {"bias = 0 0 zero\n" + good_matrix, "bad.cal:1:", "not a number"},
        {"bias = 0 nan 0\n" + good_matrix, "bad.cal:1:", "not finite"},
        {"bias = 0 inf 0\n" + good_matrix, "bad.cal:1:", "not finite"},
        {good_bias + good_matrix + good_bias, "bad.cal:3:", "duplicate"},
        {good_bias + "just some words\n" + good_matrix, "bad.cal:2:", "key = value"},
        {good_bias + "matrix = 1 0 0 0 0 0 0 0 1\n", "bad.cal:2:", "singular"},
        {good_bias + good_matrix + "residual = -1\n", "bad.cal:3:", "negative"},
        {good_bias, "bad.cal:1:", "missing 'matrix'"},
        {good_matrix, "bad.cal:1:", "missing 'bias'"},
        {"", "bad.cal:0:", "missing 'bias'"},
    };
    for (const Case& c : cases) {
        const std::string message = parse_error(c.text);
        EXPECT_EQ(message.rfind(c.where, 0), 0U) << "text:\n" << c.text << "message: " << message;
        EXPECT_NE(message.find(c.what), std::string::npos) << "text:\n"
                                                           << c.text << "message: " << message;
    }
}

}  // namespace
}  // namespace zstar::core
