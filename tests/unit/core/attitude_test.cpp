// Attitude from gravity: rest identity, sign conventions (f_B = R^T (a_N + g z)), slerp.
#include "zstar/core/attitude.hpp"

#include <array>
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "zstar/core/types.hpp"

namespace zstar::core {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

/// Specific force the sensor reads for a navigation-frame acceleration a_n (m/s^2).
Eigen::Vector3d specific_force(const Tilt& tilt, const Eigen::Vector3d& a_n) {
    return nav_from_body(tilt).transpose() * (a_n + Eigen::Vector3d(0, 0, kGravityMps2));
}

TEST(AttitudeTest, RestReadingMapsToUpForRandomTilts) {
    std::mt19937_64 rng(20240611);
    std::uniform_real_distribution<double> roll(-kPi, kPi);
    std::uniform_real_distribution<double> pitch(-89.0 * kDeg, 89.0 * kDeg);
    std::uniform_real_distribution<double> scale(0.5, 2.0);
    std::uniform_real_distribution<double> near_pole(88.5 * kDeg, 89.999 * kDeg);
    for (int i = 0; i < 1000; ++i) {
        Tilt truth;
        truth.roll_rad = roll(rng);
        // Every fourth pose is near the pole (pen upright), alternating up and down.
        truth.pitch_rad = (i % 4 == 0) ? ((i % 8 == 0) ? 1.0 : -1.0) * near_pole(rng) : pitch(rng);
        const double s = scale(rng);
        const Eigen::Vector3d f = s * specific_force(truth, Eigen::Vector3d::Zero());

        const Tilt est = tilt_from_gravity(f);
        const Eigen::Matrix3d r = nav_from_body(est);
        const Eigen::Vector3d residual = r * f - f.norm() * Eigen::Vector3d::UnitZ();
        ASSERT_LT(residual.norm(), 1e-9) << "i=" << i;
        ASSERT_NEAR(est.pitch_rad, truth.pitch_rad, 1e-9) << "i=" << i;
        if (std::abs(truth.pitch_rad) < 89.0 * kDeg) {
            ASSERT_NEAR(std::remainder(est.roll_rad - truth.roll_rad, 2.0 * kPi), 0.0, 1e-8)
                << "i=" << i;
        }
    }
}

TEST(AttitudeTest, RotationIsProper) {
    const Eigen::Matrix3d r = nav_from_body(Tilt{0.7, -0.4});
    EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-15);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-15);
    // Ry(pitch) Rx(roll), composed from Eigen's own axis-angle rotations.
    const Eigen::Matrix3d expected = (Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()))
                                         .toRotationMatrix();
    EXPECT_LT((r - expected).norm(), 1e-15);
}

TEST(AttitudeTest, LevelAndAxisUpPoses) {
    // Level: z up reads +1 g.
    Tilt t = tilt_from_gravity(Eigen::Vector3d(0, 0, 1));
    EXPECT_DOUBLE_EQ(t.roll_rad, 0.0);
    EXPECT_DOUBLE_EQ(t.pitch_rad, 0.0);

    // Pen upside down (z down): roll pi, the rotation still maps the reading to up.
    t = tilt_from_gravity(Eigen::Vector3d(0, 0, -1));
    EXPECT_NEAR(std::abs(t.roll_rad), kPi, 1e-15);
    EXPECT_LT((nav_from_body(t) * Eigen::Vector3d(0, 0, -1) - Eigen::Vector3d::UnitZ()).norm(),
              1e-15);

    // Each body axis pointing up: that axis maps to navigation z.
    for (int axis = 0; axis < 3; ++axis) {
        for (const double sign : {1.0, -1.0}) {
            const Eigen::Vector3d f = sign * Eigen::Vector3d::Unit(axis);
            const Eigen::Matrix3d r = nav_from_body(tilt_from_gravity(f));
            EXPECT_LT((r * f - Eigen::Vector3d::UnitZ()).norm(), 1e-15)
                << "axis " << axis << " sign " << sign;
        }
    }
    // x up (nose up, pen upright) is pitch -90 degrees, x down +90 degrees.
    EXPECT_NEAR(tilt_from_gravity(Eigen::Vector3d(1, 0, 0)).pitch_rad, -kPi / 2, 1e-15);
    EXPECT_NEAR(tilt_from_gravity(Eigen::Vector3d(-1, 0, 0)).pitch_rad, kPi / 2, 1e-15);
}

