// zstar-fake: a fake ZSTAR3 USB stick on a pseudo-terminal, for the daemon, tests and demos.
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <signal.h>
#include <time.h>

#include <CLI/CLI.hpp>

#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/version.hpp"

namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kDescription =
    R"(zstar-fake: a fake Freescale ZSTAR3 receiver stick on a pseudo-terminal.

It answers the stick's serial protocol (docs/receiver-protocol.md, section 10 defaults) on a new
/dev/pts/N and, after the host sends X, streams burst frames: one radio period (one frame per
enabled sensor) every 33.333 ms (--realtime) or as fast as the reader drains the pty (--fast).
Data comes from the stroke simulator (--simulate, default) or a capture/raw file (--replay),
whose device bytes are streamed verbatim, one '['-chunk per period.

On start it prints one line "zstar-fake: LINK -> /dev/pts/N" (LINK = the slave path itself
without --link), again after every replug, and exits 0 on SIGINT/SIGTERM or after --duration,
removing the link.)";

struct Options {
    std::string link;
    bool fast = false;
    std::string replay;
    std::uint64_t seed = 1;
    std::string preset = "replica";
    unsigned sensors = 1;
    unsigned rate_hz = 120;
    std::optional<std::uint64_t> samples;
    double lost_frames = 0;
    double garbage = 0;
    double truncate = 0;
    bool slow_drip = false;
    std::optional<double> stall_after_s;
    std::optional<double> stall_for_s;
    std::optional<double> hangup_after_s;
    std::optional<double> reappear_after_s;
    std::optional<double> duration_s;
    bool exit_when_done = false;
    std::string r_reply = "z";
    bool no_burst = false;
    bool ascii_index = false;
    bool mask_lsb_first = false;
    bool sample_lsb_first = false;
    std::vector<unsigned> button_bits{0, 1, 2};
    bool press_buttons = false;
    unsigned reply_delay_ms = 0;
};

