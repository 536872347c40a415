// WatchPolicy alone (no socket, no loop): which published messages one client takes under its
// WATCH policy (proto/PROTOCOL.md, "WATCH fields"), the per-sensor rate limit of SAMPLE and
// POSITION by device time, and the STROKE line with or without path.
#include "watch_policy.hpp"

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::daemon {
namespace {

using Verdict = WatchPolicy::Verdict;

constexpr MessageKind kAllKinds[] = {MessageKind::Sample,
                                     MessageKind::Position,
                                     MessageKind::StrokeStart,
                                     MessageKind::Stroke,
                                     MessageKind::Gap,
                                     MessageKind::Device};

OutboundMessage message(MessageKind kind, int sensor = 0, double t = 0) {
    OutboundMessage m;
    m.line = std::make_shared<const std::string>("line\n");
    if (kind == MessageKind::Stroke) {
        m.line_without_path = std::make_shared<const std::string>("line without path\n");
    }
    m.kind = kind;
    m.sensor = sensor;
    m.t = t;
    return m;
}

proto::WatchRequest enable() {
    proto::WatchRequest w;
    w.enable = true;
    return w;
}

proto::WatchRequest watch_samples(std::optional<double> rate = std::nullopt) {
    proto::WatchRequest w = enable();
    w.samples = true;
    w.rate = rate;
    return w;
}

/// decide(), and taken() for what it takes, as the session does when its queue has room.
Verdict offer(WatchPolicy& policy, const OutboundMessage& m) {
    const Verdict v = policy.decide(m);
    if (v == Verdict::Take) {
        policy.taken(m);
    }
    return v;
}

/// The device times (ticks of 1/120 s) at which `policy` takes SAMPLEs of `sensor` sent at
/// 120 Hz for `ticks` ticks.
std::vector<int> taken_ticks(WatchPolicy& policy, int ticks, int sensor = 0) {
    std::vector<int> out;
    for (int k = 0; k < ticks; ++k) {
        if (offer(policy, message(MessageKind::Sample, sensor, k / 120.0)) == Verdict::Take) {
            out.push_back(k);
        }
    }
    return out;
}

TEST(WatchPolicy, WithoutWatchOnlyDeviceIsDelivered) {
    const WatchPolicy policy;
    EXPECT_EQ(policy.watch(), proto::Watch{});
    EXPECT_FALSE(policy.enabled());
    for (const MessageKind kind : kAllKinds) {
        for (const int sensor : {-1, 0, 7}) {
            EXPECT_EQ(policy.decide(message(kind, sensor)),
                      kind == MessageKind::Device ? Verdict::Take : Verdict::Ignore)
                << static_cast<int>(kind) << " sensor " << sensor;
        }
    }
}

TEST(WatchPolicy, EnabledWithDefaultsTakesEverythingButSamples) {
    WatchPolicy policy;
    policy.apply(enable());
    EXPECT_TRUE(policy.enabled());
    EXPECT_EQ(policy.decide(message(MessageKind::Sample)), Verdict::Ignore);
    EXPECT_EQ(policy.decide(message(MessageKind::Position)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::StrokeStart)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Stroke)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Gap)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Device)), Verdict::Take);
}

TEST(WatchPolicy, EachKindFollowsItsOwnField) {
    WatchPolicy policy;
    proto::WatchRequest w = enable();
    w.samples = true;
    w.positions = false;
    w.strokes = false;
    policy.apply(w);
    EXPECT_EQ(policy.decide(message(MessageKind::Sample)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Position)), Verdict::Ignore);
    EXPECT_EQ(policy.decide(message(MessageKind::StrokeStart)), Verdict::Ignore);
    EXPECT_EQ(policy.decide(message(MessageKind::Stroke)), Verdict::Ignore);
    // GAP has no field of its own: it goes with `enable`.
    EXPECT_EQ(policy.decide(message(MessageKind::Gap)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Device)), Verdict::Take);

    proto::WatchRequest flip;
    flip.samples = false;
    flip.positions = true;
    flip.strokes = true;
    policy.apply(flip);
    EXPECT_EQ(policy.decide(message(MessageKind::Sample)), Verdict::Ignore);
    EXPECT_EQ(policy.decide(message(MessageKind::Position)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::StrokeStart)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Stroke)), Verdict::Take);
}

