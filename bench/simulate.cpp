// zstar-simulate: held-out recordings from the C++ stroke simulator. Each recording is the raw
// receiver bytes of the stick emulator's burst stream (what zstar-replay FILE.raw reads, as in the
// shared datasets) and a truth file in the shared datasets' format (what shared/sim/score.py and
// bench/accuracy.py --data DIR read), with the stroke shapes and rotation profiles of
// docs/algorithm.md 6.2 on request.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "zstar/fake/raw_recording.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/sim/stroke_simulator.hpp"
#include "zstar/version.hpp"

namespace {

using namespace zstar;

/// Rest recorded after the last stroke's motion end or release, whichever is later: more than the
/// default method's post-release rest (0.6 s), so that every stroke is solved.
constexpr double kTailS = 1.0;

/// "all" (every shape, equal weights), or NAME[=WEIGHT],...: the shapes named get their weight
/// (1 without one), the others 0. Throws std::invalid_argument saying what is wrong.
sim::ShapeMix parse_shapes(const std::string& text) {
    sim::ShapeMix mix{0, 0, 0, 0, 0};
    if (text == "all") {
        for (const auto shape : sim::kStrokeShapes) {
            mix.weight(shape) = 1;
        }
        return mix;
    }
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        const std::string item = text.substr(at, comma - at);
        at = comma + 1;
        const std::size_t eq = item.find('=');
        const std::string key = item.substr(0, eq);
        double weight = 1;
        if (eq != std::string::npos) {
            std::size_t used = 0;
            try {
                weight = std::stod(item.substr(eq + 1), &used);
            } catch (const std::exception&) {
                used = 0;
            }
            if (used == 0 || used != item.size() - eq - 1 || !std::isfinite(weight) || weight < 0) {
                throw std::invalid_argument("bad weight in '" + item + "'");
            }
        }
        const auto* found = std::find_if(sim::kStrokeShapes.begin(),
                                         sim::kStrokeShapes.end(),
                                         [&](auto s) { return sim::name(s) == key; });
        if (found == sim::kStrokeShapes.end()) {
            throw std::invalid_argument("unknown shape '" + key +
                                        "' (minimum_jerk, fast_start, slow_start, "
                                        "two_submovements, bowed, or all)");
        }
        mix.weight(*found) = weight;
    }
    if (!(mix.total() > 0)) {
        throw std::invalid_argument("the shape weights add up to 0");
    }
    return mix;
}

/// "preset": unset (the preset's rule); "mix": every profile with equal weights; a profile's
/// name: that one only.
std::optional<sim::RotationMix> parse_rotation(const std::string& text) {
    if (text == "preset") {
        return std::nullopt;
    }
    sim::RotationMix mix;
    for (const auto profile : sim::kRotationProfiles) {
        if (text == "mix" || sim::name(profile) == text) {
            mix.weight(profile) = 1;
        }
    }
    return mix;
}

struct Options {
    std::string out;
    std::string preset = "full";
    std::uint64_t seed_base = 0;
    unsigned count = 1;
    unsigned strokes = 25;
    std::string shapes;
    std::string rotation = "preset";
    std::optional<double> rotation_sigma_deg;
    bool mode16 = false;
    double drop = 0;
    double garbage = 0;
    std::string prefix;
    double reorient_deg = 0;         ///< the pen put down in a new attitude before each stroke
    std::vector<double> rest_s;      ///< rest before and after each stroke, MIN MAX (empty: preset)
    std::vector<double> distance_m;  ///< stroke length, MIN MAX (empty: the preset's)
    bool ideal_sensor = false;       ///< no bias, scale or cross-axis error
};

