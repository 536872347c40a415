// Pipeline mechanics: calibration, segmentation and debounce, finalisation timing, gap filling,
// live positions, limits, and no allocation per sample.
#include "zstar/core/pipeline.hpp"

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include <gtest/gtest.h>

#include "zstar/core/attitude.hpp"

// Counts heap allocations made by this test binary (checked around the per-sample path).
namespace {
std::atomic<std::uint64_t> g_allocations{0};
}
void* operator new(std::size_t n) {
    ++g_allocations;
    if (void* p = std::malloc(n == 0 ? 1 : n)) {
        return p;
    }
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}

namespace zstar::core {
namespace {

constexpr double kRate = 120.0;

/// Records events (allocates: not for the allocation test).
struct Recorder final : EventSink {
    std::vector<SampleOut> samples;
    std::vector<StrokeStarted> starts;
    std::vector<PositionUpdate> positions;
    std::vector<StrokeResult> strokes;
    std::vector<GapFilled> gaps;
    std::vector<std::uint64_t> stroke_at_sample;  ///< samples seen when each stroke ended
    void on_event(const Event& e) override {
        if (const auto* s = std::get_if<SampleOut>(&e)) {
            samples.push_back(*s);
        } else if (const auto* st = std::get_if<StrokeStarted>(&e)) {
            starts.push_back(*st);
        } else if (const auto* p = std::get_if<PositionUpdate>(&e)) {
            positions.push_back(*p);
        } else if (const auto* g = std::get_if<GapFilled>(&e)) {
            gaps.push_back(*g);
        } else {
            strokes.push_back(std::get<StrokeEnded>(e).result);
            stroke_at_sample.push_back(samples.size());
        }
    }
};

struct CountingSink final : EventSink {
    std::uint64_t events = 0;
    std::uint64_t strokes = 0;
    void on_event(const Event& e) override {
        ++events;
        strokes += std::holds_alternative<StrokeEnded>(e) ? 1U : 0U;
    }
};

/// A stream builder: the pen at a fixed tilt, optionally moving along a minimum-jerk stroke.
class Stream {
public:
    explicit Stream(Tilt tilt = {})
        : r_(nav_from_body(tilt)) {}

    RawSample next(bool pressed, const Eigen::Vector3d& accel_nav_mps2 = Eigen::Vector3d::Zero()) {
        RawSample s;
        s.seq = seq_++;
        s.t_s = static_cast<double>(s.seq) / kRate;
        const Eigen::Vector3d f_nav = accel_nav_mps2 + Eigen::Vector3d(0, 0, kGravityMps2);
        s.accel_g = r_.transpose() * f_nav / kGravityMps2;
        s.buttons = pressed ? 1 : 0;
        return s;
    }
    void skip(std::uint64_t n) { seq_ += n; }

private:
    Eigen::Matrix3d r_;
    std::uint64_t seq_ = 0;
};

Eigen::Vector3d min_jerk_accel(double t, double duration, const Eigen::Vector3d& d) {
    if (t < 0 || t > duration) {
        return Eigen::Vector3d::Zero();
    }
    const double tau = t / duration;
    return d * (60 * tau - 180 * tau * tau + 120 * tau * tau * tau) / (duration * duration);
}

PipelineConfig config(Method method = Method::Default) {
    PipelineConfig c;
    c.method = method;
    return c;
}

void push_n(Pipeline& p, Stream& s, EventSink& sink, int n, bool pressed) {
    for (int i = 0; i < n; ++i) {
        p.push(s.next(pressed), sink);
    }
}

TEST(PipelineTest, AppliesTheCalibrationToEverySample) {
    PipelineConfig c = config();
    c.calibration.bias_g = Eigen::Vector3d(0.1, 0, 0);
    c.calibration.matrix = Eigen::Matrix3d::Identity() * 2.0;
    Pipeline p(c);
    Recorder rec;
    Stream s;
    p.push(s.next(false), rec);
    ASSERT_EQ(rec.samples.size(), 1U);
    EXPECT_NEAR(rec.samples[0].accel_body_mps2.x(), -0.2 * kGravityMps2, 1e-12);
    EXPECT_NEAR(rec.samples[0].accel_body_mps2.z(), 2.0 * kGravityMps2, 1e-12);
}

TEST(PipelineTest, StrokeStartsAtThePressAndEndsAfterThePostRest) {
    PipelineConfig c = config();
    Pipeline p(c);
    Recorder rec;
    Stream s(Tilt{0.2, -0.1});
    push_n(p, s, rec, 120, false);
    push_n(p, s, rec, 60, true);
    ASSERT_EQ(rec.starts.size(), 1U);
    EXPECT_EQ(rec.starts[0].stroke, 1U);
    EXPECT_NEAR(rec.starts[0].t_s, 120 / kRate, 1e-12);
    const int post = static_cast<int>(std::lround(c.post_rest_s * kRate));
    push_n(p, s, rec, post - 1, false);
    EXPECT_TRUE(rec.strokes.empty());
    push_n(p, s, rec, 1, false);
    ASSERT_EQ(rec.strokes.size(), 1U);
    const StrokeResult& r = rec.strokes[0];
    EXPECT_EQ(r.stroke, 1U);
    EXPECT_NEAR(r.press_t, 120 / kRate, 1e-12);
    EXPECT_NEAR(r.release_t, 180 / kRate, 1e-12);
    EXPECT_LT(r.displacement_m.norm(), 1e-6);  // a still pen has not moved
    EXPECT_FALSE(std::isnan(r.confidence));
}

TEST(PipelineTest, DebounceIgnoresAOneSampleGlitchAndPlacesTheEdgeAtItsStart) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 100, false);
    push_n(p, s, rec, 1, true);  // bounce
    push_n(p, s, rec, 50, false);
    EXPECT_TRUE(rec.starts.empty());
    push_n(p, s, rec, 30, true);
    ASSERT_EQ(rec.starts.size(), 1U);
    EXPECT_NEAR(rec.starts[0].t_s, 151 / kRate, 1e-12);
}

