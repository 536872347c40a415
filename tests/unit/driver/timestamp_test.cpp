// TimestampUnwrapper: wraps of the 24-bit receiver clock, jitter, lost, duplicate, backward frames.
#include "zstar/driver/timestamp.hpp"

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/driver/frame.hpp"

namespace zstar::driver::timestamp_test {
namespace {

using Kind = TimestampStep::Kind;

constexpr double kPeriod = 8333.333333333333;
constexpr std::uint32_t kMask = kTimestampModulo - 1;

/// Raw 24-bit timestamp of frame `index` of a stream that starts at `start`.
std::uint32_t raw_at(std::uint32_t start, std::uint64_t index, std::int64_t jitter = 0) {
    const auto ideal =
        static_cast<std::int64_t>(std::llround(static_cast<double>(index) * kPeriod));
    const std::int64_t ticks = static_cast<std::int64_t>(start) + ideal + jitter;
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(ticks) & kMask);
}

TEST(TimestampUnwrapperTest, FirstStepStartsDeviceTimeAtZero) {
    TimestampUnwrapper clock;
    EXPECT_FALSE(clock.started());
    const auto step = clock.step(0x100000);
    EXPECT_EQ(step.kind, Kind::First);
    EXPECT_EQ(step.device_ticks, 0U);
    EXPECT_EQ(step.frame_index, 0U);
    EXPECT_EQ(step.lost_frames, 0U);
    EXPECT_TRUE(clock.started());
}

TEST(TimestampUnwrapperTest, ConsecutiveFramesAreNext) {
    TimestampUnwrapper clock;
    (void)clock.step(0x100000);
    const auto step = clock.step(0x100000 + 8333);
    EXPECT_EQ(step.kind, Kind::Next);
    EXPECT_EQ(step.device_ticks, 8333U);
    EXPECT_EQ(step.frame_index, 1U);
    EXPECT_EQ(step.lost_frames, 0U);
}

TEST(TimestampUnwrapperTest, TenWrapsWithJitterStrictlyIncreaseWithoutSpuriousGaps) {
    std::mt19937 rng(2024);
    std::uniform_int_distribution<std::int64_t> jitter(-500, 500);
    // Ten full wraps of 2^24 ticks (67.1 s each) plus a few frames.
    const auto frames = static_cast<std::uint64_t>(10.0 * kTimestampModulo / kPeriod) + 10;
    TimestampUnwrapper clock;
    std::uint64_t previous = 0;
    std::uint64_t wraps = 0;
    std::uint32_t previous_raw = 0;
    for (std::uint64_t i = 0; i < frames; ++i) {
        const std::int64_t j = jitter(rng);
        const std::uint32_t raw = raw_at(0x100000, i, j);
        const auto step = clock.step(raw);
        if (i == 0) {
            ASSERT_EQ(step.kind, Kind::First);
        } else {
            ASSERT_EQ(step.kind, Kind::Next) << "frame " << i;
            ASSERT_GT(step.device_ticks, previous) << "frame " << i;
            ASSERT_EQ(step.frame_index, i);
            ASSERT_EQ(step.lost_frames, 0U);
            wraps += raw < previous_raw ? 1U : 0U;
            // Unwrapped time tracks the ideal time to within the jitter of both ends.
            const double ideal = static_cast<double>(i) * kPeriod;
            ASSERT_NEAR(static_cast<double>(step.device_ticks), ideal, 1002.0) << "frame " << i;
        }
        previous = step.device_ticks;
        previous_raw = raw;
    }
    EXPECT_EQ(wraps, 10U);
    EXPECT_GT(previous, 10ULL * kTimestampModulo);
}

TEST(TimestampUnwrapperTest, StreamStartingOneTickBeforeWrap) {
    TimestampUnwrapper clock;
    const std::uint32_t start = kTimestampModulo - 1;
    EXPECT_EQ(clock.step(start).kind, Kind::First);
    for (std::uint64_t i = 1; i < 50; ++i) {
        const auto step = clock.step(raw_at(start, i));
        ASSERT_EQ(step.kind, Kind::Next) << i;
        ASSERT_EQ(step.frame_index, i);
        ASSERT_EQ(step.device_ticks,
                  static_cast<std::uint64_t>(std::llround(static_cast<double>(i) * kPeriod)));
    }
    // The first step after the start crosses the wrap: 0xFFFFFF -> 8332.
    TimestampUnwrapper other;
    (void)other.step(start);
    const auto step = other.step(8332);
    EXPECT_EQ(step.kind, Kind::Next);
    EXPECT_EQ(step.device_ticks, 8333U);
}

TEST(TimestampUnwrapperTest, ReportsLostFrames) {
    for (std::uint32_t missing : {1U, 3U, 7U}) {
        TimestampUnwrapper clock;
        const std::uint32_t start = kTimestampModulo - 20'000;  // the gap crosses a wrap too
        (void)clock.step(raw_at(start, 0));
        (void)clock.step(raw_at(start, 1, 120));
        const auto gap = clock.step(raw_at(start, 2 + missing, -300));
        EXPECT_EQ(gap.kind, Kind::Gap) << missing;
        EXPECT_EQ(gap.lost_frames, missing);
        EXPECT_EQ(gap.frame_index, 2U + missing);
        const auto after = clock.step(raw_at(start, 3 + missing));
        EXPECT_EQ(after.kind, Kind::Next);
        EXPECT_EQ(after.frame_index, 3U + missing);
        EXPECT_EQ(after.device_ticks,
                  static_cast<std::uint64_t>(std::llround((3.0 + missing) * kPeriod)));
    }
}

TEST(TimestampUnwrapperTest, DuplicatesDoNotAdvance) {
    TimestampUnwrapper clock;
    (void)clock.step(1000);
    const auto next = clock.step(1000 + 8333);
    ASSERT_EQ(next.kind, Kind::Next);
    for (std::uint32_t offset : {0U, 1U, 100U, 4166U}) {
        const auto dup = clock.step(1000 + 8333 + offset);
        EXPECT_EQ(dup.kind, Kind::Duplicate) << offset;
        EXPECT_EQ(dup.lost_frames, 0U);
        // The state did not move: the reported position is still the previous frame's.
        EXPECT_EQ(dup.device_ticks, 8333U);
        EXPECT_EQ(dup.frame_index, 1U);
    }
    const auto after = clock.step(1000 + 2 * 8333);
    EXPECT_EQ(after.kind, Kind::Next);
    EXPECT_EQ(after.frame_index, 2U);
    EXPECT_EQ(after.device_ticks, 2U * 8333U);
}

TEST(TimestampUnwrapperTest, BackwardStepsDoNotAdvance) {
    TimestampUnwrapper clock;
    (void)clock.step(5);  // just after a wrap: a backward step crosses it the other way
    const auto next = clock.step(5 + 8333);
    ASSERT_EQ(next.kind, Kind::Next);
    for (std::uint32_t back : {1U, 9000U, 8333U * 3U, (kTimestampModulo / 2) - 1}) {
        const std::uint32_t raw = (5 + 8333 - back) & kMask;
        const auto step = clock.step(raw);
        EXPECT_EQ(step.kind, Kind::Backwards) << back;
        EXPECT_EQ(step.device_ticks, 8333U);
        EXPECT_EQ(step.frame_index, 1U);
    }
    EXPECT_EQ(clock.step(5 + 2 * 8333).kind, Kind::Next);
}

TEST(TimestampUnwrapperTest, HalfWrapIsTheLastForwardStep) {
    TimestampUnwrapper clock;
    (void)clock.step(0);
    const auto forward = clock.step(kTimestampModulo / 2);
    EXPECT_EQ(forward.kind, Kind::Gap);
    EXPECT_EQ(forward.device_ticks, kTimestampModulo / 2);
    const auto frames = static_cast<std::uint64_t>(std::llround((kTimestampModulo / 2) / kPeriod));
    EXPECT_EQ(forward.frame_index, frames);
    EXPECT_EQ(forward.lost_frames, frames - 1);

    TimestampUnwrapper other;
    (void)other.step(0);
    EXPECT_EQ(other.step(kTimestampModulo / 2 + 1).kind, Kind::Backwards);
}

TEST(TimestampUnwrapperTest, HostTimeMeasuresSilencesLongerThanHalfAWrap) {
    // Silences of 20 s, 40 s (over half a wrap), 70 s and 150 s (over one and two wraps): with
    // the host's measure (off by up to 50 ms either way) each is a gap of its true length.
    for (const double seconds : {20.0, 40.0, 70.0, 150.0}) {
        for (const double host_error_s : {-0.05, 0.0, 0.05}) {
            TimestampUnwrapper clock;
            const std::uint32_t start = 0x100000;
            (void)clock.step(raw_at(start, 0));
            const auto periods = static_cast<std::uint64_t>(std::llround(seconds * 30));
            const auto elapsed =
                static_cast<std::uint64_t>(std::llround((seconds + host_error_s) / 4e-6));
            const auto step = clock.step(raw_at(start, periods), elapsed);
            EXPECT_EQ(step.kind, Kind::Gap) << seconds;
            EXPECT_EQ(step.frame_index, periods) << seconds;
            EXPECT_EQ(step.lost_frames, periods - 1) << seconds;
            EXPECT_NEAR(static_cast<double>(step.device_ticks), seconds / 4e-6, 1.0) << seconds;
            const auto next = clock.step(raw_at(start, periods + 1), 8333);
            EXPECT_EQ(next.kind, Kind::Next) << seconds;
        }
    }
}

TEST(TimestampUnwrapperTest, ShortHostHintsChangeNothing) {
    // Under a quarter wrap the device clock alone decides: a hint that disagrees (frames that
    // waited in a buffer) neither invents nor hides a gap.
    TimestampUnwrapper clock;
    (void)clock.step(1000);
    EXPECT_EQ(clock.step(1000 + 8333, TimestampUnwrapper::kHintFromTicks - 1).kind, Kind::Next);
    const auto gap = clock.step(1000 + 5 * 8333, 0);
    EXPECT_EQ(gap.kind, Kind::Gap);
    EXPECT_EQ(gap.lost_frames, 3U);
}

TEST(TimestampUnwrapperTest, HostTimeKeepsAStepBackABackwardStep) {
    TimestampUnwrapper clock;
    (void)clock.step(raw_at(0x100000, 0));
    (void)clock.step(raw_at(0x100000, 10));
    // 20 s later (host), a frame from before the last one: not a silence of 67 s.
    const auto step = clock.step(raw_at(0x100000, 9), 5'000'000);
    EXPECT_EQ(step.kind, Kind::Backwards);
    EXPECT_EQ(step.frame_index, 10U);
}

TEST(TimestampUnwrapperTest, RoundsToTheNearestFramePeriod) {
    struct Case {
        std::uint32_t delta;
        Kind kind;
        std::uint32_t lost;
    };
    const std::vector<Case> cases = {
        {4166, Kind::Duplicate, 0},  // 0.49992 periods
        {4167, Kind::Next, 0},       // 0.50004 periods
        {12'499, Kind::Next, 0},     // 1.49988 periods
        {12'500, Kind::Gap, 1},      // 1.5 periods rounds up
        {20'833, Kind::Gap, 1},      // 2.49996 periods
        {20'834, Kind::Gap, 2},
    };
    for (const auto& c : cases) {
        TimestampUnwrapper clock;
        (void)clock.step(77);
        const auto step = clock.step(77 + c.delta);
        EXPECT_EQ(step.kind, c.kind) << c.delta;
        EXPECT_EQ(step.lost_frames, c.lost) << c.delta;
    }
}

TEST(TimestampUnwrapperTest, UsesConfiguredFramePeriod) {
    TimestampUnwrapper clock(TimestampConfig{1000.0});
    (void)clock.step(0);
    EXPECT_EQ(clock.step(1000).kind, Kind::Next);
    const auto gap = clock.step(4000);
    EXPECT_EQ(gap.kind, Kind::Gap);
    EXPECT_EQ(gap.lost_frames, 2U);
    EXPECT_EQ(gap.frame_index, 4U);
    EXPECT_EQ(gap.device_ticks, 4000U);
}

TEST(TimestampUnwrapperTest, ResetStartsOver) {
    TimestampUnwrapper clock;
    (void)clock.step(100);
    (void)clock.step(100 + 8333);
    clock.reset();
    EXPECT_FALSE(clock.started());
    const auto step = clock.step(50);
    EXPECT_EQ(step.kind, Kind::First);
    EXPECT_EQ(step.device_ticks, 0U);
    EXPECT_EQ(clock.step(50 + 8333).frame_index, 1U);
}

TEST(TimestampUnwrapperTest, IgnoresBitsAbove24) {
    TimestampUnwrapper clock;
    (void)clock.step(0xFF000010);
    const auto step = clock.step(0x10 + 8333);
    EXPECT_EQ(step.kind, Kind::Next);
    EXPECT_EQ(step.device_ticks, 8333U);
}

}  // namespace
}  // namespace zstar::driver::timestamp_test