TEST(AttitudeTest, SignConventionsFollowSpecificForceModel) {
    // Positive pitch turns the body x axis (the pen's nose) down: R x has a negative z part, and
    // the up direction then shows on -x in the body frame.
    const Tilt pitched{0.0, 10.0 * kDeg};
    EXPECT_LT((nav_from_body(pitched) * Eigen::Vector3d::UnitX()).z(), 0.0);
    const Eigen::Vector3d f_pitch = specific_force(pitched, Eigen::Vector3d::Zero());
    EXPECT_LT(f_pitch.x(), 0.0);
    EXPECT_NEAR(tilt_from_gravity(f_pitch).pitch_rad, 10.0 * kDeg, 1e-15);

    // Positive roll turns the body y axis up: R y has a positive z part; gravity shows on +y.
    const Tilt rolled{10.0 * kDeg, 0.0};
    EXPECT_GT((nav_from_body(rolled) * Eigen::Vector3d::UnitY()).z(), 0.0);
    const Eigen::Vector3d f_roll = specific_force(rolled, Eigen::Vector3d::Zero());
    EXPECT_GT(f_roll.y(), 0.0);
    EXPECT_NEAR(tilt_from_gravity(f_roll).roll_rad, 10.0 * kDeg, 1e-15);

    // Level, accelerating along +x: the reading is +x, and R f - g z gives the acceleration back.
    const Eigen::Vector3d a_n(1.5, -0.5, 0.25);
    const Eigen::Vector3d f_level = specific_force(Tilt{}, a_n);
    EXPECT_GT(f_level.x(), 0.0);
    EXPECT_NEAR(f_level.z(), kGravityMps2 + 0.25, 1e-12);

    // Tilted and accelerating: the navigation-frame acceleration is recovered.
    const Tilt tilt{25.0 * kDeg, -35.0 * kDeg};
    const Eigen::Vector3d f = specific_force(tilt, a_n);
    const Eigen::Vector3d back = nav_from_body(tilt) * f - Eigen::Vector3d(0, 0, kGravityMps2);
    EXPECT_LT((back - a_n).norm(), 1e-12);
}

TEST(AttitudeTest, SlerpEndpointsAndMidpoint) {
    const Eigen::Vector3d g1(0, 0, 2.0);
    const Eigen::Vector3d g2(0, 3.0, 0);
    EXPECT_LT((slerp_direction(g1, g2, 0.0) - Eigen::Vector3d::UnitZ()).norm(), 1e-15);
    EXPECT_LT((slerp_direction(g1, g2, 1.0) - Eigen::Vector3d::UnitY()).norm(), 1e-15);
    const Eigen::Vector3d mid = slerp_direction(g1, g2, 0.5);
    EXPECT_LT((mid - Eigen::Vector3d(0, 1, 1).normalized()).norm(), 1e-15);
    // Constant angular rate: at u = 0.25 the angle from g1 is a quarter of 90 degrees.
    const Eigen::Vector3d q = slerp_direction(g1, g2, 0.25);
    EXPECT_NEAR(std::acos(q.z()), 22.5 * kDeg, 1e-12);
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
}

TEST(AttitudeTest, SlerpMatchesTiltInterpolationForSmallChanges) {
    // For small changes the sphere path and the thesis's linear Euler path agree to second order.
    const Tilt t1{5.0 * kDeg, -3.0 * kDeg};
    const Tilt t2{6.0 * kDeg, -2.0 * kDeg};
    const Eigen::Vector3d g1 = specific_force(t1, Eigen::Vector3d::Zero());
    const Eigen::Vector3d g2 = specific_force(t2, Eigen::Vector3d::Zero());
    const Tilt mid{5.5 * kDeg, -2.5 * kDeg};
    const Eigen::Vector3d expected = specific_force(mid, Eigen::Vector3d::Zero()).normalized();
    EXPECT_LT((slerp_direction(g1, g2, 0.5) - expected).norm(), 1e-5);
}

TEST(AttitudeTest, SlerpIsTheTextbookFormulaToRoundingAtSmallAndLargeAngles) {
    // at() evaluates small sines by a series (the stroke solver calls it twice per sample and
    // pass): it must agree with sin((1-u)w) a + sin(u w) b over sin(w), normalised, at angles
    // on both sides of the series' range.
    for (const double deg : {0.01, 0.5, 3.0, 20.0, 28.6, 29.0, 60.0, 170.0}) {
        const double w = deg * std::numbers::pi / 180.0;
        const Eigen::Vector3d a{0, 0, 1};
        const Eigen::Vector3d b{std::sin(w), 0, std::cos(w)};
        const SphericalInterpolator interp(a, b);
        for (const double u : {0.0, 0.1, 0.37, 0.5, 0.9, 1.0, -0.2, 1.3}) {
            const Eigen::Vector3d expected =
                ((std::sin((1 - u) * w) * a + std::sin(u * w) * b) / std::sin(w)).normalized();
            EXPECT_LT((interp.at(u) - expected).norm(), 1e-15) << deg << " deg, u " << u;
        }
    }
}

