// The daemon's adapters: driver -> core samples, core events -> protocol messages.
#include "adapters.hpp"

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::daemon {
namespace {

TEST(AdaptersTest, DriverSampleBecomesACoreSample) {
    driver::Sample s;
    s.sensor = 3;
    s.seq = 42;
    s.device_time = std::chrono::nanoseconds(1'500'000'000);
    s.accel_g = {0.5, -0.25, 1.0};
    s.counts = {32, -16, 63};
    s.buttons = 5;
    const core::RawSample r = to_core(s);
    EXPECT_EQ(r.sensor, 3);
    EXPECT_EQ(r.seq, 42U);
    EXPECT_DOUBLE_EQ(r.t_s, 1.5);
    EXPECT_DOUBLE_EQ(r.accel_g.y(), -0.25);
    EXPECT_EQ(r.counts[2], 63);
    EXPECT_EQ(r.buttons, 5);
    driver::Gap g;
    g.sensor = 1;
    g.first_lost_seq = 8;
    g.lost_samples = 12;
    const core::GapEvent ge = to_core(g);
    EXPECT_EQ(ge.first_lost_seq, 8U);
    EXPECT_EQ(ge.lost_samples, 12U);
}

TEST(AdaptersTest, StrokeBecomesAStrokeMessageWithNamedReasons) {
    core::StrokeEnded e;
    e.result.sensor = 2;
    e.result.stroke = 7;
    e.result.t_start = 1;
    e.result.t_end = 2;
    e.result.displacement_m = Eigen::Vector3d(0.03, 0.04, 0);
    e.result.distance_m = 0.05;
    e.result.confidence = 0.5;
    e.result.reasons = core::ConfidenceReason::LowSignal | core::ConfidenceReason::LostFrames;
    e.result.path = {core::PathPoint{1.0, Eigen::Vector3d::Zero()},
                     core::PathPoint{2.0, Eigen::Vector3d(0.03, 0.04, 0)}};
    const proto::Stroke s = to_proto(e);
    EXPECT_EQ(s.sensor, 2U);
    EXPECT_EQ(s.stroke, 7U);
    EXPECT_DOUBLE_EQ(s.displacement[1], 0.04);
    EXPECT_EQ(s.reasons, (std::vector<std::string>{"low_signal", "lost_frames"}));
    ASSERT_TRUE(s.path.has_value());
    ASSERT_EQ(s.path->size(), 2U);
    EXPECT_DOUBLE_EQ((*s.path)[1].t, 2.0);
    EXPECT_DOUBLE_EQ((*s.path)[1].p[0], 0.03);
    EXPECT_FALSE(s.time.has_value());  // the daemon stamps it when it publishes
}

// Each event goes through the adapter of its own type: to_message gives the class that the
// typed adapter gives, with the same content.
TEST(AdaptersTest, EveryEventBecomesTheMessageOfItsType) {
    core::SampleOut sample;
    sample.sensor = 3;
    sample.t_s = 1.5;
    sample.accel_body_mps2 = Eigen::Vector3d(0.1, 0.2, 9.8);
    sample.buttons = 1;
    sample.interpolated = true;
    EXPECT_EQ(std::get<proto::Sample>(to_message(sample)),
              (proto::Sample{3, 1.5, {0.1, 0.2, 9.8}, 1, true}));
    core::PositionUpdate position;
    position.sensor = 1;
    position.stroke = 4;
    position.t_s = 2.0;
    position.position_m = Eigen::Vector3d(0.01, 0.02, 0);
    const auto p = std::get<proto::Position>(to_message(position));
    EXPECT_EQ(p, (proto::Position{1, 4, 2.0, {0.01, 0.02, 0}, true}));
    EXPECT_EQ(std::get<proto::StrokeStart>(to_message(core::StrokeStarted{2, 9, 3.0})),
              (proto::StrokeStart{2, 9, 3.0}));
    EXPECT_TRUE(std::holds_alternative<proto::Gap>(to_message(core::GapFilled{})));
    EXPECT_TRUE(std::holds_alternative<proto::Stroke>(to_message(core::StrokeEnded{})));
}

TEST(AdaptersTest, EveryReasonHasItsOwnWireName) {
    core::ReasonSet all;
    std::set<std::string> unique;
    for (const auto& r : core::kConfidenceReasons) {
        all |= r.reason;
        EXPECT_EQ(reason_names(r.reason), std::vector<std::string>{std::string(r.name)});
        EXPECT_TRUE(unique.insert(std::string(r.name)).second) << r.name;
    }
    EXPECT_EQ(reason_names(all).size(), core::kConfidenceReasons.size());
    EXPECT_EQ(reason_names(core::ConfidenceReason::TooShort | core::ConfidenceReason::LowSignal),
              (std::vector<std::string>{"low_signal", "too_short"}));
    EXPECT_TRUE(reason_names({}).empty());
}

TEST(AdaptersTest, SelfCalibrationInSiUnitsAndAppliedOnlyWhenUsed) {
    core::PipelineConfig off;
    off.self_calibration.mode = core::SelfCalibrationMode::Off;
    EXPECT_FALSE(to_proto_self_calibration(core::Pipeline(off)).has_value());
    // Rests of a sensor with a 60 mg x bias and a 4 % z scale error, roll and pitch +-40 deg.
    std::vector<core::RestObservation> rests;
    for (int i = 0; i < 25; ++i) {
        const double r = 0.7 * std::sin(1.3 * i);
        const double p = 0.7 * std::cos(2.1 * i);
        const Eigen::Vector3d g(-std::sin(p), std::sin(r) * std::cos(p), std::cos(r) * std::cos(p));
        rests.push_back({Eigen::Vector3d(0.06 + g.x(), g.y(), 1.04 * g.z()), 0.005, 90});
    }
    for (const auto mode : {core::SelfCalibrationMode::Report, core::SelfCalibrationMode::Apply}) {
        core::PipelineConfig c;
        c.self_calibration.mode = mode;
        core::Pipeline pipeline(c);
        pipeline.restore_self_calibration(3, rests);
        const auto sc = to_proto_self_calibration(pipeline);
        ASSERT_TRUE(sc.has_value());
        EXPECT_EQ(sc->mode, mode == core::SelfCalibrationMode::Apply ? "apply" : "report");
        ASSERT_EQ(sc->sensors.size(), 1U);
        const proto::SensorSelfCalibration& s = sc->sensors[0];
        EXPECT_EQ(s.sensor, 3U);
        EXPECT_EQ(s.state, "ready");
        EXPECT_EQ(s.applied, mode == core::SelfCalibrationMode::Apply);
        EXPECT_EQ(s.rests, 25U);
        EXPECT_EQ(s.rests_needed, 12U);
        EXPECT_NEAR(s.spread_needed, 30.0 * 3.14159265358979 / 180.0, 1e-9);
        EXPECT_NEAR(s.bias[0], 0.06 * core::kGravityMps2, 0.015 * core::kGravityMps2);
        EXPECT_LT(s.scale[2], -0.01);  // the fit shrinks the z axis
        EXPECT_GT(s.residual_before, s.residual_after);
    }
}

}  // namespace
}  // namespace zstar::daemon
