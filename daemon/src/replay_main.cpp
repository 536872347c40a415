// zstar-replay: the stroke pipeline offline, over captures or raw receiver byte files, printing
// the JSON lines the daemon publishes. Results depend only on the bytes.
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/proto/codec.hpp"
#include "zstar/sensors.hpp"
#include "zstar/version.hpp"

#include "adapters.hpp"
#include "config.hpp"

namespace {

using namespace zstar;

/// Prints the pipeline's events as protocol lines on a buffered stdout. What is printed is what
/// the pipeline emits (PipelineConfig::emit_*, set from the flags); `path` follows emit_path.
class LinePrinter final : public core::EventSink {
public:
    LinePrinter(bool path, bool error_terms)
        : path_(path)
        , error_terms_(error_terms) {}
    void on_event(const core::Event& event) override {
        proto::Message message = daemon::to_message(event);
        if (auto* stroke = std::get_if<proto::Stroke>(&message)) {
            ++strokes_;
            if (!path_) {
                stroke->path.reset();
            }
        }
        std::string line = proto::encode(message);
        const auto* ended = std::get_if<core::StrokeEnded>(&event);
        if (error_terms_ && ended != nullptr && line.size() > 2 && line.ends_with("}\n")) {
            line.resize(line.size() - 2);
            line += ",\"error_terms\":" + unit_terms(ended->result.error_inputs) + "}\n";
        }
        std::fwrite(line.data(), 1, line.size(), stdout);
    }
    [[nodiscard]] std::uint64_t strokes() const noexcept { return strokes_; }

private:
    /// The error model's terms with every constant 1 (floor 0): the physical units that
    /// bench/fit_uncertainty.py fits the constants on. Not part of the protocol.
    static std::string unit_terms(const core::ErrorInputs& in) {
        core::ErrorModel unit;
        unit.noise = unit.quantisation = unit.rest_pin = unit.tilt = unit.interp = unit.posture =
            unit.drift = unit.scale = unit.weak = unit.boundary = unit.edge = unit.lost =
                unit.gaps = unit.reference = 1.0;
        unit.motion_in_rest = unit.short_rest = unit.saturation = unit.time_limit = 1.0;
        unit.floor_m = 0.0;
        const core::ErrorTerms e = core::error_terms(in, unit);
        std::ostringstream o;
        o.precision(9);
        o << "{\"noise\":" << e.noise << ",\"quantisation\":" << e.quantisation
          << ",\"rest_pin\":" << e.rest_pin << ",\"tilt\":" << e.tilt << ",\"interp\":" << e.interp
          << ",\"posture\":" << e.posture << ",\"drift\":" << e.drift << ",\"scale\":" << e.scale
          << ",\"weak\":" << e.weak << ",\"boundary\":" << e.boundary << ",\"edge\":" << e.edge
          << ",\"lost\":" << e.lost << ",\"gaps\":" << e.gaps << ",\"faults\":" << e.faults
          << ",\"reference\":" << e.reference
          << ",\"peak_lsb\":" << in.peak_accel_mps2 / in.lsb_mps2 << "}";
        return o.str();
    }