TEST(WatchPolicy, SensorFilterAppliesToEveryKindButDevice) {
    WatchPolicy policy;
    proto::WatchRequest w = watch_samples();
    w.sensor = 2;
    policy.apply(w);
    for (const MessageKind kind : kAllKinds) {
        EXPECT_EQ(policy.decide(message(kind, 2)), Verdict::Take) << static_cast<int>(kind);
        // A message about no particular sensor is for every sensor's watcher.
        EXPECT_EQ(policy.decide(message(kind, -1)), Verdict::Take) << static_cast<int>(kind);
        EXPECT_EQ(policy.decide(message(kind, 3)),
                  kind == MessageKind::Device ? Verdict::Take : Verdict::Ignore)
            << static_cast<int>(kind);
    }
    proto::WatchRequest all;
    all.sensor = -1;
    policy.apply(all);
    for (const MessageKind kind : kAllKinds) {
        EXPECT_EQ(policy.decide(message(kind, 3)), Verdict::Take) << static_cast<int>(kind);
    }
}

TEST(WatchPolicy, DisableStopsAllButDeviceAndKeepsTheOtherFields) {
    WatchPolicy policy;
    proto::WatchRequest w = watch_samples(10.0);
    w.sensor = 1;
    w.path = false;
    policy.apply(w);
    proto::WatchRequest off;
    off.enable = false;
    policy.apply(off);
    EXPECT_FALSE(policy.enabled());
    for (const MessageKind kind : kAllKinds) {
        EXPECT_EQ(policy.decide(message(kind, 1)),
                  kind == MessageKind::Device ? Verdict::Take : Verdict::Ignore)
            << static_cast<int>(kind);
    }
    const proto::Watch expected{false, true, true, true, 1, 10.0, false};
    EXPECT_EQ(policy.watch(), expected);
    policy.apply(enable());
    EXPECT_EQ(policy.decide(message(MessageKind::Sample, 1)), Verdict::Take);
}

TEST(WatchPolicy, RequestChangesOnlyTheFieldsItNames) {
    WatchPolicy policy;
    proto::WatchRequest w;
    w.positions = false;
    w.rate = 5.0;
    policy.apply(w);
    proto::Watch expected;
    expected.positions = false;
    expected.rate = 5.0;
    EXPECT_EQ(policy.watch(), expected);
    policy.apply(proto::WatchRequest{});
    EXPECT_EQ(policy.watch(), expected);
    proto::WatchRequest v;
    v.strokes = false;
    v.path = false;
    policy.apply(v);
    expected.strokes = false;
    expected.path = false;
    EXPECT_EQ(policy.watch(), expected);
}

TEST(WatchPolicy, RateLimitsSamplesByDeviceTime) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    // 10 Hz of 120 Hz: every 12th sample, rounding never splits them (1/120 s steps).
    EXPECT_EQ(taken_ticks(policy, 37), (std::vector<int>{0, 12, 24, 36}));

    WatchPolicy every;
    every.apply(watch_samples(0.0));
    EXPECT_EQ(taken_ticks(every, 5), (std::vector<int>{0, 1, 2, 3, 4}));

    WatchPolicy full;
    full.apply(watch_samples(120.0));  // the sample rate itself: every one
    EXPECT_EQ(taken_ticks(full, 5), (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(WatchPolicy, SkippedIsNotIgnored) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.0)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.05)), Verdict::Skip);
    // A message about no particular sensor has a clock of its own.
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, -1, 0.05)), Verdict::Take);
    // Not watched at all: ignored (not skipped), whatever its time.
    proto::WatchRequest one;
    one.sensor = 3;
    policy.apply(one);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.06)), Verdict::Ignore);
}

