// record_raw: the emulator's burst stream into memory, through the fault injector.
#include "zstar/fake/raw_recording.hpp"

#include <utility>

namespace zstar::fake {

RawRecording record_raw(SampleSource source,
                        const RawRecordingOptions& options,
                        const StickConfig& stick) {
    StickEmulator emulator(stick, std::move(source));
    const std::vector<std::uint8_t> start{static_cast<std::uint8_t>(options.mode16 ? 'r' : 'R'),
                                          'X',
                                          static_cast<std::uint8_t>(options.burst_mask >> 8U),
                                          static_cast<std::uint8_t>(options.burst_mask & 0xFFU)};
    static_cast<void>(emulator.on_host_bytes(start));
    const Faults& f = options.faults;
    const bool faulty = f.lost_frames > 0 || f.garbage > 0 || f.truncated > 0;
    FaultInjector injector(f);
    RawRecording out;
    if (options.max_periods) {
        out.bytes.reserve(*options.max_periods * (options.mode16 ? 68U : 44U));
    }
    while (!options.max_periods || out.periods < *options.max_periods) {
        auto period = emulator.next_period();
        if (!period) {
            break;
        }
        ++out.periods;
        if (!faulty) {
            out.bytes.insert(out.bytes.end(), period->begin(), period->end());
            continue;
        }
        for (const OutputChunk& chunk : injector.apply(*period, false)) {
            out.bytes.insert(out.bytes.end(), chunk.bytes.begin(), chunk.bytes.end());
        }
    }
    out.faults = injector.counts();
    return out;
}

}  // namespace zstar::fake
