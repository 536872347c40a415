// Replays every shared/datasets/*/*.raw through Framer + per-sensor TimestampUnwrapper.
#include <algorithm>
#include <array>
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
#include <random>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/driver/frame.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/timestamp.hpp"
#include "zstar/sensors.hpp"

namespace zstar::driver {
namespace {

namespace fs = std::filesystem;

fs::path datasets_dir() {
    return fs::path(ZSTAR_SHARED_DIR) / "datasets";
}

/// Every recording, sorted so that test names are stable. Empty when the folder is absent.
std::vector<fs::path> dataset_files() {
    std::vector<fs::path> out;
    std::error_code ec;
    if (!fs::is_directory(datasets_dir(), ec)) {
        return out;
    }
    for (const auto& set : fs::directory_iterator(datasets_dir(), ec)) {
        if (!set.is_directory()) {
            continue;
        }
        for (const auto& file : fs::directory_iterator(set.path(), ec)) {
            if (file.path().extension() == ".raw") {
                out.push_back(file.path());
            }
        }
    }
    std::sort(out.begin(), out.end());
    return out;
}

std::vector<std::uint8_t> read_file(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// The integer after `"key":` in a truth file (enough for the flat numeric fields used here).
std::optional<long long> truth_number(const std::string& json, const std::string& key) {
    const auto at = json.find("\"" + key + "\"");
    if (at == std::string::npos) {
        return std::nullopt;
    }
    const auto colon = json.find(':', at);
    if (colon == std::string::npos) {
        return std::nullopt;
    }
    try {
        return std::stoll(json.substr(colon + 1, 32));
    } catch (const std::exception&) {
        return std::nullopt;
    }
}

struct Figures {
    std::uint64_t frames = 0;
    std::uint64_t samples = 0;
    std::uint64_t wrong_layout = 0;  ///< frames whose layout differs from the set's
    std::uint64_t gaps = 0;
    std::uint64_t lost_frames = 0;
    std::uint64_t duplicates = 0;
    std::uint64_t backwards = 0;
    std::uint64_t last_frame_index = 0;
    std::uint32_t first_ticks = 0;
    std::uint64_t other_frames = 0;  ///< async answers, replies, text
    FramerStats stats;
    std::size_t buffered = 0;
};

/// Feeds `data` in pseudo-random chunks of 1..4096 bytes, as a serial port delivers.
Figures replay(const std::vector<std::uint8_t>& data, bool mode16, std::uint32_t seed) {
    Figures fig;
    Framer framer;
    std::array<TimestampUnwrapper, kMaxSensors> clocks{};
    std::mt19937 rng(seed);
    std::uniform_int_distribution<std::size_t> chunk(1, 4096);
    for (std::size_t pos = 0; pos < data.size();) {
        const std::size_t n = std::min(chunk(rng), data.size() - pos);
        framer.feed(std::span<const std::uint8_t>(data.data() + pos, n));
        pos += n;
        while (auto frame = framer.next()) {
            const auto* burst = std::get_if<BurstFrame>(&*frame);
            if (burst == nullptr) {
                ++fig.other_frames;
                continue;
            }
            if (fig.frames == 0) {
                fig.first_ticks = burst->ticks;
            }
            ++fig.frames;
            fig.samples += burst->sample_count;
            if (burst->mode16 != mode16 || burst->sample_count != 4) {
                ++fig.wrong_layout;
            }
            const auto step = clocks[burst->sensor].step(burst->ticks);
            switch (step.kind) {
                case TimestampStep::Kind::Gap:
                    ++fig.gaps;
                    fig.lost_frames += step.lost_frames;
                    break;
                case TimestampStep::Kind::Duplicate:
                    ++fig.duplicates;
                    break;
                case TimestampStep::Kind::Backwards:
                    ++fig.backwards;
                    break;
                case TimestampStep::Kind::First:
                case TimestampStep::Kind::Next:
                    break;
            }
            fig.last_frame_index = std::max(fig.last_frame_index, step.frame_index);
        }
    }
    fig.stats = framer.stats();
    fig.buffered = framer.buffered();
    return fig;
}

class DatasetReplayTest : public ::testing::TestWithParam<fs::path> {};

TEST_P(DatasetReplayTest, DecodesRecording) {
    const fs::path& path = GetParam();
    const std::string set = path.parent_path().filename().string();
    const auto data = read_file(path);
    ASSERT_FALSE(data.empty()) << path;
    std::string truth;
    {
        fs::path truth_path = path;
        truth_path.replace_extension(".truth.json");
        std::ifstream in(truth_path);
        truth.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    const bool mode16 = set == "mode16";
    const auto fig = replay(data, mode16, static_cast<std::uint32_t>(data.size()));

    std::cout << "[ dataset ] " << path.filename().string() << ": bytes=" << data.size()
              << " frames=" << fig.frames << " samples=" << fig.samples
              << " discarded=" << fig.stats.bytes_discarded
              << " invalid=" << fig.stats.invalid_frames
              << " truncated=" << fig.stats.truncated_frames << " resyncs=" << fig.stats.resyncs
              << " async=" << fig.stats.async_answers << " gaps=" << fig.gaps
              << " lost=" << fig.lost_frames << " dup=" << fig.duplicates
              << " back=" << fig.backwards << "\n";
    RecordProperty("frames", std::to_string(fig.frames));
    RecordProperty("bytes_discarded", std::to_string(fig.stats.bytes_discarded));
    RecordProperty("lost_frames", std::to_string(fig.lost_frames));

    // Every byte is accounted for, whatever the set.
    EXPECT_EQ(fig.stats.bytes_in, data.size());
    EXPECT_LE(fig.stats.bytes_discarded + fig.buffered, data.size());
    EXPECT_EQ(fig.frames, fig.stats.burst_frames);
    EXPECT_EQ(fig.samples, fig.frames * 4);
    EXPECT_EQ(fig.first_ticks, 0x100000U);  // datasets README: first frame timestamp
    EXPECT_EQ(fig.wrong_layout, 0U);
    EXPECT_EQ(fig.backwards, 0U);
    EXPECT_EQ(fig.duplicates, 0U);
    // Frame slots seen = frames received + frames reported lost.
    EXPECT_EQ(fig.last_frame_index + 1, fig.frames + fig.lost_frames);
    const auto truth_samples = truth_number(truth, "samples");

    if (set == "faults") {
        EXPECT_GT(fig.gaps, 0U);
        EXPECT_GT(fig.lost_frames, 0U);
        EXPECT_GT(fig.stats.bytes_discarded, 0U);
        // Lost = dropped over the air + damaged on the wire (about 2 % each): at least the
        // dropped ones, and not more than a tenth of all slots.
        if (const auto dropped = truth_number(truth, "frames_dropped")) {
            EXPECT_GE(fig.lost_frames, static_cast<std::uint64_t>(*dropped));
        }
        EXPECT_LE(fig.lost_frames * 10, fig.last_frame_index + 1);
        if (truth_samples) {
            // The slot count spans the recording, give or take a damaged last frame.
            const auto slots = static_cast<long long>(fig.last_frame_index + 1);
            EXPECT_NEAR(static_cast<double>(slots), static_cast<double>(*truth_samples / 4), 2.0);
        }
    } else {
        EXPECT_EQ(fig.stats.bytes_discarded, 0U);
        EXPECT_EQ(fig.stats.invalid_frames, 0U);
        EXPECT_EQ(fig.stats.truncated_frames, 0U);
        EXPECT_EQ(fig.stats.resyncs, 0U);
        EXPECT_EQ(fig.other_frames, 0U);
        EXPECT_EQ(fig.buffered, 0U);
        EXPECT_EQ(fig.gaps, 0U);
        EXPECT_EQ(fig.lost_frames, 0U);
        EXPECT_EQ(fig.frames * (mode16 ? 68U : 44U), data.size());
        if (truth_samples) {
            EXPECT_EQ(fig.frames, static_cast<std::uint64_t>(*truth_samples / 4));
        }
    }
}

std::string dataset_name(const ::testing::TestParamInfo<fs::path>& info) {
    std::string name = info.param.stem().string();
    std::replace_if(
        name.begin(),
        name.end(),
        [](char c) { return std::isalnum(static_cast<unsigned char>(c)) == 0; },
        '_');
    return name;
}

INSTANTIATE_TEST_SUITE_P(Shared,
                         DatasetReplayTest,
                         ::testing::ValuesIn(dataset_files()),
                         dataset_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(DatasetReplayTest);

TEST(DatasetsTest, FindsEveryDatasetSet) {
    if (!fs::is_directory(datasets_dir())) {
        GTEST_SKIP() << "no shared datasets at " << datasets_dir();
    }
    const auto files = dataset_files();
    for (const char* set : {"replica", "full", "mode16", "faults"}) {
        const auto count = std::count_if(files.begin(), files.end(), [&](const fs::path& p) {
            return p.parent_path().filename() == set;
        });
        EXPECT_GT(count, 0) << set;
    }
}

}  // namespace
}  // namespace zstar::driver
