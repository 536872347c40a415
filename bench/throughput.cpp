// Replay throughput benchmark: a simulated one-hour recording (120 Hz, one sensor, strokes with
// the button) decoded and run through the stroke pipeline with paths off, on one core.
// Prints samples per second for the parser alone, for the whole chain in this process, and for
// zstar-replay as a whole process on the same recording (start, read, decode, pipeline, JSON to
// /dev/null), by CPU time (user + system) and by wall time, and peak memory.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/raw_recording.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/version.hpp"

#include "adapters.hpp"

namespace {

using namespace zstar;
using Clock = std::chrono::steady_clock;

std::vector<std::byte> make_recording(double seconds, std::uint64_t seed, bool full) {
    sim::SimConfig sc;
    sc.seed = seed;
    sc.preset = full ? sim::Preset::Full : sim::Preset::Replica;
    fake::RawRecordingOptions options;
    options.max_periods = static_cast<std::uint64_t>(seconds * 30.0);
    const fake::RawRecording recording = fake::record_raw(fake::simulated_source(sc), options);
    std::vector<std::byte> out(recording.bytes.size());
    std::transform(recording.bytes.begin(), recording.bytes.end(), out.begin(), [](auto b) {
        return static_cast<std::byte>(b);
    });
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

/// CPU time of this thread (user + system), seconds: what contention from other processes does
/// not add to, unlike wall time.
double thread_cpu_s() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

/// Best (lowest) CPU and wall time of a repeated measurement.
struct Best {
    double cpu_s = 1e9;
    double wall_s = 1e9;
    void add(double cpu, double wall) {
        cpu_s = std::min(cpu_s, cpu);
        wall_s = std::min(wall_s, wall);
    }
};

double seconds_of(const timeval& tv) {
    return static_cast<double>(tv.tv_sec) + static_cast<double>(tv.tv_usec) * 1e-6;
}

struct ProcessRun {
    double cpu_s = 0;  ///< user + system, from wait4
    double wall_s = 0;
};

/// Runs `argv` with stdout on /dev/null and measures it; exits the benchmark if it cannot run or
/// fails.
ProcessRun run_process(std::vector<std::string> argv) {
    std::vector<char*> args;
    args.reserve(argv.size() + 1);
    for (auto& a : argv) {
        args.push_back(a.data());
    }
    args.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    pid_t pid = -1;
    const auto t0 = Clock::now();
    const int rc = ::posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) {
        std::fprintf(
            stderr, "zstar-bench-throughput: cannot run %s: %s\n", args[0], std::strerror(rc));
        std::exit(2);
    }
    int status = 0;
    rusage usage{};
    while (::wait4(pid, &status, 0, &usage) < 0) {
        if (errno != EINTR) {
            std::perror("zstar-bench-throughput: wait4");
            std::exit(2);
        }
    }
    const double wall = seconds_since(t0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::fprintf(stderr, "zstar-bench-throughput: %s failed (status %d)\n", args[0], status);
        std::exit(2);
    }
    return {seconds_of(usage.ru_utime) + seconds_of(usage.ru_stime), wall};
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a bench: std::terminate prints what failed
int main(int argc, char** argv) {
    double hours = 1.0;
    std::uint64_t seed = 1;
    int repeats = 3;
    std::string write_path;
    std::string method = "default";
    std::string replay = ZSTAR_REPLAY_EXE;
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
    app.add_option("--replay",
                   replay,
                   "zstar-replay binary timed as a process (default: the one of this build; "
                   "empty: skip)");
    CLI11_PARSE(app, argc, argv);

    const auto t_gen = Clock::now();
    const std::vector<std::byte> bytes = make_recording(hours * 3600.0, seed, true);
    std::printf("recording: %.2f h simulated, %.1f MB of receiver bytes, generated in %.2f s\n",
                hours,
                static_cast<double>(bytes.size()) / 1e6,
                seconds_since(t_gen));
    // zstar-replay reads the recording from a file: --write's, or a temporary one.
    std::string file = write_path;
    if (file.empty() && !replay.empty()) {
        const char* tmp = std::getenv("TMPDIR");
        file = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") +
               "/zstar-bench-throughput-" + std::to_string(::getpid()) + ".raw";
    }
    if (!file.empty()) {
        std::ofstream(file, std::ios::binary)
            .write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
    }
    const driver::Capture capture = driver::Capture::parse(bytes, "simulated");

    Best parse;
    Best all;
    Best process;
    std::uint64_t samples = 0;
    std::uint64_t strokes = 0;
    for (int r = 0; r < repeats; ++r) {
        {
            driver::CaptureDecoder decoder(driver::ReceiverConfig{});
            NullSampleSink sink;
            const auto t0 = Clock::now();
            const double c0 = thread_cpu_s();
            decoder.decode(capture, sink);
            parse.add(thread_cpu_s() - c0, seconds_since(t0));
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
            const double c0 = thread_cpu_s();
            decoder.decode(capture, feeder);
            pipeline.flush(events);
            all.add(thread_cpu_s() - c0, seconds_since(t0));
            strokes = events.strokes;
        }
        if (!replay.empty()) {
            std::vector<std::string> args{replay, "--no-path", file};
            if (method == "thesis") {
                args.insert(args.begin() + 1, {"--method", "thesis"});
            }
            const ProcessRun run = run_process(args);
            process.add(run.cpu_s, run.wall_s);
        }
    }
    if (write_path.empty() && !file.empty()) {
        std::remove(file.c_str());
    }
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    std::printf("samples: %llu, strokes: %llu (method %s, paths off)\n",
                static_cast<unsigned long long>(samples),
                static_cast<unsigned long long>(strokes),
                method.c_str());
    const auto n = static_cast<double>(samples);
    std::printf("best of %d; M samples/s by CPU time (user + system) and by wall time:\n", repeats);
    std::printf(
        "parser + decoder:             %7.2f (%.3f s CPU)  %7.2f (%.3f s wall)  %.0f MB/s\n",
        n / parse.cpu_s / 1e6,
        parse.cpu_s,
        n / parse.wall_s / 1e6,
        parse.wall_s,
        static_cast<double>(bytes.size()) / parse.cpu_s / 1e6);
    std::printf("parser + decoder + pipeline:  %7.2f (%.3f s CPU)  %7.2f (%.3f s wall)\n",
                n / all.cpu_s / 1e6,
                all.cpu_s,
                n / all.wall_s / 1e6,
                all.wall_s);
    if (!replay.empty()) {
        std::printf("zstar-replay as a process:    %7.2f (%.3f s CPU)  %7.2f (%.3f s wall)\n",
                    n / process.cpu_s / 1e6,
                    process.cpu_s,
                    n / process.wall_s / 1e6,
                    process.wall_s);
    }
    // (The child's ru_maxrss is no use: a posix_spawn child execs from this process's memory
    // and keeps its high-water mark.)
    std::printf("peak RSS: %.1f MiB (including the recording held in memory: %.1f MiB)\n",
                static_cast<double>(usage.ru_maxrss) / 1024.0,
                static_cast<double>(bytes.size()) / 1048576.0);
    return 0;
}
