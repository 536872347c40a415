// Held-out recordings for bench/accuracy.py: the project's simulator (with its sensor errors)
// through the fake stick's burst frames, as raw receiver bytes plus ground truth in the shared
// datasets' .truth.json layout, optionally with the pen put down in a new attitude before every
// stroke (tens of degrees: what self-calibration needs to see).
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "zstar/fake/stick_emulator.hpp"
#include "zstar/sim/stroke_simulator.hpp"

namespace {

using namespace zstar;

struct Options {
    std::string out_dir;
    std::string preset = "full";
    std::uint64_t seed = 9600;
    unsigned count = 4;
    unsigned strokes = 25;
    double reorient_deg = 40;
    std::vector<double> rest_s{0.8, 1.6};
    std::string prefix;
    bool sensor_errors = true;
    std::vector<double> distance_m;  ///< empty: the preset's
};

/// One recording: NAME.raw (burst bytes, 120 Hz, sensor 0) and NAME.truth.json.
void write_recording(const Options& o, unsigned index) {
    sim::SimConfig config;
    config.seed = o.seed + index;
    config.preset = o.preset == "replica" ? sim::Preset::Replica : sim::Preset::Full;
    sim::MotionParams motion = sim::preset_motion(config.preset);
    motion.reorient_max_deg = o.reorient_deg;
    motion.rest_before_s = {o.rest_s[0], o.rest_s[1]};
    motion.rest_after_s = {o.rest_s[0], o.rest_s[1]};
    if (!o.distance_m.empty()) {
        motion.distance_m = {o.distance_m[0], o.distance_m[1]};
    }
    config.motion = motion;
    config.max_strokes = o.strokes;
    config.sensor_errors = o.sensor_errors;
    auto simulator = std::make_shared<sim::StrokeSimulator>(config);

    fake::StickEmulator stick(fake::StickConfig{},
                              [simulator](unsigned) -> std::optional<fake::SensorSample> {
                                  const sim::SimSample s = simulator->next();
                                  return fake::SensorSample{s.counts, s.buttons};
                              });
    static_cast<void>(stick.on_host_bytes(std::vector<std::uint8_t>{'R', 'X', 0x00, 0x01}));
    std::vector<char> raw;
    // Until the last stroke is over and followed by 2 s of rest.
    while (true) {
        const auto& truth = simulator->strokes();
        const double t = static_cast<double>(simulator->samples_emitted()) / config.sample_rate_hz;
        if (truth.size() == o.strokes && t > truth.back().release_s + 2.0 &&
            t > truth.back().motion_end_s + 2.0) {
            break;
        }
        const auto bytes = stick.next_period();
        if (!bytes) {
            break;
        }
        raw.insert(raw.end(), bytes->begin(), bytes->end());
    }
    char name[64];
    std::snprintf(name,
                  sizeof name,
                  "%s-%03u",
                  o.prefix.empty() ? o.preset.c_str() : o.prefix.c_str(),
                  index);
    const std::string base = o.out_dir + "/" + name;
    std::ofstream(base + ".raw", std::ios::binary)
        .write(raw.data(), static_cast<std::streamsize>(raw.size()));

    nlohmann::json strokes = nlohmann::json::array();
    for (const sim::TruthStroke& s : simulator->strokes()) {
        strokes.push_back({{"dx", s.displacement_m[0]},
                           {"dy", s.displacement_m[1]},
                           {"distance", s.distance_m},
                           {"duration_s", s.motion_end_s - s.motion_start_s},
                           {"peak_lsb", s.peak_lsb},
                           {"motion_start_s", s.motion_start_s},
                           {"motion_end_s", s.motion_end_s},
                           {"press_s", s.press_s},
                           {"release_s", s.release_s}});
    }
    const nlohmann::json meta = {{"preset", o.preset},
                                 {"generator", "zstar-bench-recordings"},
                                 {"seed", config.seed},
                                 {"reorient_deg", o.reorient_deg},
                                 {"sensor_errors", o.sensor_errors},
                                 {"samples", simulator->samples_emitted()},
                                 {"strokes", strokes}};
    std::ofstream(base + ".truth.json") << meta.dump(1) << "\n";
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a set-up bug (CLI11 options) may terminate
int main(int argc, char** argv) {
    Options o;
    CLI::App app{
        "zstar-bench-recordings: simulated recordings (raw receiver bytes + .truth.json) for "
        "bench/accuracy.py --data",
        "zstar-bench-recordings"};
    app.add_option("out_dir", o.out_dir, "Folder to write into (must exist)")->required();
    app.add_option("--preset", o.preset, "replica or full")
        ->check(CLI::IsMember({"replica", "full"}));
    app.add_option("--seed", o.seed, "Seed of the first recording (the next ones count up)");
    app.add_option("--count", o.count, "Recordings")->check(CLI::Range(1U, 1000U));
    app.add_option("--strokes", o.strokes, "Strokes per recording")->check(CLI::Range(1U, 10000U));
    app.add_option("--reorient-deg",
                   o.reorient_deg,
                   "Before each stroke the pen is put down with roll and pitch ~ U(-D, D) (0: off)")
        ->check(CLI::Range(0.0, 80.0));
    app.add_option("--rest-s", o.rest_s, "Rest before and after each stroke ~ U(MIN, MAX) s")
        ->expected(2)
        ->check(CLI::Range(0.01, 60.0));
    app.add_option("--prefix", o.prefix, "File name prefix (default: the preset)");
    app.add_option(
           "--distance-m", o.distance_m, "Stroke length ~ U(MIN, MAX) m (default: the preset's)")
        ->expected(2)
        ->check(CLI::Range(0.0, 2.0));
    bool ideal = false;
    app.add_flag("--ideal-sensor", ideal, "No bias, scale or cross-axis error (the same strokes)");
    CLI11_PARSE(app, argc, argv);
    o.sensor_errors = !ideal;
    if (o.rest_s[0] > o.rest_s[1] || (!o.distance_m.empty() && o.distance_m[0] > o.distance_m[1])) {
        std::fprintf(stderr, "zstar-bench-recordings: MIN MAX with MIN <= MAX\n");
        return 2;
    }
    for (unsigned i = 0; i < o.count; ++i) {
        write_recording(o, i);
    }
    std::printf("wrote %u recordings to %s\n", o.count, o.out_dir.c_str());
    return 0;
}
