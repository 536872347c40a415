// Sans-I/O fault injection for the fake stick's burst stream: lost, damaged and garbled frames
// drawn from a seeded generator, so that a fault scenario is reproducible and testable without a
// pty. PtyStick runs every radio period through one; the pacing and the pty stay there.
#pragma once

#include <chrono>
#include <cstdint>
#include <random>
#include <vector>

namespace zstar::fake {

/// Faults injected into the burst stream, drawn from a seeded generator (reproducible).
struct Faults {
    double lost_frames = 0;  ///< probability that a frame is not sent
    double garbage = 0;      ///< probability of 1..40 random bytes before a frame
    double truncated = 0;    ///< probability that a frame is cut short
    bool slow_drip = false;  ///< write one byte per write() call, drip_interval apart (PtyStick)
    std::chrono::microseconds drip_interval{500};
    std::uint64_t seed = 1;
};

/// A piece of output: a burst frame (as sent, perhaps cut short) or other bytes (an async
/// answer, replayed non-frame bytes, injected garbage).
struct OutputChunk {
    std::vector<std::uint8_t> bytes;
    bool frame = false;  ///< counts as a frame sent once written whole
};

struct FaultCounts {
    std::uint64_t frames_dropped = 0;    ///< lost on purpose, or because the queue overflowed
    std::uint64_t frames_truncated = 0;  ///< sent cut short
    std::uint64_t garbage_bursts = 0;    ///< runs of random bytes put before a frame
};

class FaultInjector {
public:
    explicit FaultInjector(const Faults& faults = {});

    /// New faults, and the generator restarted from their seed.
    void set(const Faults& faults);
    [[nodiscard]] const Faults& faults() const noexcept { return faults_; }
    [[nodiscard]] const FaultCounts& counts() const noexcept { return counts_; }

    /// One radio period's bytes (StickEmulator::next_period), split before each frame, with the
    /// faults applied to the frames; everything else passes unchanged and in order.
    /// `queue_overflow`: the host has not read for so long that the stick's FIFO is full, so this
    /// period's frames are lost (counted as dropped) whatever the faults say.
    [[nodiscard]] std::vector<OutputChunk> apply(const std::vector<std::uint8_t>& period,
                                                 bool queue_overflow);

private:
    double uniform();

    Faults faults_;
    std::mt19937_64 rng_;
    FaultCounts counts_;
};

}  // namespace zstar::fake
