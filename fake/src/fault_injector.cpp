// FaultInjector: the burst stream's faults, applied frame by frame from a seeded generator.
#include "zstar/fake/fault_injector.hpp"

#include <span>
#include <utility>

#include "zstar/fake/stick_emulator.hpp"

namespace zstar::fake {

FaultInjector::FaultInjector(const Faults& faults)
    : faults_(faults)
    , rng_(faults.seed) {}

void FaultInjector::set(const Faults& faults) {
    faults_ = faults;
    rng_.seed(faults.seed);
}

double FaultInjector::uniform() {
    return std::uniform_real_distribution<double>(0.0, 1.0)(rng_);
}

std::vector<OutputChunk> FaultInjector::apply(const std::vector<std::uint8_t>& period,
                                              bool queue_overflow) {
    std::vector<OutputChunk> out;
    for (std::vector<std::uint8_t>& chunk : split_before_frames(std::span(period))) {
        if (chunk.front() != '[') {
            out.push_back(OutputChunk{std::move(chunk), false});  // async answers, non-frames
            continue;
        }
        // The draws happen in a fixed order per frame, so that one seed gives one scenario.
        if (queue_overflow || (faults_.lost_frames > 0 && uniform() < faults_.lost_frames)) {
            ++counts_.frames_dropped;
            continue;
        }
        if (faults_.garbage > 0 && uniform() < faults_.garbage) {
            std::vector<std::uint8_t> junk(std::uniform_int_distribution<std::size_t>(1, 40)(rng_));
            for (std::uint8_t& b : junk) {
                b = static_cast<std::uint8_t>(
                    std::uniform_int_distribution<unsigned>(0, 255)(rng_));
            }
            ++counts_.garbage_bursts;
            out.push_back(OutputChunk{std::move(junk), false});
        }
        if (faults_.truncated > 0 && chunk.size() > 1 && uniform() < faults_.truncated) {
            chunk.resize(std::uniform_int_distribution<std::size_t>(1, chunk.size() - 1)(rng_));
            ++counts_.frames_truncated;
        }
        out.push_back(OutputChunk{std::move(chunk), true});
    }
    return out;
}

}  // namespace zstar::fake
