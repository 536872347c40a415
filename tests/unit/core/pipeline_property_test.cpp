// Properties of the pipeline over the C++ stroke simulator: whatever the button does, results
// are finite, confidences in [0, 1], and ordinary strokes are measured well.
#include <cmath>

#include <gtest/gtest.h>

#include "zstar/core/pipeline.hpp"
#include "zstar/sim/stroke_simulator.hpp"

namespace zstar::core {
namespace {

struct Results final : EventSink {
    std::vector<StrokeResult> strokes;
    std::uint64_t starts = 0;
    void on_event(const Event& e) override {
        if (const auto* s = std::get_if<StrokeEnded>(&e)) {
            strokes.push_back(s->result);
        }
        starts += std::holds_alternative<StrokeStarted>(e) ? 1U : 0U;
    }
};

RawSample to_raw(const sim::SimSample& s, std::uint64_t seq) {
    RawSample r;
    r.seq = seq;
    r.t_s = static_cast<double>(seq) / 120.0;
    r.accel_g = Eigen::Vector3d(s.counts[0], s.counts[1], s.counts[2]) / 63.0;
    r.counts = s.counts;
    r.buttons = s.buttons;
    return r;
}

void expect_sane(const std::vector<StrokeResult>& strokes) {
    for (const auto& r : strokes) {
        EXPECT_TRUE(r.displacement_m.allFinite()) << "stroke " << r.stroke;
        EXPECT_TRUE(std::isfinite(r.distance_m));
        EXPECT_GE(r.confidence, 0.0);
        EXPECT_LE(r.confidence, 1.0);
        EXPECT_LE(r.t_start, r.t_end);
        for (const auto& p : r.path) {
            ASSERT_TRUE(p.position_m.allFinite());
        }
    }
}

class PipelinePropertyTest : public ::testing::TestWithParam<Method> {};

/// The button pattern is rewritten by `mutate(index, sample)` on top of a simulated stream.
Results run(Method method,
            sim::Preset preset,
            std::uint64_t seed,
            std::uint64_t n,
            const std::function<void(std::uint64_t, sim::SimSample&)>& mutate = {}) {
    sim::SimConfig sc;
    sc.preset = preset;
    sc.seed = seed;
    sim::StrokeSimulator simulator(sc);
    PipelineConfig pc;
    pc.method = method;
    Pipeline pipeline(pc);
    Results results;
    for (std::uint64_t i = 0; i < n; ++i) {
        sim::SimSample s = simulator.next();
        if (mutate) {
            mutate(i, s);
        }
        pipeline.push(to_raw(s, i), results);
    }
    pipeline.flush(results);
    return results;
}

TEST_P(PipelinePropertyTest, OrdinaryStrokesAreAllFoundAndFinite) {
    sim::SimConfig sc;
    const Results r = run(GetParam(), sim::Preset::Full, 3, 120 * 60);
    expect_sane(r.strokes);
    EXPECT_GE(r.strokes.size(), 20U);
}

TEST_P(PipelinePropertyTest, ZeroLengthAndBouncingPressesNeverBreakIt) {
    // Every 50th sample a one- or two-sample press, on top of the simulated strokes.
    const Results r =
        run(GetParam(), sim::Preset::Replica, 5, 120 * 30, [](std::uint64_t i, sim::SimSample& s) {
            if (i % 50 == 0 || (i % 97 == 0) || (i % 97 == 1)) {
                s.buttons ^= 1U;
            }
        });
    expect_sane(r.strokes);
}

TEST_P(PipelinePropertyTest, BackToBackStrokesWithNoRestBetween) {
    // The button toggles every 0.4 s: strokes follow each other with no rest at all.
    const Results r =
        run(GetParam(), sim::Preset::Full, 7, 120 * 20, [](std::uint64_t i, sim::SimSample& s) {
            s.buttons = ((i / 48) % 2 == 1) ? 1 : 0;
        });
    expect_sane(r.strokes);
    EXPECT_GE(r.strokes.size(), 20U);
}

TEST_P(PipelinePropertyTest, StrokesAtTheStartAndEndOfTheInput) {
    // Pressed from the first sample, and pressed again at the very end.
    const std::uint64_t n = 120 * 10;
    const Results r =
        run(GetParam(), sim::Preset::Replica, 9, n, [n](std::uint64_t i, sim::SimSample& s) {
            if (i < 30 || i + 30 >= n) {
                s.buttons = 1;
            }
        });
    expect_sane(r.strokes);
    ASSERT_GE(r.strokes.size(), 2U);
    EXPECT_TRUE(r.strokes.back().reasons.has_any(ConfidenceReason::ShortPostRest |
                                                 ConfidenceReason::ShortPreRest));
    EXPECT_LT(r.strokes.back().confidence, 0.9);
}

TEST_P(PipelinePropertyTest, NoRestAtAllGivesALowConfidence) {
    // The button held for the whole recording: one stroke, cut at max_stroke_s.
    const Results r =
        run(GetParam(), sim::Preset::Full, 11, 120 * 25, [](std::uint64_t, sim::SimSample& s) {
            s.buttons = 1;
        });
    expect_sane(r.strokes);
    ASSERT_GE(r.strokes.size(), 1U);
    EXPECT_TRUE(r.strokes[0].reasons.has(ConfidenceReason::ShortPreRest));
    EXPECT_LT(r.strokes[0].confidence, 0.5);
}

INSTANTIATE_TEST_SUITE_P(Methods,
                         PipelinePropertyTest,
                         ::testing::Values(Method::Default, Method::Thesis),
                         [](const ::testing::TestParamInfo<Method>& param_info) {
                             return std::string(to_string(param_info.param));
                         });

TEST(PipelineAccuracyTest, DefaultMethodMeasuresSimulatedReplicaStrokes) {
    // Not a benchmark (those run on recordings): a guard that the default method stays sane.
    sim::SimConfig sc;
    sc.preset = sim::Preset::Replica;
    sc.seed = 21;
    sim::StrokeSimulator simulator(sc);
    Pipeline pipeline(PipelineConfig{});
    Results results;
    for (std::uint64_t i = 0; i < 120 * 60; ++i) {
        pipeline.push(to_raw(simulator.next(), i), results);
    }
    pipeline.flush(results);
    const auto& truth = simulator.strokes();
    ASSERT_GE(results.strokes.size(), 20U);
    double sum_sq = 0;
    std::size_t matched = 0;
    for (const auto& r : results.strokes) {
        for (const auto& t : truth) {
            if (r.press_t < t.release_s && r.release_t > t.press_s) {
                sum_sq += std::pow(r.distance_m - t.distance_m, 2);
                ++matched;
                break;
            }
        }
    }
    ASSERT_GE(matched, 20U);
    EXPECT_LT(std::sqrt(sum_sq / static_cast<double>(matched)), 0.006);  // 6 mm RMS
}

}  // namespace
}  // namespace zstar::core
