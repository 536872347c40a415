// Golden replay (gpsd's regression model): every committed capture decoded offline must match
// its <name>.golden.csv. ZSTAR_UPDATE_GOLDEN=1 rewrites the golden files instead of comparing.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/proto/codec.hpp"

#include "adapters.hpp"
#include "replay_pipeline.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

struct Entry {
    std::string file;
    bool mode16 = false;
};

std::vector<Entry> manifest() {
    std::vector<Entry> entries;
    std::ifstream in(test::test_data_dir() + "/captures/manifest.txt");
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') {
            continue;
        }
        std::istringstream fields(line);
        Entry e;
        std::string flag;
        fields >> e.file >> flag;
        e.mode16 = flag == "mode16";
        entries.push_back(e);
    }
    return entries;
}

/// Golden rows: discrete fields compare exactly; g values are printed to 1e-9 and compared
/// within 1e-9 (the only floats).
class GoldenWriter final : public driver::SampleSink {
public:
    void on_sample(const driver::Sample& s) override {
        char line[256];
        std::snprintf(line,
                      sizeof line,
                      "S,%u,%u,%llu,%lld,%d,%d,%d,%.9f,%.9f,%.9f,%u,%u\n",
                      s.sensor,
                      s.epoch,
                      static_cast<unsigned long long>(s.seq),
                      static_cast<long long>(s.device_time.count()),
                      s.counts[0],
                      s.counts[1],
                      s.counts[2],
                      s.accel_g[0],
                      s.accel_g[1],
                      s.accel_g[2],
                      s.buttons,
                      s.frame_status);
        out_ += line;
    }
    void on_gap(const driver::Gap& g) override {
        char line[160];
        std::snprintf(line,
                      sizeof line,
                      "G,%u,%u,%u,%llu,%llu,%lld,%lld\n",
                      g.sensor,
                      g.epoch,
                      g.lost_frames,
                      static_cast<unsigned long long>(g.lost_samples),
                      static_cast<unsigned long long>(g.first_lost_seq),
                      static_cast<long long>(g.from.count()),
                      static_cast<long long>(g.to.count()));
        out_ += line;
    }
    void stats(const driver::FramerStats& f, const driver::DecoderStats& d) {
        char line[256];
        std::snprintf(line,
                      sizeof line,
                      "T,frames=%llu,samples=%llu,gaps=%llu,lost_samples=%llu,"
                      "discarded=%llu,invalid=%llu,truncated=%llu\n",
                      static_cast<unsigned long long>(d.frames),
                      static_cast<unsigned long long>(d.samples),
                      static_cast<unsigned long long>(d.gaps),
                      static_cast<unsigned long long>(d.lost_samples),
                      static_cast<unsigned long long>(f.bytes_discarded),
                      static_cast<unsigned long long>(f.invalid_frames),
                      static_cast<unsigned long long>(f.truncated_frames));
        out_ += line;
    }
    [[nodiscard]] const std::string& text() const { return out_; }

private:
    std::string out_ =
        "# S,sensor,epoch,seq,t_ns,cx,cy,cz,gx,gy,gz,buttons,status | "
        "G,sensor,epoch,lost_frames,lost_samples,first_lost_seq,from_ns,to_ns | T,stats\n";
};

std::vector<std::string> split(const std::string& line, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, sep)) {
        out.push_back(f);
    }
    return out;
}

/// Compares two golden texts: exact except for the g columns of sample rows (1e-9).
void expect_same(const std::string& got, const std::string& want) {
    std::istringstream g(got);
    std::istringstream w(want);
    std::string gl;
    std::string wl;
    int row = 0;
    while (true) {
        const bool more_g = static_cast<bool>(std::getline(g, gl));
        const bool more_w = static_cast<bool>(std::getline(w, wl));
        ++row;
        ASSERT_EQ(more_g, more_w) << "row count differs at row " << row;
        if (!more_g) {
            return;
        }
        if (gl == wl) {
            continue;
        }
        const auto gf = split(gl, ',');
        const auto wf = split(wl, ',');
        ASSERT_TRUE(gf.size() == wf.size() && !gf.empty() && gf[0] == "S")
            << "row " << row << "\n got: " << gl << "\nwant: " << wl;
        for (std::size_t i = 0; i < gf.size(); ++i) {
            if (i >= 8 && i <= 10) {
                ASSERT_NEAR(std::stod(gf[i]), std::stod(wf[i]), 1e-9) << "row " << row;
            } else {
                ASSERT_EQ(gf[i], wf[i]) << "row " << row << " column " << i;
            }
        }
    }
}

class GoldenReplayTest : public ::testing::TestWithParam<Entry> {};

TEST_P(GoldenReplayTest, MatchesGolden) {
    const Entry& e = GetParam();
    const std::string dir = test::test_data_dir() + "/captures/";
    const driver::Capture capture = driver::Capture::load(dir + e.file);
    driver::ReceiverConfig config;
    config.mode16 = e.mode16;
    driver::CaptureDecoder decoder(config);
    GoldenWriter writer;
    decoder.decode(capture, writer);
    writer.stats(decoder.framer_stats(), decoder.decoder_stats());
    EXPECT_GT(decoder.decoder_stats().samples, 0U);

    const std::string golden = dir + e.file.substr(0, e.file.rfind('.')) + ".golden.csv";
    if (std::getenv("ZSTAR_UPDATE_GOLDEN") != nullptr) {
        std::ofstream(golden, std::ios::binary) << writer.text();
        GTEST_SKIP() << "rewrote " << golden;
    }
    std::ifstream in(golden, std::ios::binary);
    ASSERT_TRUE(in) << golden << " is missing: run with ZSTAR_UPDATE_GOLDEN=1";
    std::stringstream want;
    want << in.rdbuf();
    expect_same(writer.text(), want.str());
}

