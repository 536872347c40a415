// Replay throughput benchmark: a simulated one-hour recording (120 Hz, one sensor, strokes with
// the button) decoded and run through the stroke pipeline with paths off, on one core.
// Prints samples per second for the parser alone and for the whole chain, and peak memory.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include <sys/resource.h>

#include <CLI/CLI.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/version.hpp"

#include "adapters.hpp"

namespace {

using namespace zstar;
using Clock = std::chrono::steady_clock;

std::vector<std::byte> make_recording(double seconds, std::uint64_t seed, bool full) {
    sim::SimConfig sc;
    sc.seed = seed;
    sc.preset = full ? sim::Preset::Full : sim::Preset::Replica;
    fake::StickEmulator stick(fake::StickConfig{}, fake::simulated_source(sc));
    static_cast<void>(stick.on_host_bytes(std::vector<std::uint8_t>{'R', 'X', 0x00, 0x01}));
    std::vector<std::byte> out;
    const auto periods = static_cast<std::uint64_t>(seconds * 30.0);
    out.reserve(periods * 44);
    for (std::uint64_t i = 0; i < periods; ++i) {
        const auto bytes = stick.next_period();
        if (!bytes) {
            break;
        }
        for (auto b : *bytes) {
            out.push_back(static_cast<std::byte>(b));
        }
    }
    return out;
}

struct NullSampleSink final : driver::SampleSink {
    std::uint64_t samples = 0;
    void on_sample(const driver::Sample&) override { ++samples; }
    void on_gap(const driver::Gap&) override {}
};

struct CountingEvents final : core::EventSink {
    std::uint64_t strokes = 0;
    void on_event(const core::Event& e) override {
        strokes += std::holds_alternative<core::StrokeEnded>(e) ? 1U : 0U;
    }
};

double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a bench: std::terminate prints what failed
int main(int argc, char** argv) {
    double hours = 1.0;
    std::uint64_t seed = 1;
    int repeats = 3;
    std::string write_path;
    std::string method = "default";
    CLI::App app{
        "zstar-bench-throughput: replay throughput of parser + pipeline on a simulated recording"};
    app.set_version_flag("--version", std::string("zstar-bench-throughput ") + zstar::kRelease);
    app.add_option("--hours", hours, "Length of the simulated recording");
    app.add_option("--seed", seed, "Simulator seed");
    app.add_option("--repeats", repeats, "Timed runs (the best is reported)");
    app.add_option("--method", method, "default or thesis")
        ->check(CLI::IsMember({"default", "thesis"}));
    app.add_option(
        "--write", write_path, "Also write the recording as a raw file (for zstar-replay)");
    CLI11_PARSE(app, argc, argv);

    const auto t_gen = Clock::now();
    const std::vector<std::byte> bytes = make_recording(hours * 3600.0, seed, true);
    std::printf("recording: %.2f h simulated, %.1f MB of receiver bytes, generated in %.2f s\n",
                hours,
                static_cast<double>(bytes.size()) / 1e6,
                seconds_since(t_gen));
    if (!write_path.empty()) {
        std::ofstream(write_path, std::ios::binary)
            .write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
    }
    const driver::Capture capture = driver::Capture::parse(bytes, "simulated");

    double best_parse = 1e9;
    double best_all = 1e9;
    std::uint64_t samples = 0;
    std::uint64_t strokes = 0;
    for (int r = 0; r < repeats; ++r) {
        {
            driver::CaptureDecoder decoder(driver::ReceiverConfig{});
            NullSampleSink sink;
            const auto t0 = Clock::now();
            decoder.decode(capture, sink);
            best_parse = std::min(best_parse, seconds_since(t0));
            samples = sink.samples;
        }
        {
            core::PipelineConfig pc;
            pc.method = method == "thesis" ? core::Method::Thesis : core::Method::Default;
            pc.emit_samples = false;
            pc.emit_positions = false;
            pc.emit_path = false;
            core::Pipeline pipeline(pc);
            CountingEvents events;
            daemon::PipelineFeeder feeder(pipeline, events);
            driver::CaptureDecoder decoder(driver::ReceiverConfig{});
            const auto t0 = Clock::now();
            decoder.decode(capture, feeder);
            pipeline.flush(events);
            best_all = std::min(best_all, seconds_since(t0));
            strokes = events.strokes;
        }
    }
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    std::printf("samples: %llu, strokes: %llu (method %s, paths off)\n",
                static_cast<unsigned long long>(samples),
                static_cast<unsigned long long>(strokes),
                method.c_str());
    std::printf("parser + decoder:          %8.2f M samples/s  (%.3f s, %.0f MB/s)\n",
                static_cast<double>(samples) / best_parse / 1e6,
                best_parse,
                static_cast<double>(bytes.size()) / best_parse / 1e6);
    std::printf("parser + decoder + pipeline: %6.2f M samples/s  (%.3f s)\n",
                static_cast<double>(samples) / best_all / 1e6,
                best_all);
    std::printf("peak RSS: %.1f MiB (including the recording held in memory: %.1f MiB)\n",
                static_cast<double>(usage.ru_maxrss) / 1024.0,
                static_cast<double>(bytes.size()) / 1048576.0);
    return 0;
}
