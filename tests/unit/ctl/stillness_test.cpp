// Stillness detection and pose averaging on synthetic reading streams.
#include "stillness.hpp"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace zstar::ctl {
namespace {

constexpr std::size_t kWindow = 120;  // 1 s at 120 Hz
constexpr double kThreshold = 0.02;   // g

Eigen::Vector3d noisy(const Eigen::Vector3d& mean, double sigma, std::mt19937& rng) {
    std::normal_distribution<double> n(0.0, sigma);
    return mean + Eigen::Vector3d(n(rng), n(rng), n(rng));
}

TEST(StillnessDetectorTest, NeedsAFullWindowBeforeReportingStill) {
    StillnessDetector d(kWindow, kThreshold);
    for (std::size_t i = 0; i + 1 < kWindow; ++i) {
        EXPECT_FALSE(d.push({0, 0, 1}));
    }
    EXPECT_FALSE(d.full());
    EXPECT_TRUE(d.push({0, 0, 1}));
    EXPECT_TRUE(d.full());
    EXPECT_DOUBLE_EQ(d.max_stddev_g(), 0.0);
}

TEST(StillnessDetectorTest, SensorNoiseIsStillAndTremorIsNot) {
    std::mt19937 rng(1);
    StillnessDetector d(kWindow, kThreshold);
    for (std::size_t i = 0; i < 3 * kWindow; ++i) {
        d.push(noisy({0.01, -0.02, 0.99}, 0.003, rng));  // ~ one LSB of dither
    }
    EXPECT_TRUE(d.is_still());
    EXPECT_NEAR(d.max_stddev_g(), 0.003, 0.001);
    // A 3 Hz, 0.05 g tremor on x: std-dev 0.035 g.
    for (std::size_t i = 0; i < kWindow; ++i) {
        const double t = static_cast<double>(i) / 120.0;
        d.push(Eigen::Vector3d(0.01 + 0.05 * std::sin(2 * M_PI * 3 * t), -0.02, 0.99));
    }
    EXPECT_FALSE(d.is_still());
    EXPECT_GT(d.max_stddev_g(), kThreshold);
}

TEST(StillnessDetectorTest, OneBumpBlocksStillnessForAWindowLength) {
    StillnessDetector d(kWindow, kThreshold);
    for (std::size_t i = 0; i < kWindow; ++i) {
        d.push({0, 0, 1});
    }
    ASSERT_TRUE(d.is_still());
    d.push({0.5, 0, 1});  // a knock on the table
    std::size_t not_still = 1;
    while (!d.push({0, 0, 1})) {
        ++not_still;
    }
    EXPECT_EQ(not_still, kWindow);
}

TEST(PoseAveragerTest, AveragesOnlyStillReadingsAfterSettling) {
    std::mt19937 rng(2);
    const Eigen::Vector3d pose(0.02, 1.01, -0.03);
    PoseAverager a(kWindow, kThreshold, 240);
    // Being put down: large motion first.
    for (int i = 0; i < 60; ++i) {
        EXPECT_EQ(a.push(noisy({0.3, 0.7, 0.2}, 0.2, rng)), PoseAverager::State::Settling);
    }
    PoseAverager::State s = PoseAverager::State::Settling;
    std::size_t pushed = 0;
    std::size_t averaging = 0;
    while (s != PoseAverager::State::Done) {
        s = a.push(noisy(pose, 0.002, rng));
        ++pushed;
        averaging += s == PoseAverager::State::Averaging ? 1U : 0U;
        ASSERT_NE(s, PoseAverager::State::Moved);
        ASSERT_LT(pushed, 1000U);
    }
    // 120 to flush the motion out of the window, then 240 averaged (the last one is Done).
    EXPECT_EQ(pushed, kWindow + 240U - 1U);
    EXPECT_EQ(averaging, 239U);
    EXPECT_DOUBLE_EQ(a.progress(), 1.0);
    EXPECT_NEAR((a.mean() - pose).norm(), 0.0, 0.0005);
    EXPECT_NEAR(a.noise_g(), 0.002, 0.0005);
    EXPECT_EQ(a.push(pose), PoseAverager::State::Done);  // stays done
}

TEST(PoseAveragerTest, MotionDuringAveragingRestartsIt) {
    PoseAverager a(kWindow, kThreshold, 240);
    for (std::size_t i = 0; i + 1 < kWindow + 100; ++i) {  // the window fills on the 120th
        a.push({0, 0, 1});
    }
    EXPECT_NEAR(a.progress(), 100.0 / 240.0, 1e-12);
    EXPECT_EQ(a.push({0, 0.4, 0.9}), PoseAverager::State::Moved);
    EXPECT_DOUBLE_EQ(a.progress(), 0.0);
    EXPECT_EQ(a.push({0, 0, 1}), PoseAverager::State::Settling);  // reported once
    // The average that completes holds none of the moved reading.
    PoseAverager::State s = PoseAverager::State::Settling;
    while (s != PoseAverager::State::Done) {
        s = a.push({0, 0, 1});
    }
    EXPECT_EQ(a.mean(), Eigen::Vector3d(0, 0, 1));
}

}  // namespace
}  // namespace zstar::ctl