nlohmann::ordered_json truth_json(const Options& opt,
                                  const sim::SimConfig& config,
                                  const std::vector<sim::TruthStroke>& strokes,
                                  std::uint64_t samples,
                                  const fake::RawRecording& recording) {
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const sim::TruthStroke& s : strokes) {
        nlohmann::ordered_json j;
        j["dx"] = s.displacement_m[0];
        j["dy"] = s.displacement_m[1];
        j["distance"] = s.distance_m;
        j["duration_s"] = s.motion_end_s - s.motion_start_s;
        j["peak_lsb"] = s.peak_lsb;
        j["motion_start_s"] = s.motion_start_s;
        j["motion_end_s"] = s.motion_end_s;
        j["press_s"] = s.press_s;
        j["release_s"] = s.release_s;
        j["shape"] = std::string(sim::name(s.shape));
        j["rotation"] = std::string(sim::name(s.rotation));
        list.push_back(std::move(j));
    }
    nlohmann::ordered_json meta;
    meta["preset"] = opt.preset;
    meta["strokes"] = std::move(list);
    meta["samples"] = samples;
    // Sample k is at exactly k / rate on the receiver's clock (the emulator's timestamps), so the
    // truth's times are already in the receiver's time base.
    meta["host_rate_hz"] = config.sample_rate_hz;
    meta["frames_dropped"] = recording.faults.frames_dropped;
    meta["mode16"] = opt.mode16;
    meta["garbage"] = opt.garbage;
    meta["drop"] = opt.drop;
    meta["seed"] = config.seed;
    meta["reorient_deg"] = opt.reorient_deg;
    meta["sensor_errors"] = !opt.ideal_sensor;
    meta["generator"] = std::string("zstar-simulate ") + zstar::kRelease;
    return meta;
}

void write_file(const std::filesystem::path& path, const void* data, std::size_t size) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
        throw std::system_error(std::make_error_code(std::errc::io_error),
                                "cannot write " + path.string());
    }
}

/// One recording: simulate `opt.strokes` strokes and the rest after them, frame them, write both
/// files. Returns the line to print.
std::string make_one(const Options& opt, const sim::SimConfig& config, unsigned index) {
    sim::StrokeSimulator simulator(config);
    const fake::StickConfig stick;
    std::vector<fake::SensorSample> samples;
    double end_s = std::numeric_limits<double>::infinity();
    for (;;) {
        if (simulator.strokes().size() >= opt.strokes) {
            const sim::TruthStroke& last = simulator.strokes().back();
            end_s = std::max(last.motion_end_s, last.release_s) + kTailS;
        }
        const double t = static_cast<double>(samples.size()) / config.sample_rate_hz;
        if (t >= end_s && samples.size() % stick.samples_per_frame == 0) {
            break;
        }
        const sim::SimSample s = simulator.next();
        samples.push_back(fake::SensorSample{s.counts, s.buttons});
    }
    const std::uint64_t n = samples.size();

    fake::RawRecordingOptions ro;
    ro.mode16 = opt.mode16;
    ro.faults.lost_frames = opt.drop;
    ro.faults.garbage = opt.garbage;
    ro.faults.seed = config.seed;
    const fake::RawRecording recording =
        fake::record_raw(fake::sequence_source(std::move(samples)), ro, stick);

    char stem[32];
    std::snprintf(stem, sizeof stem, "-%03u", index);
    const std::string name = (opt.prefix.empty() ? opt.preset : opt.prefix) + stem;
    const std::filesystem::path dir(opt.out);
    write_file(dir / (name + ".raw"), recording.bytes.data(), recording.bytes.size());
    const std::string truth =
        truth_json(opt, config, simulator.strokes(), n, recording).dump(1) + "\n";
    write_file(dir / (name + ".truth.json"), truth.data(), truth.size());
    return name + ": " + std::to_string(n) + " samples, " +
           std::to_string(simulator.strokes().size()) + " strokes, " +
           std::to_string(recording.faults.frames_dropped) + " frames dropped, seed " +
           std::to_string(config.seed);
}

