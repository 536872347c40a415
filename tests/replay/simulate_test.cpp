// zstar-simulate end to end: the program writes raw recordings and truth files that the driver
// decodes and the stroke pipeline replays to as many strokes as the truth lists.
#include <chrono>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"

#include "process.hpp"
#include "replay_pipeline.hpp"
#include "test_util.hpp"

namespace zstar::test {
namespace {

using namespace std::chrono_literals;

/// Runs zstar-simulate with `args` after `--out dir`; its exit code.
int simulate(const TempDir& dir, std::vector<std::string> args) {
    args.insert(args.begin(), {ZSTAR_SIMULATE_EXE, "--out", dir.path().string()});
    Process p(args, dir.file("simulate.log"));
    const auto code = p.wait(20s);
    EXPECT_TRUE(code.has_value()) << "zstar-simulate did not finish";
    return code.value_or(-1);
}

nlohmann::json load_truth(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

struct Replayed {
    std::vector<core::StrokeResult> strokes;
    driver::DecoderStats stats;
};

/// The default method's strokes of a raw file, as zstar-replay finds them.
Replayed replay(const std::string& path, bool mode16) {
    struct Collect final : core::EventSink {
        std::vector<core::StrokeResult>* out = nullptr;
        void on_event(const core::Event& e) override {
            if (const auto* s = std::get_if<core::StrokeEnded>(&e)) {
                out->push_back(s->result);
            }
        }
    };
    Replayed r;
    Collect sink;
    sink.out = &r.strokes;
    r.stats = replay_strokes(driver::Capture::load(path), core::Method::Default, mode16, sink);
    return r;
}

TEST(SimulateProgramTest, RecordingsReplayToTheStrokesOfTheirTruth) {
    TempDir dir;
    ASSERT_EQ(simulate(dir,
                       {"--preset",
                        "full",
                        "--seed-base",
                        "4242",
                        "--count",
                        "2",
                        "--strokes",
                        "8",
                        "--shapes",
                        "all",
                        "--rotation",
                        "mix",
                        "--prefix",
                        "held"}),
              0)
        << slurp(dir.file("simulate.log"));
    for (const char* name : {"held-000", "held-001"}) {
        SCOPED_TRACE(name);
        const nlohmann::json truth = load_truth(dir.file(std::string(name) + ".truth.json"));
        EXPECT_EQ(truth["preset"], "full");
        EXPECT_EQ(truth["host_rate_hz"], 120.0);
        EXPECT_EQ(truth["frames_dropped"], 0);
        EXPECT_EQ(truth["mode16"], false);
        const auto& strokes = truth["strokes"];
        ASSERT_EQ(strokes.size(), 8U);
        const Replayed got = replay(dir.file(std::string(name) + ".raw"), false);
        EXPECT_EQ(got.stats.samples, truth["samples"].get<std::uint64_t>());
        EXPECT_EQ(got.stats.lost_frames, 0U);
        ASSERT_EQ(got.strokes.size(), strokes.size());
        for (std::size_t i = 0; i < strokes.size(); ++i) {
            const auto& t = strokes[i];
            // Each reported window overlaps its truth stroke's button span (score.py's match).
            const double overlap = std::min(t["release_s"].get<double>(), got.strokes[i].t_end) -
                                   std::max(t["press_s"].get<double>(), got.strokes[i].t_start);
            EXPECT_GT(overlap, 0.0) << "stroke " << i;
            EXPECT_NEAR(t["duration_s"].get<double>(),
                        t["motion_end_s"].get<double>() - t["motion_start_s"].get<double>(),
                        1e-12);
            EXPECT_TRUE(t["shape"].is_string() && t["rotation"].is_string());
        }
    }
}

TEST(SimulateProgramTest, SixteenBitRecordingsWithLostFrames) {
    TempDir dir;
    ASSERT_EQ(simulate(dir,
                       {"--preset",
                        "replica",
                        "--seed-base",
                        "77",
                        "--strokes",
                        "5",
                        "--mode16",
                        "--drop",
                        "0.05",
                        "--shapes",
                        "two_submovements=1,bowed=2",
                        "--rotation",
                        "late"}),
              0)
        << slurp(dir.file("simulate.log"));
    const nlohmann::json truth = load_truth(dir.file("replica-000.truth.json"));
    EXPECT_EQ(truth["mode16"], true);
    const auto dropped = truth["frames_dropped"].get<std::uint64_t>();
    EXPECT_GT(dropped, 0U);
    for (const auto& t : truth["strokes"]) {
        EXPECT_TRUE(t["shape"] == "two_submovements" || t["shape"] == "bowed");
        EXPECT_EQ(t["rotation"], "late");
    }
    const Replayed got = replay(dir.file("replica-000.raw"), true);
    EXPECT_EQ(got.stats.layout_mismatches, 0U);
    // Lost frames are found from the timestamps (all but any at the very end).
    const auto slots = truth["samples"].get<std::uint64_t>() / 4;
    EXPECT_EQ(got.stats.frames + dropped, slots);
    EXPECT_LE(got.stats.lost_frames, dropped);
    EXPECT_EQ(got.strokes.size(), truth["strokes"].size());
}

TEST(SimulateProgramTest, RejectsAnUnknownShape) {
    TempDir dir;
    EXPECT_EQ(simulate(dir, {"--shapes", "zigzag=1"}), 2);
    EXPECT_NE(slurp(dir.file("simulate.log")).find("unknown shape 'zigzag'"), std::string::npos);
}

}  // namespace
}  // namespace zstar::test