TEST(PipelineTest, FillsLostSamplesByInterpolation) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 10, false);
    s.skip(8);
    RawSample after = s.next(false);
    after.accel_g = Eigen::Vector3d(0.9, 0, 0);
    p.push(after, rec);
    ASSERT_EQ(rec.gaps.size(), 1U);
    EXPECT_EQ(rec.gaps[0].first_seq, 10U);
    EXPECT_EQ(rec.gaps[0].samples, 8U);
    ASSERT_EQ(rec.samples.size(), 19U);
    for (int k = 1; k <= 8; ++k) {
        const SampleOut& f = rec.samples[static_cast<std::size_t>(9 + k)];
        EXPECT_TRUE(f.interpolated);
        EXPECT_EQ(f.seq, static_cast<std::uint64_t>(9 + k));
        EXPECT_NEAR(f.accel_body_mps2.x(), 0.9 * kGravityMps2 * k / 9.0, 1e-9);
        EXPECT_NEAR(f.t_s, (9 + k) / kRate, 1e-12);
    }
    EXPECT_FALSE(rec.samples.back().interpolated);
    EXPECT_EQ(p.stats().interpolated_samples, 8U);
}

TEST(PipelineTest, ALongGapRestartsTheSensorAndFinishesItsStroke) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 200, false);
    push_n(p, s, rec, 40, true);
    s.skip(5000);
    push_n(p, s, rec, 10, false);
    EXPECT_EQ(p.stats().gaps_too_long, 1U);
    ASSERT_EQ(rec.strokes.size(), 1U);
    EXPECT_TRUE(rec.strokes[0].reasons.has(ConfidenceReason::ShortPostRest));
}

TEST(PipelineTest, ALongGapIsReportedWithItsSizeThoughNotFilled) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 200, false);
    s.skip(360);  // 3 s: more than can be filled in
    push_n(p, s, rec, 10, false);
    EXPECT_EQ(p.stats().gaps_too_long, 1U);
    ASSERT_EQ(rec.gaps.size(), 1U) << "a loss too long to fill must still be reported";
    EXPECT_EQ(rec.gaps[0].sensor, 0);
    EXPECT_EQ(rec.gaps[0].first_seq, 200U);
    EXPECT_EQ(rec.gaps[0].samples, 360U);
    EXPECT_FALSE(rec.gaps[0].filled);
    EXPECT_EQ(p.stats().interpolated_samples, 0U);
    ASSERT_EQ(rec.samples.size(), 210U);  // nothing filled in: the samples go on after the hole
    EXPECT_EQ(rec.samples[200].seq, 560U);
    EXPECT_FALSE(rec.samples[200].interpolated);
}

TEST(PipelineTest, AShortGapIsReportedAsFilled) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 20, false);
    s.skip(240);  // 2 s: the longest gap that is filled in
    push_n(p, s, rec, 1, false);
    ASSERT_EQ(rec.gaps.size(), 1U);
    EXPECT_EQ(rec.gaps[0].samples, 240U);
    EXPECT_TRUE(rec.gaps[0].filled);
    EXPECT_EQ(p.stats().gaps_too_long, 0U);
}

TEST(PipelineTest, StrokeNumbersStayUniqueAcrossLongGapsAndSensorResets) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    auto stroke = [&] {
        push_n(p, s, rec, 200, false);
        push_n(p, s, rec, 40, true);
        push_n(p, s, rec, 200, false);
    };
    stroke();
    s.skip(5000);  // a long dropout restarts the sensor's segmentation
    stroke();
    p.reset_sensor(0);  // a reconnect (new epoch): device time and seq start again
    s = Stream{};
    stroke();
    ASSERT_EQ(rec.strokes.size(), 3U);
    ASSERT_EQ(rec.starts.size(), 3U);
    for (std::uint32_t i = 0; i < 3; ++i) {
        EXPECT_EQ(rec.starts[i].stroke, i + 1);
        EXPECT_EQ(rec.strokes[i].stroke, i + 1);
    }
}