TEST_P(GoldenReplayTest, ChunkingDoesNotChangeTheResult) {
    const Entry& e = GetParam();
    const driver::Capture capture =
        driver::Capture::load(test::test_data_dir() + "/captures/" + e.file);
    driver::ReceiverConfig config;
    config.mode16 = e.mode16;
    driver::CaptureDecoder whole(config);
    GoldenWriter a;
    whole.decode(capture, a);
    // Re-chunk every record into 1..97-byte pieces (deterministic pseudo-random sizes).
    driver::CaptureDecoder pieces(config);
    if (capture.raw) {
        pieces.assume_streaming();
    }
    GoldenWriter b;
    std::uint32_t x = 2463534242U;
    for (const auto& r : capture.records) {
        const auto* p = reinterpret_cast<const std::uint8_t*>(r.bytes.data());
        std::size_t at = 0;
        while (at < r.bytes.size()) {
            x ^= x << 13U;
            x ^= x >> 17U;
            x ^= x << 5U;
            const std::size_t n = std::min<std::size_t>(1 + x % 97, r.bytes.size() - at);
            if (r.direction == driver::Direction::ToDevice) {
                pieces.on_host_bytes({p + at, n});
            } else {
                pieces.on_device_bytes({p + at, n}, b);
            }
            at += n;
        }
    }
    EXPECT_EQ(a.text(), b.text());
}

/// STROKE_START/STROKE/GAP lines of both methods (no paths), as zstar-replay --no-path prints.
std::string stroke_lines(const driver::Capture& capture, bool mode16) {
    std::string out;
    for (const core::Method method : {core::Method::Default, core::Method::Thesis}) {
        out += std::string("# method ") + std::string(core::to_string(method)) + "\n";
        struct Printer final : core::EventSink {
            std::string* out = nullptr;
            void on_event(const core::Event& e) override {
                proto::Message m = daemon::to_message(e);
                if (auto* stroke = std::get_if<proto::Stroke>(&m)) {
                    stroke->path.reset();  // as --no-path
                }
                *out += proto::encode(m);
            }
        } printer;
        printer.out = &out;
        test::replay_strokes(capture, method, mode16, printer);
    }
    return out;
}

/// Numbers within 1e-9 (absolute or relative), everything else exactly.
void expect_json_near(const nlohmann::json& got,
                      const nlohmann::json& want,
                      const std::string& where) {
    if (got.is_number() && want.is_number()) {
        const double g = got.get<double>();
        const double w = want.get<double>();
        EXPECT_LE(std::abs(g - w), 1e-9 * std::max(1.0, std::abs(w))) << where;
        return;
    }
    ASSERT_EQ(got.type(), want.type()) << where;
    if (got.is_object()) {
        ASSERT_EQ(got.size(), want.size()) << where;
        for (const auto& [key, value] : want.items()) {
            ASSERT_TRUE(got.contains(key)) << where << "." << key;
            expect_json_near(got[key], value, where + "." + key);
        }
    } else if (got.is_array()) {
        ASSERT_EQ(got.size(), want.size()) << where;
        for (std::size_t i = 0; i < got.size(); ++i) {
            expect_json_near(got[i], want[i], where + "[" + std::to_string(i) + "]");
        }
    } else {
        EXPECT_EQ(got, want) << where;
    }
}

// The pipeline's results on every capture (gpsd's .chk): both methods, strokes compared with a
// fixed tolerance; ZSTAR_UPDATE_GOLDEN=1 rewrites <name>.strokes.golden.
TEST_P(GoldenReplayTest, StrokesMatchGolden) {
    const Entry& e = GetParam();
    const std::string dir = test::test_data_dir() + "/captures/";
    const std::string text = stroke_lines(driver::Capture::load(dir + e.file), e.mode16);
    const std::string golden = dir + e.file.substr(0, e.file.rfind('.')) + ".strokes.golden";
    if (std::getenv("ZSTAR_UPDATE_GOLDEN") != nullptr) {
        std::ofstream(golden, std::ios::binary) << text;
        GTEST_SKIP() << "rewrote " << golden;
    }
    std::ifstream in(golden, std::ios::binary);
    ASSERT_TRUE(in) << golden << " is missing: run with ZSTAR_UPDATE_GOLDEN=1";
    std::istringstream got(text);
    std::string want_line;
    std::string got_line;
    int row = 0;
    while (std::getline(in, want_line)) {
        ++row;
        ASSERT_TRUE(static_cast<bool>(std::getline(got, got_line))) << "missing row " << row;
        if (want_line.rfind('#', 0) == 0) {
            EXPECT_EQ(got_line, want_line);
            continue;
        }
        expect_json_near(nlohmann::json::parse(got_line),
                         nlohmann::json::parse(want_line),
                         "row " + std::to_string(row));
    }
    EXPECT_FALSE(static_cast<bool>(std::getline(got, got_line))) << "extra rows";
}

INSTANTIATE_TEST_SUITE_P(Captures,
                         GoldenReplayTest,
                         ::testing::ValuesIn(manifest()),
                         [](const ::testing::TestParamInfo<Entry>& param_info) {
                             std::string name = param_info.param.file;
                             for (char& c : name) {
                                 if (std::isalnum(static_cast<unsigned char>(c)) == 0) {
                                     c = '_';
                                 }
                             }
                             return name;
                         });

}  // namespace
}  // namespace zstar
