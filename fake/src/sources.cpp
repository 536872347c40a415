// SampleSource factories and the replay loader.
#include "zstar/fake/sources.hpp"

#include <cstddef>
#include <map>
#include <memory>
#include <utility>

#include "zstar/driver/capture.hpp"

namespace zstar::fake {

namespace {

/// Per-sensor sample counters against an optional limit; shared by copies of a source.
class SampleBudget {
public:
    explicit SampleBudget(std::optional<std::uint64_t> limit)
        : limit_(limit) {}

    /// Takes one sample of `sensor`'s budget; false once the budget is used up.
    bool take(unsigned sensor) {
        std::uint64_t& used = used_[sensor];
        if (limit_ && used >= *limit_) {
            return false;
        }
        ++used;
        return true;
    }

private:
    std::optional<std::uint64_t> limit_;
    std::map<unsigned, std::uint64_t> used_;
};

}  // namespace

SampleSource simulated_source(const sim::SimConfig& config,
                              std::optional<std::uint64_t> sample_limit) {
    struct State {
        sim::SimConfig config;
        SampleBudget budget;
        std::map<unsigned, sim::StrokeSimulator> simulators;
    };
    auto state = std::make_shared<State>(State{config, SampleBudget(sample_limit), {}});
    return [state](unsigned sensor) -> std::optional<SensorSample> {
        if (!state->budget.take(sensor)) {
            return std::nullopt;
        }
        auto it = state->simulators.find(sensor);
        if (it == state->simulators.end()) {
            sim::SimConfig per_sensor = state->config;
            per_sensor.seed = state->config.seed + sensor;
            per_sensor.truth_kept = 0;  // nothing reads it through a source; it would only grow
            it = state->simulators.emplace(sensor, sim::StrokeSimulator(per_sensor)).first;
        }
        const sim::SimSample s = it->second.next();
        return SensorSample{s.counts, s.buttons};
    };
}

SampleSource constant_source(SensorSample sample, std::optional<std::uint64_t> sample_limit) {
    auto budget = std::make_shared<SampleBudget>(sample_limit);
    return [sample, budget](unsigned sensor) -> std::optional<SensorSample> {
        if (!budget->take(sensor)) {
            return std::nullopt;
        }
        return sample;
    };
}

SampleSource sequence_source(std::vector<SensorSample> samples) {
    struct State {
        std::vector<SensorSample> samples;
        std::map<unsigned, std::size_t> next;
    };
    auto state = std::make_shared<State>(State{std::move(samples), {}});
    return [state](unsigned sensor) -> std::optional<SensorSample> {
        std::size_t& next = state->next[sensor];
        if (next >= state->samples.size()) {
            return std::nullopt;
        }
        return state->samples[next++];
    };
}

SampleSource button_schedule_source(SampleSource base, ButtonSchedule schedule) {
    struct State {
        SampleSource base;
        ButtonSchedule schedule;
        std::map<unsigned, std::uint64_t> count;
    };
    auto state = std::make_shared<State>(State{std::move(base), schedule, {}});
    return [state](unsigned sensor) -> std::optional<SensorSample> {
        std::optional<SensorSample> s = state->base ? state->base(sensor) : std::nullopt;
        if (!s) {
            return std::nullopt;
        }
        const ButtonSchedule& sc = state->schedule;
        s->buttons = 0;
        if (sc.armed && !sc.armed->load()) {
            return s;
        }
        const std::uint64_t n = state->count[sensor]++;
        const std::uint64_t cycle = sc.hold + sc.release;
        if (n >= sc.start && cycle > 0 && sc.buttons > 0) {
            const std::uint64_t k = (n - sc.start) / cycle;
            if ((sc.repeat || k < sc.buttons) && (n - sc.start) % cycle < sc.hold) {
                s->buttons = static_cast<std::uint8_t>(1U << (k % sc.buttons));
            }
        }
        return s;
    };
}

ReplayBytes load_replay_bytes(const std::string& path) {
    const driver::Capture capture = driver::Capture::load(path, driver::TailPolicy::Accept);
    ReplayBytes out;
    for (const driver::CaptureRecord& record : capture.records) {
        if (record.direction != driver::Direction::FromDevice) {
            continue;
        }
        for (const std::byte b : record.bytes) {
            out.bytes.push_back(std::to_integer<std::uint8_t>(b));
        }
    }
    out.warning = capture.truncation_warning(path);
    return out;
}

}  // namespace zstar::fake
