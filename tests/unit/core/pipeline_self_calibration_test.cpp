// The pipeline's self-calibration: rests between strokes in many attitudes engage a refined
// calibration, used only for strokes after it (never one already begun), which measure closer to
// the truth; report mode and the thesis method never apply; persisted rests restore it at once;
// off changes nothing.
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/core/attitude.hpp"
#include "zstar/core/pipeline.hpp"

namespace zstar::core {
namespace pipeline_self_calibration_test {
namespace {

constexpr double kRate = 120.0;

/// A sensor with a 3 % scale error, cross-axis terms and a bias, read without noise.
struct Pen {
    Eigen::Vector3d bias{0.05, -0.04, 0.06};
    Eigen::Matrix3d gain = (Eigen::Matrix3d() << 1.03,
                            0.01,
                            -0.005,  //
                            0.004,
                            0.97,
                            0.008,  //
                            -0.006,
                            0.01,
                            1.02)
                               .finished();
    std::uint64_t seq = 0;

    RawSample sample(const Eigen::Matrix3d& nav_from_body,
                     const Eigen::Vector3d& accel_nav_mps2,
                     bool pressed) {
        RawSample s;
        s.seq = seq++;
        s.t_s = static_cast<double>(s.seq) / kRate;
        const Eigen::Vector3d f_body = nav_from_body.transpose() *
                                       (accel_nav_mps2 + Eigen::Vector3d(0, 0, kGravityMps2)) /
                                       kGravityMps2;
        s.accel_g = bias + gain * f_body;
        s.buttons = pressed ? 1 : 0;
        return s;
    }
};

struct Events final : EventSink {
    std::uint64_t samples = 0;
    std::vector<std::uint64_t> start_at;  ///< samples seen when each stroke started
    std::vector<std::uint64_t> end_at;    ///< ... and ended
    std::vector<StrokeResult> strokes;
    void on_event(const Event& e) override {
        if (std::holds_alternative<SampleOut>(e)) {
            ++samples;
        } else if (std::holds_alternative<StrokeStarted>(e)) {
            start_at.push_back(samples);
        } else if (const auto* end = std::get_if<StrokeEnded>(&e)) {
            end_at.push_back(samples);
            strokes.push_back(end->result);
        }
    }
};

struct Outcome {
    Events events;
    std::vector<std::uint64_t> switches;  ///< samples seen when the applied calibration changed
};

/// 20 poses with roll and pitch in +-40 degrees; at each, 1.6 s of rest, a 10 cm stroke along
/// nav x in 0.8 s with the button held, 1.6 s of rest; then the next pose.
Outcome run(Pipeline& p) {
    Outcome out;
    Pen pen;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> tilt(-0.7, 0.7);
    const int rest = static_cast<int>(1.6 * kRate);
    const int stroke = static_cast<int>(0.8 * kRate);
    SensorCalibration active = p.active_calibration(0);
    const auto push = [&](const RawSample& s) {
        p.push(s, out.events);
        const SensorCalibration& now = p.active_calibration(0);
        if (now.bias_g != active.bias_g || now.matrix != active.matrix) {
            out.switches.push_back(out.events.samples);
            active = now;
        }
    };
    for (int pose = 0; pose < 20; ++pose) {
        const Eigen::Matrix3d r = nav_from_body(Tilt{tilt(rng), tilt(rng)});
        for (int k = 0; k < rest; ++k) {
            push(pen.sample(r, Eigen::Vector3d::Zero(), false));
        }
        for (int k = 0; k < stroke; ++k) {
            const double tau = (k + 0.5) / stroke;
            const double a =
                0.1 * (60 * tau - 180 * tau * tau + 120 * tau * tau * tau) / (0.8 * 0.8);
            push(pen.sample(r, Eigen::Vector3d(a, 0, 0), true));
        }
        for (int k = 0; k < rest; ++k) {
            push(pen.sample(r, Eigen::Vector3d::Zero(), false));
        }
    }
    p.flush(out.events);
    return out;
}

PipelineConfig with_mode(SelfCalibrationMode mode) {
    PipelineConfig c;
    c.self_calibration.mode = mode;
    c.emit_path = false;
    return c;
}

double mean_error(const std::vector<StrokeResult>& strokes, std::size_t from, std::size_t to) {
    double sum = 0;
    for (std::size_t i = from; i < to; ++i) {
        sum += std::abs(strokes[i].distance_m - 0.1);
    }
    return sum / static_cast<double>(to - from);
}

TEST(PipelineSelfCalibrationTest, EngagesBetweenStrokesAndOnlyForLaterOnes) {
    Pipeline off(with_mode(SelfCalibrationMode::Off));
    Pipeline apply(with_mode(SelfCalibrationMode::Apply));
    const Outcome a = run(off);
    const Outcome b = run(apply);
    EXPECT_EQ(off.self_calibrator(0), nullptr);
    EXPECT_TRUE(a.switches.empty());
    ASSERT_FALSE(b.switches.empty());
    ASSERT_EQ(a.events.strokes.size(), 20U);
    ASSERT_EQ(b.events.strokes.size(), 20U);
    const SelfCalibrator* sc = apply.self_calibrator(0);
    ASSERT_NE(sc, nullptr);
    EXPECT_EQ(sc->report().state, SelfCalibrationState::Ready);
    EXPECT_TRUE(sc->report().engaged);
    EXPECT_EQ(apply.stats().calibration_switches, b.switches.size());
    EXPECT_GE(apply.stats().rests, 30U);

    // Never inside a stroke: every switch falls outside (start, end) of every stroke.
    for (const std::uint64_t at : b.switches) {
        for (std::size_t i = 0; i < b.events.strokes.size(); ++i) {
            EXPECT_FALSE(at > b.events.start_at[i] && at < b.events.end_at[i])
                << "switch at sample " << at << " inside stroke " << i + 1;
        }
    }
    // Never retroactive: strokes that ended before the first switch are those of `off`, bit for
    // bit; those that started after it differ and are closer to the truth.
    const std::uint64_t first = b.switches.front();
    std::size_t before = 0;
    for (std::size_t i = 0; i < 20; ++i) {
        if (b.events.end_at[i] <= first) {
            EXPECT_EQ(b.events.strokes[i].displacement_m, a.events.strokes[i].displacement_m) << i;
            ++before;
        } else {
            EXPECT_GE(b.events.start_at[i], first) << i;
            EXPECT_NE(b.events.strokes[i].displacement_m, a.events.strokes[i].displacement_m) << i;
        }
    }
    ASSERT_GE(before, 3U);
    ASSERT_LE(before, 12U);
    const double error_off = mean_error(a.events.strokes, before, 20);
    const double error_apply = mean_error(b.events.strokes, before, 20);
    EXPECT_GT(error_off, 0.001);
    EXPECT_LT(error_apply, 0.5 * error_off);
}

TEST(PipelineSelfCalibrationTest, ReportModeFitsButNeverApplies) {
    Pipeline off(with_mode(SelfCalibrationMode::Off));
    Pipeline report(with_mode(SelfCalibrationMode::Report));
    const Outcome a = run(off);
    const Outcome b = run(report);
    EXPECT_TRUE(b.switches.empty());
    ASSERT_NE(report.self_calibrator(0), nullptr);
    EXPECT_EQ(report.self_calibrator(0)->report().state, SelfCalibrationState::Ready);
    EXPECT_TRUE(report.active_calibration(0).is_identity());
    ASSERT_EQ(a.events.strokes.size(), b.events.strokes.size());
    for (std::size_t i = 0; i < a.events.strokes.size(); ++i) {
        EXPECT_EQ(a.events.strokes[i].displacement_m, b.events.strokes[i].displacement_m) << i;
    }
}

TEST(PipelineSelfCalibrationTest, PersistedRestsApplyFromTheStart) {
    Pipeline first(with_mode(SelfCalibrationMode::Apply));
    static_cast<void>(run(first));
    const auto rests = first.self_calibrator(0)->rests();
    Pipeline second(with_mode(SelfCalibrationMode::Apply));
    const std::vector<RestObservation> saved(rests.begin(), rests.end());
    second.restore_self_calibration(0, saved);
    EXPECT_FALSE(second.active_calibration(0).is_identity());
    EXPECT_TRUE(second.base_calibration(0).is_identity());
    EXPECT_EQ(second.self_calibrator(0)->rests().size(), saved.size());
    EXPECT_GT(second.self_calibration_changes(), 0U);
    // Off ignores what was persisted.
    Pipeline off(with_mode(SelfCalibrationMode::Off));
    off.restore_self_calibration(0, saved);
    EXPECT_EQ(off.self_calibrator(0), nullptr);
    EXPECT_TRUE(off.active_calibration(0).is_identity());
}

TEST(PipelineSelfCalibrationTest, TheThesisMethodKeepsItsCalibrationAndOnlyReports) {
    PipelineConfig c = with_mode(SelfCalibrationMode::Apply);
    c.method = Method::Thesis;
    PipelineConfig c_off = c;
    c_off.self_calibration.mode = SelfCalibrationMode::Off;
    Pipeline off(c_off);
    Pipeline apply(c);
    const Outcome a = run(off);
    const Outcome b = run(apply);
    EXPECT_TRUE(b.switches.empty());
    ASSERT_NE(apply.self_calibrator(0), nullptr);
    EXPECT_EQ(apply.self_calibrator(0)->report().state, SelfCalibrationState::Ready);
    ASSERT_EQ(a.events.strokes.size(), b.events.strokes.size());
    for (std::size_t i = 0; i < a.events.strokes.size(); ++i) {
        EXPECT_EQ(a.events.strokes[i].displacement_m, b.events.strokes[i].displacement_m) << i;
    }
}

}  // namespace
}  // namespace pipeline_self_calibration_test
}  // namespace zstar::core