Clock::duration seconds(double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

void announce(const zstar::fake::PtyStick& stick) {
    std::cout << "zstar-fake: " << stick.device_path() << " -> " << stick.slave_path() << std::endl;
}

int run(const Options& opt) {
    zstar::fake::PtyStickOptions pty_options;
    pty_options.link = opt.link;
    pty_options.pacing = opt.fast ? zstar::fake::Pacing::Fast : zstar::fake::Pacing::RealTime;
    pty_options.stick.sensors = opt.sensors;
    pty_options.stick.samples_per_frame = opt.rate_hz / 30;
    pty_options.stick.dialect.r_reply = static_cast<std::uint8_t>(opt.r_reply.at(0));
    pty_options.stick.bursts = !opt.no_burst;
    pty_options.stick.dialect.ascii_index = opt.ascii_index;
    pty_options.stick.dialect.mask_lsb_first = opt.mask_lsb_first;
    pty_options.stick.dialect.sample_lsb_first = opt.sample_lsb_first;
    for (std::size_t i = 0; i < 3; ++i) {
        pty_options.stick.dialect.button_bits.at(i) =
            static_cast<std::uint8_t>(opt.button_bits.at(i));
    }
    pty_options.reply_delay = std::chrono::milliseconds(opt.reply_delay_ms);
    pty_options.faults.lost_frames = opt.lost_frames;
    pty_options.faults.garbage = opt.garbage;
    pty_options.faults.truncated = opt.truncate;
    pty_options.faults.slow_drip = opt.slow_drip;
    pty_options.faults.seed = opt.seed;

    zstar::fake::SampleSource source;
    if (!opt.replay.empty()) {
        auto replay = zstar::fake::load_replay_bytes(opt.replay);
        if (!replay.warning.empty()) {
            std::fprintf(stderr, "zstar-fake: warning: %s\n", replay.warning.c_str());
        }
        pty_options.burst_bytes = std::move(replay.bytes);
    } else {
        zstar::sim::SimConfig sim;
        sim.seed = opt.seed;
        sim.preset = opt.preset == "full" ? zstar::sim::Preset::Full : zstar::sim::Preset::Replica;
        sim.sample_rate_hz = static_cast<double>(opt.rate_hz);
        source = zstar::fake::simulated_source(sim, opt.samples);
        if (opt.press_buttons) {
            // One second of rest, then each button for half a second with half a second between.
            const auto hz = static_cast<std::uint64_t>(opt.rate_hz);
            zstar::fake::ButtonSchedule schedule;
            schedule.start = hz;
            schedule.hold = hz / 2;
            schedule.release = hz / 2;
            source = zstar::fake::button_schedule_source(std::move(source), schedule);
        }
    }

    // SIGINT/SIGTERM are taken synchronously with sigtimedwait (blocked before any thread).
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    std::signal(SIGPIPE, SIG_IGN);

    zstar::fake::PtyStick stick(pty_options, source);
    stick.start();
    announce(stick);

    const Clock::time_point t0 = Clock::now();
    std::optional<Clock::time_point> stall_at;
    std::optional<Clock::time_point> resume_at;
    std::optional<Clock::time_point> hangup_at;
    std::optional<Clock::time_point> reappear_at;
    std::optional<Clock::time_point> end_at;
    if (opt.stall_after_s) {
        stall_at = t0 + seconds(*opt.stall_after_s);
    }
    if (opt.hangup_after_s) {
        hangup_at = t0 + seconds(*opt.hangup_after_s);
    }
    if (opt.duration_s) {
        end_at = t0 + seconds(*opt.duration_s);
    }

    for (;;) {
        const Clock::time_point now = Clock::now();
        if (end_at && now >= *end_at) {
            break;
        }
        if (stall_at && now >= *stall_at) {
            stick.set_stalled(true);
            stall_at.reset();
            if (opt.stall_for_s) {
                resume_at = now + seconds(*opt.stall_for_s);
            }
        }
        if (resume_at && now >= *resume_at) {
            stick.set_stalled(false);
            resume_at.reset();
        }
        if (hangup_at && now >= *hangup_at) {
            stick.unplug();
            std::cout << "zstar-fake: unplugged" << std::endl;
            hangup_at.reset();
            if (opt.reappear_after_s) {
                reappear_at = Clock::now() + seconds(*opt.reappear_after_s);
            }
        }
        if (reappear_at && now >= *reappear_at) {
            stick.replug();
            announce(stick);
            reappear_at.reset();
        }
        if (opt.exit_when_done && stick.wait_finished(std::chrono::milliseconds(0))) {
            break;
        }

        // Sleep until the next timed event (at most 100 ms, to poll --exit-when-done).
        Clock::duration wait = std::chrono::milliseconds(opt.exit_when_done ? 100 : 1000);
        for (const auto& when : {stall_at, resume_at, hangup_at, reappear_at, end_at}) {
            if (when) {
                wait = std::min(wait, std::max(Clock::duration::zero(), *when - now));
            }
        }
        const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(wait).count();
        timespec ts{};
        ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
        ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
        if (sigtimedwait(&signals, nullptr, &ts) > 0) {
            break;  // SIGINT or SIGTERM
        }
    }
    stick.stop();  // removes the link
    return EXIT_SUCCESS;
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a set-up bug (CLI11 options) may terminate
int main(int argc, char** argv) {
    CLI::App app(kDescription, "zstar-fake");
    app.set_version_flag("--version", std::string("zstar-fake ") + zstar::kRelease);
    Options opt;
    app.add_option("--link",
                   opt.link,
                   "Publish a symlink PATH -> /dev/pts/N (replaced atomically, moved on replug)");
    bool realtime_flag = false;
    bool simulate_flag = false;
    auto* realtime =
        app.add_flag("--realtime", realtime_flag, "One radio period every 33.333 ms (default)");
    app.add_flag("--fast", opt.fast, "As fast as the reader drains the pty")->excludes(realtime);
    auto* replay =
        app.add_option(
               "--replay", opt.replay, "Stream the device bytes of a capture or raw file verbatim")
            ->check(CLI::ExistingFile);
    app.add_flag("--simulate", simulate_flag, "Generate data with the stroke simulator (default)")
        ->excludes(replay);
    app.add_option("--seed", opt.seed, "Simulator and fault seed (sensor i uses seed + i)")
        ->capture_default_str();
    app.add_option("--preset", opt.preset, "Simulator preset")
        ->check(CLI::IsMember({"replica", "full"}))
        ->capture_default_str();
    app.add_option("--sensors", opt.sensors, "Connected sensors (0..N-1)")
        ->check(CLI::Range(1U, 16U))
        ->capture_default_str();
    app.add_option("--rate", opt.rate_hz, "Sensor data rate in Hz (samples per frame 1/2/4)")
        ->check(CLI::IsMember({30U, 60U, 120U}))
        ->capture_default_str();
    app.add_option("--samples", opt.samples, "Simulate only N samples per sensor, then stop");
    app.add_option("--lost-frames", opt.lost_frames, "Probability that a frame is not sent")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--garbage", opt.garbage, "Probability of 1..40 random bytes before a frame")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--truncate", opt.truncate, "Probability that a frame is cut short")
        ->check(CLI::Range(0.0, 1.0));
    app.add_flag("--slow-drip", opt.slow_drip, "Write one byte per write(), 0.5 ms apart");
    app.add_option("--stall-after", opt.stall_after_s, "Send nothing after S seconds")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--stall-for", opt.stall_for_s, "Resume S seconds after the stall began")
        ->check(CLI::NonNegativeNumber);
    auto* hangup = app.add_option("--hangup-after",
                                  opt.hangup_after_s,
                                  "Unplug (drain, close the master, remove the link) after S s")
                       ->check(CLI::NonNegativeNumber);
    app.add_option("--reappear-after",
                   opt.reappear_after_s,
                   "Replug on a new /dev/pts/N at the same link S s after the unplug")
        ->check(CLI::NonNegativeNumber)
        ->needs(hangup);
    app.add_option("--duration", opt.duration_s, "Exit after S seconds")
        ->check(CLI::NonNegativeNumber);
    app.add_flag("--exit-when-done",
                 opt.exit_when_done,
                 "Exit once the replay/--samples are exhausted and read by the host");
    app.add_option("--r-reply", opt.r_reply, "Reply to the 16-bit handshake r")
        ->check(CLI::IsMember({"z", "Z"}))
        ->capture_default_str();
    app.add_option("--reply-delay",
                   opt.reply_delay_ms,
                   "Answer every command MS milliseconds late (a slow receiver or a loaded host; "
                   "zstarctl probe waits for late replies)")
        ->check(CLI::Range(0U, 10000U))
        ->capture_default_str();
    app.add_flag("--no-burst", opt.no_burst, "Answer X but never send frames (silent sensors)");
    // The dialect: the choices the ZSTAR3 documentation leaves open (driver/PROTOCOL-NOTES.md),
    // each matching one receiver.* key of zstard's configuration.
    app.add_flag("--ascii-index",
                 opt.ascii_index,
                 "N takes the sensor index as ASCII '0'-'F'; a raw index gets no reply "
                 "(receiver.index_encoding = ascii)");
    app.add_flag(
        "--mask-lsb-first",
        opt.mask_lsb_first,
        "Masks of n, X and x least significant byte first (receiver.mask_msb_first = false)");
    app.add_flag("--sample-lsb-first",
                 opt.sample_lsb_first,
                 "16-bit samples least significant byte first (receiver.sample_msb_first = false)");
    app.add_option("--button-bits",
                   opt.button_bits,
                   "Status bits of buttons 1, 2, 3 (receiver.button_bits)")
        ->expected(3)
        ->check(CLI::Range(0U, 7U))
        ->capture_default_str();
    app.add_flag("--press-buttons",
                 opt.press_buttons,
                 "Simulator: after 1 s press buttons 1, 2, 3 in turn, 0.5 s each, 0.5 s apart, "
                 "repeating (the buttons step of zstarctl probe)")
        ->excludes(replay);
    CLI11_PARSE(app, argc, argv);

    try {
        return run(opt);
    } catch (const std::exception& e) {
        std::cerr << "zstar-fake: " << e.what() << '\n';
        return EXIT_FAILURE;
    }
}