TEST(AttitudeTest, UnnormalisedDirectionGivesTheSameRotation) {
    // The integration pass feeds nav_from_gravity with direction_at(u), which leaves out the
    // normalisation: in every mode of the interpolator it must point where at(u) points.
    const Eigen::Vector3d a(0.1, -0.2, 0.97);
    const double w = 0.3;
    const std::array<Eigen::Vector3d, 6> partners = {
        Eigen::Vector3d(0.1 + 0.05, -0.2, 0.95),       // slerp, a few degrees
        Eigen::Vector3d(std::sin(w), 0, std::cos(w)),  // slerp, 17 degrees off +z
        -a,                                            // antiparallel
        2.0 * a,                                       // parallel
        Eigen::Vector3d(0, 0, -1),                     // slerp, large angle
        Eigen::Vector3d::Zero(),                       // one valid direction: fixed
    };
    for (std::size_t i = 0; i < partners.size(); ++i) {
        const SphericalInterpolator interp(a, partners[i]);
        for (const double u : {0.0, 0.01, 0.3, 0.5, 0.8, 1.0}) {
            const Eigen::Vector3d d = interp.direction_at(u);
            ASSERT_TRUE(d.allFinite() && d.norm() > 0.0) << "partner " << i << " u " << u;
            EXPECT_LT((d.normalized() - interp.at(u)).norm(), 1e-15) << i << " u " << u;
            EXPECT_LT((nav_from_gravity(d) - nav_from_gravity(interp.at(u))).cwiseAbs().maxCoeff(),
                      1e-14)
                << "partner " << i << " u " << u;
        }
    }
}

TEST(AttitudeTest, SlerpParallelAndAntiparallelNeverNaN) {
    const Eigen::Vector3d a(0.1, -0.2, 0.97);
    const std::array<Eigen::Vector3d, 6> partners = {
        a,                                  // identical
        3.0 * a,                            // parallel, other length
        a + Eigen::Vector3d(1e-12, 0, 0),   // nearly parallel
        -a,                                 // antiparallel
        -a + Eigen::Vector3d(0, 1e-12, 0),  // nearly antiparallel
        -a + Eigen::Vector3d(0, 1e-7, 0),   // antiparallel-ish, but resolvable
    };
    for (std::size_t i = 0; i < partners.size(); ++i) {
        for (const double u : {0.0, 1e-9, 0.25, 0.5, 0.75, 1.0}) {
            const Eigen::Vector3d v = slerp_direction(a, partners[i], u);
            ASSERT_TRUE(v.allFinite()) << "partner " << i << " u " << u;
            ASSERT_NEAR(v.norm(), 1.0, 1e-12) << "partner " << i << " u " << u;
        }
        EXPECT_LT((slerp_direction(a, partners[i], 0.0) - a.normalized()).norm(), 1e-9) << i;
        EXPECT_LT((slerp_direction(a, partners[i], 1.0) - partners[i].normalized()).norm(), 1e-6)
            << i;
    }
    // Antiparallel midpoint: perpendicular to both.
    const Eigen::Vector3d m = slerp_direction(a, -a, 0.5);
    EXPECT_NEAR(m.dot(a.normalized()), 0.0, 1e-12);
    // Degenerate inputs.
    EXPECT_TRUE(slerp_direction(Eigen::Vector3d::Zero(), a, 0.5).allFinite());
    EXPECT_TRUE(slerp_direction(a, Eigen::Vector3d::Zero(), 0.5).allFinite());
    EXPECT_TRUE(slerp_direction(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.5).allFinite());
}

}  // namespace
}  // namespace zstar::core

namespace zstar::core {
namespace {

TEST(AttitudeTest, NavFromGravityEqualsTheTiltRoute) {
    std::uint64_t x = 88172645463325252ULL;
    auto uniform = [&x] {
        x ^= x << 13U;
        x ^= x >> 7U;
        x ^= x << 17U;
        return static_cast<double>(x >> 11U) * 0x1.0p-53 * 2.0 - 1.0;
    };
    for (int i = 0; i < 2000; ++i) {
        const Eigen::Vector3d up(uniform(), uniform(), uniform());
        const Eigen::Matrix3d a = nav_from_gravity(up);
        const Eigen::Matrix3d b = nav_from_body(tilt_from_gravity(up));
        EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-12) << up.transpose();
        EXPECT_LT((a * up - up.norm() * Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    }
    EXPECT_TRUE(nav_from_gravity(Eigen::Vector3d::Zero()).isIdentity());
    EXPECT_TRUE((nav_from_gravity(Eigen::Vector3d(1, 0, 0)) * Eigen::Vector3d(1, 0, 0))
                    .isApprox(Eigen::Vector3d::UnitZ()));
}

}  // namespace
}  // namespace zstar::core