    bool path_;
    bool error_terms_;
    std::uint64_t strokes_ = 0;
};

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a set-up bug (CLI11 options) may terminate
int main(int argc, char** argv) {
    std::vector<std::string> files;
    std::string method = "default";
    std::string config_path;
    bool samples = false;
    bool positions = false;
    bool no_path = false;
    bool mode16 = false;
    bool stats = false;
    bool strict = false;
    bool error_terms = false;
    CLI::App app{
        "zstar-replay: run the stroke pipeline over captures or raw ZSTAR3 receiver byte files "
        "and\n"
        "print the daemon's JSON lines (STROKE_START, STROKE, GAP; SAMPLE and POSITION on "
        "request).\n"
        "Times are device seconds since the first sample of each file; lengths in metres.",
        "zstar-replay"};
    app.set_version_flag("--version", std::string("zstar-replay ") + zstar::kRelease);
    app.add_option("files", files, "Capture (.cap) or raw receiver byte files")
        ->required()
        ->check(CLI::ExistingFile);
    app.add_option(
           "-m,--method", method, "Stroke method: default (best) or thesis (as the 2010 thesis)")
        ->check(CLI::IsMember({"default", "thesis"}));
    app.add_option("-c,--config",
                   config_path,
                   "Configuration file ([pipeline], [default], [thesis] sections)")
        ->check(CLI::ExistingFile);
    app.add_flag("--samples", samples, "Also print a SAMPLE line per sample");
    app.add_flag(
        "--positions", positions, "Also print the provisional POSITION lines during strokes");
    app.add_flag("--no-path", no_path, "Leave the trajectory out of STROKE lines");
    app.add_flag("--mode16",
                 mode16,
                 "Raw files are in the 16-bit layout's calibration (captures say it themselves)");
    app.add_flag("--stats", stats, "Print per-file counters on stderr");
    app.add_flag("--strict",
                 strict,
                 "A capture whose last record is cut short is an error (default: warn and use "
                 "the complete records before it)");
    app.add_flag("--error-terms",
                 error_terms,
                 "Add the error model's terms in physical units (every constant 1) to STROKE "
                 "lines as \"error_terms\" (for fitting the constants; not protocol)");
    CLI11_PARSE(app, argc, argv);

    core::PipelineConfig config;
    try {
        if (!config_path.empty()) {
            daemon::apply_pipeline_config(daemon::ConfigFile::load(config_path), config);
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "zstar-replay: %s\n", e.what());
        return 78;  // EX_CONFIG
    }
    // The command line wins over the file for the method.
    if (app.count("--method") > 0 || config_path.empty()) {
        config.method = method == "thesis" ? core::Method::Thesis : core::Method::Default;
    }
    config.emit_samples = samples;
    config.emit_positions = positions;
    config.emit_path = !no_path && config.emit_path;

    static char buffer[1 << 16];
    std::setvbuf(stdout, buffer, _IOFBF, sizeof buffer);

    int status = 0;
    for (const auto& path : files) {
        driver::ReceiverConfig receiver;
        receiver.mode16 = mode16;
        driver::CaptureDecoder decoder(receiver);
        core::Pipeline pipeline(config);
        LinePrinter printer(config.emit_path, error_terms);
        daemon::PipelineFeeder feeder(pipeline, printer);
        // A raw file is streamed through the decoder (holding an hour of it in memory cost a
        // page fault per 4 KiB); a capture, or anything else, is loaded and checked whole.
        bool streamed = false;
        try {
            streamed = decoder.decode_raw_file(path, feeder);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "zstar-replay: %s\n", e.what());
            status = 1;
            continue;
        }
        if (!streamed) {
            driver::Capture capture;
            try {
                capture = driver::Capture::load(
                    path, strict ? driver::TailPolicy::Strict : driver::TailPolicy::Accept);
            } catch (const std::exception& e) {
                std::fprintf(stderr, "zstar-replay: %s\n", e.what());
                status = 1;
                continue;
            }
            if (capture.truncated_tail) {
                // A recording cut by a crash or a full disk: use what is whole, say what is not.
                std::fprintf(stderr,
                             "zstar-replay: warning: %s\n",
                             capture.truncation_warning(path).c_str());
            }
            decoder.decode(capture, feeder);
        }
        pipeline.flush(printer);
        if (stats) {
            const auto& f = decoder.framer_stats();
            const auto& d = decoder.decoder_stats();
            std::fprintf(
                stderr,
                "%s: %llu frames, %llu samples, %llu lost, %llu bytes discarded, %llu strokes\n",
                path.c_str(),
                static_cast<unsigned long long>(d.frames),
                static_cast<unsigned long long>(d.samples),
                static_cast<unsigned long long>(d.lost_samples),
                static_cast<unsigned long long>(f.bytes_discarded),
                static_cast<unsigned long long>(printer.strokes()));
            for (std::uint8_t sensor = 0; sensor < kMaxSensors; ++sensor) {
                const core::SelfCalibrator* sc = pipeline.self_calibrator(sensor);
                if (sc == nullptr) {
                    continue;
                }
                const core::SelfCalibrationReport& r = sc->report();
                std::fprintf(
                    stderr,
                    "%s: sensor %u self-calibration %s%s: %zu rests (%zu rejected), "
                    "spread %.1f deg, |a|-1 RMS %.1f mg -> %.1f mg (held out %.1f mg), "
                    "confidence %.2f, %u of 9 determined, %llu switches\n",
                    path.c_str(),
                    static_cast<unsigned>(sensor),
                    std::string(core::to_string(r.state)).c_str(),
                    r.engaged
                        ? (pipeline.applies_self_calibration() ? " (applied)" : " (not applied)")
                        : "",
                    r.rests,
                    r.rejected,
                    r.spread_deg,
                    1e3 * r.before_g,
                    1e3 * r.after_g,
                    1e3 * r.heldout_g,
                    r.confidence,
                    r.determined,
                    static_cast<unsigned long long>(pipeline.stats().calibration_switches));
            }
        }
    }
    std::fflush(stdout);
    return status;
}