TEST(PipelineTest, DropsSamplesThatDoNotAdvance) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    const RawSample a = s.next(false);
    p.push(a, rec);
    p.push(a, rec);
    EXPECT_EQ(p.stats().out_of_order, 1U);
    EXPECT_EQ(rec.samples.size(), 1U);
}

TEST(PipelineTest, FlushFinishesAStrokeHeldAtTheEnd) {
    Pipeline p(config());
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 200, false);
    push_n(p, s, rec, 50, true);
    p.flush(rec);
    ASSERT_EQ(rec.strokes.size(), 1U);
    EXPECT_TRUE(rec.strokes[0].reasons.has(ConfidenceReason::ShortPostRest));
    EXPECT_LT(rec.strokes[0].confidence, 1.0);
}

TEST(PipelineTest, CutsAStrokeHeldLongerThanTheLimit) {
    PipelineConfig c = config();
    c.max_stroke_s = 2.0;
    Pipeline p(c);
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 200, false);
    push_n(p, s, rec, 500, true);
    ASSERT_EQ(rec.strokes.size(), 1U);
    EXPECT_TRUE(rec.strokes[0].reasons.has(ConfidenceReason::TimeLimit));
    EXPECT_EQ(p.stats().strokes_cut, 1U);
    EXPECT_EQ(rec.starts.size(), 1U);  // the rest of that press starts nothing new
}

TEST(PipelineTest, ThesisWaitsForTheNextPressBeforeSolving) {
    Pipeline p(config(Method::Thesis));
    Recorder rec;
    Stream s;
    push_n(p, s, rec, 200, false);
    push_n(p, s, rec, 60, true);
    push_n(p, s, rec, 300, false);
    EXPECT_TRUE(rec.strokes.empty());  // its rest window runs to the next press
    push_n(p, s, rec, 10, true);
    ASSERT_EQ(rec.strokes.size(), 1U);
    EXPECT_EQ(rec.stroke_at_sample[0], 562U);  // the second pressed sample confirms the press
    p.flush(rec);
    EXPECT_EQ(rec.strokes.size(), 2U);
}

TEST(PipelineTest, SensorsAreIndependent) {
    Pipeline p(config());
    Recorder rec;
    Stream a;
    Stream b;
    for (int i = 0; i < 400; ++i) {
        RawSample sa = a.next(i >= 100 && i < 160);
        RawSample sb = b.next(i >= 200 && i < 230);
        sb.sensor = 5;
        p.push(sa, rec);
        p.push(sb, rec);
    }
    ASSERT_EQ(rec.strokes.size(), 2U);
    EXPECT_EQ(rec.strokes[0].sensor, 0);
    EXPECT_EQ(rec.strokes[1].sensor, 5);
    EXPECT_EQ(rec.strokes[1].stroke, 1U);
}

TEST(PipelineTest, LivePositionFollowsTheMotion) {
    Pipeline p(config());
    Recorder rec;
    Stream s(Tilt{0.15, 0.25});
    const Eigen::Vector3d d(0.03, -0.01, 0);
    const double duration = 0.6;
    push_n(p, s, rec, 120, false);
    for (int k = 0; k < 72; ++k) {
        p.push(s.next(true, min_jerk_accel(k / kRate, duration, d)), rec);
    }
    ASSERT_FALSE(rec.positions.empty());
    EXPECT_EQ(rec.positions.size(), 72U);
    // Noise-free and well within the button window: dead reckoning lands near the end point.
    EXPECT_NEAR(rec.positions.back().position_m.x(), d.x(), 1e-3);
    EXPECT_NEAR(rec.positions.back().position_m.y(), d.y(), 1e-3);
}

TEST(PipelineTest, AllocatesNothingPerSampleAfterSetUp) {
    PipelineConfig c = config();
    c.emit_path = false;
    Pipeline p(c);
    CountingSink sink;
    Stream s(Tilt{0.1, 0.2});
    push_n(p, s, sink, 10, false);  // the sensor's state is created at its first sample
    const auto before = g_allocations.load();
    push_n(p, s, sink, 2000, false);
    for (int k = 0; k < 72; ++k) {
        p.push(s.next(true, min_jerk_accel(k / kRate, 0.6, Eigen::Vector3d(0.03, 0, 0))), sink);
    }
    push_n(p, s, sink, 200, false);
    EXPECT_EQ(sink.strokes, 1U);
    EXPECT_EQ(g_allocations.load() - before, 0U) << "allocations on the per-sample path";
}

TEST(PipelineTest, RejectsInvalidConfigurations) {
    PipelineConfig c;
    c.sample_rate_hz = 0;
    EXPECT_THROW(Pipeline{c}, std::invalid_argument);
    c = PipelineConfig{};
    c.button_mask = 0;
    EXPECT_THROW(Pipeline{c}, std::invalid_argument);
    c = PipelineConfig{};
    c.history_samples = 300;
    EXPECT_THROW(Pipeline{c}, std::invalid_argument);
    c = PipelineConfig{};
    c.fir.order = 21;
    EXPECT_THROW(Pipeline{c}, std::invalid_argument);
}

}  // namespace
}  // namespace zstar::core
