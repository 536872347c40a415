// record_raw: the emulator's burst stream as a raw recording, in both layouts and with faults.
#include "zstar/fake/raw_recording.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/fake/sources.hpp"

namespace zstar::fake::raw_recording_test {
namespace {

/// 24-bit timestamp of the frame starting at `at`: six hex digits after the '['.
std::uint32_t ticks_at(const std::vector<std::uint8_t>& bytes, std::size_t at) {
    return static_cast<std::uint32_t>(
        std::stoul(std::string(bytes.begin() + static_cast<std::ptrdiff_t>(at) + 1,
                               bytes.begin() + static_cast<std::ptrdiff_t>(at) + 7),
                   nullptr,
                   16));
}

TEST(RawRecordingTest, EightBitFramesUntilTheSourceEnds) {
    const RawRecording r = record_raw(constant_source(SensorSample{{1, 2, 63}, 1}, 40));
    EXPECT_EQ(r.periods, 10U);
    ASSERT_EQ(r.bytes.size(), 10U * 44U);
    for (std::size_t f = 0; f < 10; ++f) {
        EXPECT_EQ(r.bytes[f * 44], '[');
        EXPECT_EQ(r.bytes[f * 44 + 43], ']');
    }
    EXPECT_EQ(ticks_at(r.bytes, 0), 0x100000U);
    EXPECT_EQ(ticks_at(r.bytes, 44), 0x100000U + 8333U);
    EXPECT_EQ(r.faults.frames_dropped, 0U);
}

TEST(RawRecordingTest, SixteenBitLayoutAndAPeriodLimit) {
    RawRecordingOptions options;
    options.mode16 = true;
    options.max_periods = 3;
    const RawRecording r = record_raw(constant_source(), options);
    EXPECT_EQ(r.periods, 3U);
    EXPECT_EQ(r.bytes.size(), 3U * 68U);
}

TEST(RawRecordingTest, LostFramesAreCountedAndReproducible) {
    RawRecordingOptions options;
    options.faults.lost_frames = 0.2;
    options.faults.seed = 9;
    const RawRecording a = record_raw(constant_source(SensorSample{}, 400), options);
    const RawRecording b = record_raw(constant_source(SensorSample{}, 400), options);
    EXPECT_EQ(a.periods, 100U);
    EXPECT_GT(a.faults.frames_dropped, 5U);
    EXPECT_LT(a.faults.frames_dropped, 40U);
    EXPECT_EQ(a.bytes.size(), (100U - a.faults.frames_dropped) * 44U);
    EXPECT_EQ(a.bytes, b.bytes);
}

}  // namespace
}  // namespace zstar::fake::raw_recording_test
