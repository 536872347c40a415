// FaultInjector without a pty: what each fault does to a period, its rates, reproducibility,
// and that bytes other than frames always pass unchanged and in order.
#include "zstar/fake/fault_injector.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::fake {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes bytes(std::string_view s) {
    return Bytes(s.begin(), s.end());
}

/// A period as the emulator makes it: an async answer, then one frame per sensor.
const Bytes kPeriod = bytes("{g00}[0001aaaa][0102bbbb][0203cccc]");

std::string text(const std::vector<OutputChunk>& chunks) {
    std::string out;
    for (const auto& c : chunks) {
        out.append(c.bytes.begin(), c.bytes.end());
    }
    return out;
}

TEST(FaultInjectorTest, NoFaultsPassEveryByteInOrder) {
    FaultInjector injector;
    const auto out = injector.apply(kPeriod, false);
    ASSERT_EQ(out.size(), 4U);
    EXPECT_FALSE(out[0].frame);
    EXPECT_TRUE(out[1].frame && out[2].frame && out[3].frame);
    EXPECT_EQ(text(out), std::string(kPeriod.begin(), kPeriod.end()));
    EXPECT_EQ(injector.counts().frames_dropped, 0U);
}

TEST(FaultInjectorTest, LostFramesAndOverflowDropFramesButNeverOtherBytes) {
    FaultInjector all_lost(Faults{.lost_frames = 1.0});
    EXPECT_EQ(text(all_lost.apply(kPeriod, false)), "{g00}");
    EXPECT_EQ(all_lost.counts().frames_dropped, 3U);
    FaultInjector overflow;
    EXPECT_EQ(text(overflow.apply(kPeriod, true)), "{g00}");
    EXPECT_EQ(overflow.counts().frames_dropped, 3U);
}

TEST(FaultInjectorTest, TruncatedFramesKeepTheirStartAndLoseTheirEnd) {
    FaultInjector injector(Faults{.truncated = 1.0, .seed = 7});
    for (int i = 0; i < 200; ++i) {
        for (const auto& c : injector.apply(kPeriod, false)) {
            if (!c.frame) {
                continue;
            }
            ASSERT_GE(c.bytes.size(), 1U);
            ASSERT_LT(c.bytes.size(), 10U);  // every frame here is 10 bytes long
            EXPECT_EQ(c.bytes.front(), '[');
        }
    }
    EXPECT_EQ(injector.counts().frames_truncated, 600U);
}

TEST(FaultInjectorTest, GarbageComesBeforeAFrameAndTheFrameStaysWhole) {
    FaultInjector injector(Faults{.garbage = 1.0, .seed = 3});
    const auto out = injector.apply(kPeriod, false);
    ASSERT_EQ(out.size(), 7U);  // async, then (garbage, frame) x 3
    for (std::size_t i = 1; i < out.size(); i += 2) {
        EXPECT_FALSE(out[i].frame);
        EXPECT_GE(out[i].bytes.size(), 1U);
        EXPECT_LE(out[i].bytes.size(), 40U);
        ASSERT_TRUE(out[i + 1].frame);
        EXPECT_EQ(out[i + 1].bytes.size(), 10U);
    }
    EXPECT_EQ(injector.counts().garbage_bursts, 3U);
}

TEST(FaultInjectorTest, RatesFollowTheProbabilities) {
    FaultInjector injector(Faults{.lost_frames = 0.1, .garbage = 0.05, .truncated = 0.2});
    for (int i = 0; i < 5000; ++i) {
        static_cast<void>(injector.apply(kPeriod, false));
    }
    const double frames = 15000;
    const auto& c = injector.counts();
    EXPECT_NEAR(static_cast<double>(c.frames_dropped) / frames, 0.1, 0.015);
    // Garbage and truncation are drawn for the frames that were not lost.
    const double kept = frames - static_cast<double>(c.frames_dropped);
    EXPECT_NEAR(static_cast<double>(c.garbage_bursts) / kept, 0.05, 0.01);
    EXPECT_NEAR(static_cast<double>(c.frames_truncated) / kept, 0.2, 0.02);
}

TEST(FaultInjectorTest, OneSeedGivesOneScenarioAndSetRestartsIt) {
    const Faults faults{.lost_frames = 0.3, .garbage = 0.3, .truncated = 0.3, .seed = 42};
    FaultInjector a(faults);
    FaultInjector b(faults);
    std::string first;
    for (int i = 0; i < 50; ++i) {
        const std::string ta = text(a.apply(kPeriod, false));
        EXPECT_EQ(ta, text(b.apply(kPeriod, false)));
        first += ta;
    }
    a.set(faults);
    std::string again;
    for (int i = 0; i < 50; ++i) {
        again += text(a.apply(kPeriod, false));
    }
    EXPECT_EQ(again, first);
    FaultInjector other(Faults{.lost_frames = 0.3, .garbage = 0.3, .truncated = 0.3, .seed = 43});
    std::string different;
    for (int i = 0; i < 50; ++i) {
        different += text(other.apply(kPeriod, false));
    }
    EXPECT_NE(different, first);
}

}  // namespace
}  // namespace zstar::fake