int run(int argc, char** argv) {
    Options opt;
    CLI::App app{
        "zstar-simulate: held-out recordings from the stroke simulator, as raw receiver bytes\n"
        "(DIR/NAME-000.raw, what zstar-replay reads) with their ground truth\n"
        "(DIR/NAME-000.truth.json, what bench/accuracy.py --data DIR and shared/sim/score.py "
        "read)"};
    app.set_version_flag("--version", std::string("zstar-simulate ") + zstar::kRelease);
    app.add_option("--out", opt.out, "Folder for the recordings (created if missing)")->required();
    app.add_option("--preset", opt.preset, "Motion preset")
        ->capture_default_str()
        ->check(CLI::IsMember({"full", "replica"}));
    app.add_option("--seed-base", opt.seed_base, "Seed of the first recording; the next +1 each")
        ->capture_default_str();
    app.add_option("--count", opt.count, "Recordings to write")
        ->capture_default_str()
        ->check(CLI::Range(1U, 1000U));
    app.add_option("--strokes", opt.strokes, "Strokes in each recording")
        ->capture_default_str()
        ->check(CLI::Range(1U, 100000U));
    app.add_option("--shapes",
                   opt.shapes,
                   "Stroke shapes drawn: all, or NAME[=WEIGHT],... of minimum_jerk, fast_start, "
                   "slow_start, two_submovements, bowed (unnamed ones: weight 0; default: "
                   "minimum_jerk only, the preset's)");
    app.add_option("--rotation",
                   opt.rotation,
                   "Rotation profile: preset (half shifted, half in step), in_step, shifted, "
                   "linear, early, late, or mix (all five equally)")
        ->check(CLI::IsMember({"preset", "in_step", "shifted", "linear", "early", "late", "mix"}));
    app.add_option("--rotation-sigma-deg",
                   opt.rotation_sigma_deg,
                   "Per-stroke rotation sigma per axis, degrees (default: the preset's, 1 or 2)")
        ->check(CLI::Range(0.0, 45.0));
    app.add_flag("--mode16",
                 opt.mode16,
                 "16-bit frame layout (replay with zstar-replay --mode16; accuracy.py does so for "
                 "folders whose name contains mode16)");
    app.add_option("--drop", opt.drop, "Probability that a radio frame is lost")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--garbage", opt.garbage, "Probability of random bytes before a frame")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--prefix", opt.prefix, "File name prefix (default: the preset's name)");
    app.add_option("--reorient-deg",
                   opt.reorient_deg,
                   "Before each stroke the pen is put down with roll and pitch ~ U(-D, D) degrees "
                   "(self-calibration needs rests in many attitudes; 0: off)")
        ->check(CLI::Range(0.0, 80.0));
    app.add_option("--rest-s", opt.rest_s, "Rest before and after each stroke ~ U(MIN, MAX) s")
        ->expected(2)
        ->check(CLI::Range(0.01, 60.0));
    app.add_option(
           "--distance-m", opt.distance_m, "Stroke length ~ U(MIN, MAX) m (default: the preset's)")
        ->expected(2)
        ->check(CLI::Range(0.0, 2.0));
    app.add_flag("--ideal-sensor",
                 opt.ideal_sensor,
                 "No bias, scale or cross-axis error (the same strokes otherwise)");
    CLI11_PARSE(app, argc, argv);
    if ((!opt.rest_s.empty() && opt.rest_s[0] > opt.rest_s[1]) ||
        (!opt.distance_m.empty() && opt.distance_m[0] > opt.distance_m[1])) {
        std::fprintf(stderr,
                     "zstar-simulate: --rest-s and --distance-m take MIN MAX, MIN <= MAX\n");
        return 2;
    }

    sim::ShapeMix shapes;
    try {
        if (!opt.shapes.empty()) {
            shapes = parse_shapes(opt.shapes);
        }
    } catch (const std::invalid_argument& e) {
        std::fprintf(stderr, "zstar-simulate: --shapes: %s\n", e.what());
        return 2;
    }
    try {
        std::filesystem::create_directories(opt.out);
        const sim::Preset preset = opt.preset == "full" ? sim::Preset::Full : sim::Preset::Replica;
        for (unsigned i = 0; i < opt.count; ++i) {
            sim::SimConfig config;
            config.preset = preset;
            config.seed = opt.seed_base + i;
            config.max_strokes = opt.strokes;
            sim::MotionParams motion = sim::preset_motion(preset);
            motion.shapes = shapes;
            motion.rotation_mix = parse_rotation(opt.rotation);
            if (opt.rotation_sigma_deg) {
                motion.rotation_sigma_deg = *opt.rotation_sigma_deg;
            }
            motion.reorient_max_deg = opt.reorient_deg;
            if (!opt.rest_s.empty()) {
                motion.rest_before_s = {opt.rest_s[0], opt.rest_s[1]};
                motion.rest_after_s = {opt.rest_s[0], opt.rest_s[1]};
            }
            if (!opt.distance_m.empty()) {
                motion.distance_m = {opt.distance_m[0], opt.distance_m[1]};
            }
            config.motion = motion;
            config.sensor_errors = !opt.ideal_sensor;
            std::printf("zstar-simulate: %s\n", make_one(opt, config, i).c_str());
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "zstar-simulate: %s\n", e.what());
        return 1;
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "zstar-simulate: %s\n", e.what());
    } catch (...) {
        std::fprintf(stderr, "zstar-simulate: unknown error\n");
    }
    return 1;
}
