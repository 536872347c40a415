// Where the fake stick's data comes from: the stroke simulator, a constant pose, a fixed script,
// or a capture file replayed verbatim.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "zstar/fake/stick_emulator.hpp"
#include "zstar/sim/stroke_simulator.hpp"

namespace zstar::fake {

/// One zstar::sim::StrokeSimulator per sensor, created on first use with seed `config.seed +
/// sensor`, keeping no ground truth (it cannot be read through the source, and would grow for as
/// long as the source runs). With `sample_limit`, each sensor's stream ends after that many
/// samples. Copies of the returned function share the simulators (the stream continues, it does
/// not restart).
SampleSource simulated_source(const sim::SimConfig& config,
                              std::optional<std::uint64_t> sample_limit = std::nullopt);

/// The same sample for every sensor, forever or `sample_limit` samples per sensor. The default
/// is a board lying level at rest: (0, 0, +1 g = 63), no button.
SampleSource constant_source(SensorSample sample = SensorSample{{0, 0, 63}, 0},
                             std::optional<std::uint64_t> sample_limit = std::nullopt);

/// Plays `samples` once for each sensor independently (sensor i gets samples[0], [1], ...).
SampleSource sequence_source(std::vector<SensorSample> samples);

/// When the scheduled presses of button_schedule_source happen, in samples of each sensor.
struct ButtonSchedule {
    std::uint64_t start = 120;   ///< samples before the first press
    std::uint64_t hold = 60;     ///< samples a button stays pressed
    std::uint64_t release = 60;  ///< samples with no button before the next press
    unsigned buttons = 3;        ///< buttons 1..buttons in turn, then again from button 1
    bool repeat = true;          ///< false: one round, then no button any more
    /// A signal from the test: while set and false, no sample counts towards the schedule (no
    /// button is pressed); counting starts with the first sample after it turns true. Null: the
    /// schedule runs from the first sample.
    std::shared_ptr<std::atomic<bool>> armed;
};

/// `base` with its buttons replaced by a schedule: after `start` samples, button 1 is held for
/// `hold` samples, then released for `release`, then button 2, ... (each sensor on its own
/// count). The stick's Dialect::button_bits decide which status bit each button lands on, so a
/// test can check that a driver or the probe finds the mapping.
SampleSource button_schedule_source(SampleSource base, ButtonSchedule schedule = {});

/// What a capture (or raw dump) gives the fake to replay.
struct ReplayBytes {
    std::vector<std::uint8_t> bytes;  ///< the FromDevice bytes, in order
    /// Non-empty when the file's last record was cut short (a crash or a full disk while it was
    /// recorded): the complete records before it are replayed, and this says what was left out.
    std::string warning;
};

/// The FromDevice bytes of a capture (or the whole of a raw dump), for
/// StickEmulator::set_burst_bytes. Throws std::system_error (from driver::Capture::load) for a
/// file that is not a capture or is damaged before its last record.
ReplayBytes load_replay_bytes(const std::string& path);

}  // namespace zstar::fake
