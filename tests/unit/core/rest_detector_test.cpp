// RestDetector: still blocks make a rest (its first and last block left out), motion, a held
// button, a step to another attitude or an interruption end it, short rests give nothing.
#include "zstar/core/rest_detector.hpp"

#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::core {
namespace rest_detector_test {
namespace {

constexpr double kRate = 120.0;

struct Feed {
    RestDetector detector{SelfCalibrationConfig{}, kRate};
    std::vector<RestObservation> rests;

    /// `seconds` of readings `value` plus a +-`wobble_g` square wave; `usable` as given.
    void run(const Eigen::Vector3d& value, double seconds, double wobble_g, bool usable = true) {
        const int n = static_cast<int>(std::lround(seconds * kRate));
        for (int k = 0; k < n; ++k) {
            const double w = (k % 2 == 0 ? 1.0 : -1.0) * wobble_g;
            if (auto r = detector.push(value + Eigen::Vector3d(w, 0, 0), usable)) {
                rests.push_back(*r);
            }
        }
    }
};

TEST(RestDetectorTest, AStillStretchIsOneRestWithoutItsEdgeBlocks) {
    Feed f;
    const Eigen::Vector3d g(0.1, -0.2, 0.97);
    f.run(g, 2.0, 0.01);  // 8 blocks of 30 samples
    f.run(g, 0.5, 0.2);   // moving
    ASSERT_EQ(f.rests.size(), 1U);
    EXPECT_EQ(f.rests[0].samples, 6U * 30U);  // the first and the last block left out
    EXPECT_LT((f.rests[0].mean_g - g).norm(), 1e-12);
    EXPECT_NEAR(f.rests[0].rms_dev_g, 0.01, 1e-9);
}

TEST(RestDetectorTest, TooShortARestGivesNothing) {
    Feed f;
    f.run(Eigen::Vector3d(0, 0, 1), 0.75, 0.0);  // 3 blocks: 1 left after the edges, < 0.5 s
    f.run(Eigen::Vector3d(0, 0, 1), 0.5, 0.3);
    EXPECT_TRUE(f.rests.empty());
}

TEST(RestDetectorTest, AHeldButtonOrAGapEndsARest) {
    Feed f;
    f.run(Eigen::Vector3d(0, 0, 1), 1.5, 0.0);
    f.run(Eigen::Vector3d(0, 0, 1), 0.1, 0.0, false);  // button held: not a rest sample
    ASSERT_EQ(f.rests.size(), 1U);
    EXPECT_EQ(f.rests[0].samples, 4U * 30U);
    f.run(Eigen::Vector3d(0, 0, 1), 1.5, 0.0);
    const auto r = f.detector.interrupt();
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->samples, 4U * 30U);
    EXPECT_FALSE(f.detector.interrupt().has_value());
}

TEST(RestDetectorTest, AStepToAnotherAttitudeStartsAnotherRest) {
    Feed f;
    f.run(Eigen::Vector3d(0, 0, 1), 1.5, 0.0);
    f.run(Eigen::Vector3d(0.05, 0, 1), 1.5, 0.0);  // still again, 3 counts over
    static_cast<void>(f.detector.interrupt());
    ASSERT_EQ(f.rests.size(), 1U);
    EXPECT_EQ(f.rests[0].mean_g, Eigen::Vector3d(0, 0, 1));
}

TEST(RestDetectorTest, RefusesABadConfiguration) {
    SelfCalibrationConfig c;
    c.block_s = 0;
    EXPECT_THROW(RestDetector(c, kRate), std::invalid_argument);
    EXPECT_THROW(RestDetector(SelfCalibrationConfig{}, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace rest_detector_test
}  // namespace zstar::core