TEST(WatchPolicy, RateLimitIsPerSensorAndPerKind) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 1.00)), Verdict::Take);
    // Another sensor, or POSITION of the same one, has its own clock.
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 1, 1.01)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Position, 0, 1.02)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 15, 1.02)), Verdict::Take);
    // ... and each is limited on its own.
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 1.03)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 1, 1.04)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Position, 0, 1.05)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 15, 1.06)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 1.10)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 1, 1.10)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 1, 1.11)), Verdict::Take);
    // Interleaved sensors at 120 Hz each: 10 Hz for each of them.
    WatchPolicy both;
    both.apply(watch_samples(10.0));
    std::vector<int> taken0;
    std::vector<int> taken1;
    for (int k = 0; k < 25; ++k) {
        if (offer(both, message(MessageKind::Sample, 0, k / 120.0)) == Verdict::Take) {
            taken0.push_back(k);
        }
        if (offer(both, message(MessageKind::Sample, 1, k / 120.0)) == Verdict::Take) {
            taken1.push_back(k);
        }
    }
    EXPECT_EQ(taken0, (std::vector<int>{0, 12, 24}));
    EXPECT_EQ(taken1, (std::vector<int>{0, 12, 24}));
}

TEST(WatchPolicy, OtherKindsAreNeverRateLimited) {
    WatchPolicy policy;
    proto::WatchRequest w = watch_samples(1.0);
    policy.apply(w);
    for (const MessageKind kind :
         {MessageKind::StrokeStart, MessageKind::Stroke, MessageKind::Gap, MessageKind::Device}) {
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(offer(policy, message(kind, 0, k * 0.01)), Verdict::Take)
                << static_cast<int>(kind);
        }
    }
    // ... nor do they count for the limit of SAMPLE.
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.02)), Verdict::Take);
}

TEST(WatchPolicy, OnlyWhatIsTakenCountsForTheRate) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    // The session dropped it (full queue): decide() alone changes nothing.
    EXPECT_EQ(policy.decide(message(MessageKind::Sample, 0, 0.0)), Verdict::Take);
    EXPECT_EQ(policy.decide(message(MessageKind::Sample, 0, 0.01)), Verdict::Take);
    policy.taken(message(MessageKind::Sample, 0, 0.01));
    EXPECT_EQ(policy.decide(message(MessageKind::Sample, 0, 0.05)), Verdict::Skip);
    EXPECT_EQ(policy.decide(message(MessageKind::Sample, 0, 0.11)), Verdict::Take);
}

TEST(WatchPolicy, DeviceTimeGoingBackIsTaken) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 100.0)), Verdict::Take);
    // A reconnect restarts the device clock: the next sample is not held back for 100 s.
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.5)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.55)), Verdict::Skip);
}

TEST(WatchPolicy, NewRateRestartsTheLimitTheSameRateDoesNot) {
    WatchPolicy policy;
    policy.apply(watch_samples(10.0));
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.0)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Position, 0, 0.0)), Verdict::Take);
    proto::WatchRequest same;
    same.rate = 10.0;
    policy.apply(same);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.05)), Verdict::Skip);
    proto::WatchRequest slower;
    slower.rate = 5.0;
    policy.apply(slower);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.06)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Position, 0, 0.06)), Verdict::Take);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.20)), Verdict::Skip);
    EXPECT_EQ(offer(policy, message(MessageKind::Sample, 0, 0.26)), Verdict::Take);
}

TEST(WatchPolicy, StrokeLineWithOrWithoutPath) {
    WatchPolicy policy;
    policy.apply(enable());
    const OutboundMessage stroke = message(MessageKind::Stroke);
    // The shared lines themselves, not copies.
    EXPECT_EQ(&policy.line(stroke), &stroke.line);
    proto::WatchRequest no_path;
    no_path.path = false;
    policy.apply(no_path);
    EXPECT_EQ(&policy.line(stroke), &stroke.line_without_path);
    // Only STROKE has a line without path; without one the full line goes.
    OutboundMessage bare = stroke;
    bare.line_without_path = nullptr;
    EXPECT_EQ(&policy.line(bare), &bare.line);
    for (const MessageKind kind : kAllKinds) {
        OutboundMessage m = message(kind);
        m.line_without_path = std::make_shared<const std::string>("other\n");
        EXPECT_EQ(&policy.line(m), kind == MessageKind::Stroke ? &m.line_without_path : &m.line)
            << static_cast<int>(kind);
    }
}

TEST(WatchPolicy, LossyKinds) {
    for (const MessageKind kind : kAllKinds) {
        EXPECT_EQ(is_lossy(kind), kind == MessageKind::Sample || kind == MessageKind::Position)
            << static_cast<int>(kind);
    }
}

}  // namespace
}  // namespace zstar::daemon
