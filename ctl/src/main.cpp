// zstarctl: the command-line client of zstard. Parses the command line and hands over to
// zstar_ctl_lib (commands.hpp); SIGINT sets a flag the commands poll.
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>

#include <unistd.h>

#include <CLI/CLI.hpp>

#include "zstar/proto/messages.hpp"
#include "zstar/proto/socket_path.hpp"
#include "zstar/sensors.hpp"

#include "commands.hpp"
#include "igtl_check.hpp"
#include "probe.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;

extern "C" void on_sigint(int /*signal*/) {
    g_stop = 1;
}

/// No SA_RESTART: a blocking read (stdin, poll) returns EINTR so the command sees the flag.
void install_sigint() {
    struct sigaction sa {};
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a set-up bug (CLI11 options) may terminate
int main(int argc, char** argv) {
    using namespace zstar::ctl;
    CLI::App app{
        "zstarctl: command-line client of zstard, the ZSTAR3 pen daemon.\n"
        "Talks JSON lines over zstard's Unix socket (proto/PROTOCOL.md)."};
    app.set_version_flag("--version",
                         std::string("zstarctl ") + release() + " (protocol " +
                             std::to_string(zstar::proto::kProtoMajor) + "." +
                             std::to_string(zstar::proto::kProtoMinor) + ")");
    app.require_subcommand(1);

    std::string socket = zstar::proto::default_socket_path();
    auto add_socket = [&socket](CLI::App* cmd) {
        cmd->add_option("--socket",
                        socket,
                        "zstard's socket (default: $ZSTARD_SOCKET, else /run/zstard/zstard.sock)")
            ->capture_default_str();
    };

    // watch
    WatchOptions watch;
    CLI::App* cmd_watch = app.add_subcommand("watch", "Live strokes, cursor and receiver events");
    cmd_watch->footer(
        "On a terminal a cursor line follows the provisional position while the button is held;\n"
        "each finished stroke prints its length +- its 1-sigma uncertainty, dx/dy, duration\n"
        "(button held) and confidence:\n"
        "  stroke 4: 2.98 cm +- 0.11  (dx +0.21 dy +2.97 cm)  0.58 s  confidence 0.93\n"
        "Ctrl-C ends it (exit 0); exit 1 if zstard closes the connection.\n"
        "Example: zstarctl watch --json | jq -c 'select(.class==\"STROKE\") | .distance'");
    add_socket(cmd_watch);
    cmd_watch->add_flag("--samples", watch.samples, "also print every SAMPLE (in g)");
    cmd_watch->add_flag("--json", watch.json, "pass the daemon's JSON lines through (for jq)");
    cmd_watch->add_flag("--path", watch.path, "ask for stroke trajectories (useful with --json)");
    cmd_watch->add_option("--sensor", watch.sensor, "only this sensor (default: all)")
        ->check(CLI::Range(0, zstar::kMaxSensorIndex));
    cmd_watch->add_option("--rate", watch.rate_hz, "limit SAMPLE/POSITION to HZ per second")
        ->check(CLI::PositiveNumber);

    bool status_json = false;
    CLI::App* cmd_status = app.add_subcommand("status", "The daemon's counters as a table");
    cmd_status->footer(
        "Frames, samples and losses from the receiver; per-client queues and drops.");
    add_socket(cmd_status);
    cmd_status->add_flag("--json", status_json, "print the STATUS line as it comes");

    bool devices_json = false;
    CLI::App* cmd_devices =
        app.add_subcommand("devices", "The receivers zstard knows, their state and sensors");
    add_socket(cmd_devices);
    cmd_devices->add_flag("--json", devices_json, "print the DEVICES line as it comes");

    RecordOptions record;
    CLI::App* cmd_record = app.add_subcommand("record", "Record the daemon's stream to ndjson");
    cmd_record->footer(
        "Every line zstard sends (samples, positions, strokes with paths) goes to FILE, one JSON\n"
        "object per line, for `zstarctl plot --from FILE` or jq. Ctrl-C stops cleanly (exit 0).\n"
        "Example: zstarctl record session.ndjson --duration 60");
    add_socket(cmd_record);
    cmd_record->add_option("FILE", record.file, "output file (ndjson)")->required();
    cmd_record->add_option("--duration", record.duration_s, "stop after S seconds")
        ->check(CLI::PositiveNumber);
    cmd_record->add_option("--sensor", record.sensor, "only this sensor (default: all)")
        ->check(CLI::Range(0, zstar::kMaxSensorIndex));

    CalibrateOptions calibrate;
    CLI::App* cmd_calibrate =
        app.add_subcommand("calibrate", "Guided six-position (or ellipsoid) calibration");
    cmd_calibrate->footer(
        "The pen rests with each axis up, then down (+X, -X, +Y, -Y, +Z, -Z); press Enter when it\n"
        "is in place. Once it is still (std-dev over 1 s below --threshold) --seconds of data are\n"
        "averaged; if it moves, the averaging starts again. Bias, scale, misalignment and the\n"
        "residual are printed and written to --out for zstard's [pipeline] calibration key.\n"
        "zstard's SAMPLE acc is already corrected by its own calibration: run zstard without one,\n"
        "or pass that file with --current to get a composed result. Answers are read line by\n"
        "line from stdin ('q' aborts; with --ellipsoid, 'done' ends after 6 or more poses).");
    add_socket(cmd_calibrate);
    cmd_calibrate->add_option("--out", calibrate.out, "calibration file to write")
        ->capture_default_str();
    cmd_calibrate->add_option("--seconds", calibrate.seconds, "still data averaged per pose")
        ->capture_default_str()
        ->check(CLI::PositiveNumber);
    cmd_calibrate->add_flag("--ellipsoid",
                            calibrate.ellipsoid,
                            "least-squares ellipsoid fit: 6 or more poses, 'done' ends (9 or "
                            "more fit the cross-axis terms too)");
    cmd_calibrate->add_option("--sensor", calibrate.sensor, "sensor to calibrate")
        ->capture_default_str()
        ->check(CLI::Range(0, zstar::kMaxSensorIndex));
    cmd_calibrate
        ->add_option("--threshold",
                     calibrate.threshold_g,
                     "still: per-axis std-dev over 1 s below this many g")
        ->capture_default_str()
        ->check(CLI::PositiveNumber);
    cmd_calibrate
        ->add_option("--current",
                     calibrate.current,
                     "the calibration file zstard applies now (the result is composed with it)")
        ->check(CLI::ExistingFile);

    PlotOptions plot;
    CLI::App* cmd_plot = app.add_subcommand("plot", "SVG figure of the last N stroke trajectories");
    cmd_plot->footer(
        "P_x against P_y in cm, every stroke from a common origin, equal aspect, ticks, a scale\n"
        "bar and a legend with each stroke's length. Live it draws at once the last N strokes\n"
        "zstard keeps (daemon.stroke_history, 32 by default; fewer if it has fewer, and it says\n"
        "so); with --wait, or if zstard keeps none (older than protocol 1.4, history off, no\n"
        "stroke yet), it waits for N new strokes (Ctrl-C draws those that have arrived).\n"
        "--from reads a `zstarctl record` file at once.\n"
        "Examples: zstarctl plot --last 5\n"
        "          zstarctl plot --from session.ndjson --last 20 --out session.svg");
    add_socket(cmd_plot);
    cmd_plot->add_option("--out", plot.out, "SVG file to write")->capture_default_str();
    cmd_plot->add_option("--last", plot.last, "number of strokes")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000));
    CLI::Option* plot_from =
        cmd_plot->add_option("--from", plot.from, "a recording from `zstarctl record` (ndjson)")
            ->check(CLI::ExistingFile);
    cmd_plot
        ->add_flag("--wait", plot.wait, "wait for N new strokes instead of drawing zstard's last N")
        ->excludes(plot_from);
    cmd_plot->add_option("--sensor", plot.sensor, "only this sensor (default: all)")
        ->check(CLI::Range(0, zstar::kMaxSensorIndex));

    IgtlCheckOptions igtl_check;
    CLI::App* cmd_igtl = app.add_subcommand(
        "igtl-check",
        "Connect as an OpenIGTLink client (as 3D Slicer would) and show what arrives");
    cmd_igtl->footer(
        "Asks for STATUS and CAPABILITY, then prints the devices and messages received (tracking\n"
        "messages a few times per second) and a summary with rates and time-stamp lag.\n"
        "Exit 0 messages arrived and the status is OK; 1 cannot connect; 3 nothing arrived or the\n"
        "connection broke; 4 the server reports a non-OK status (e.g. no receiver).\n"
        "Example: zstarctl igtl-check 127.0.0.1 18944 --duration 10 --tdata 100");
    cmd_igtl->add_option("host", igtl_check.host, "server address")->capture_default_str();
    cmd_igtl->add_option("port", igtl_check.port, "server port")->capture_default_str();
    cmd_igtl->add_option("--duration", igtl_check.duration_s, "seconds to listen")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd_igtl
        ->add_option("--tdata", igtl_check.tdata_ms, "also ask for TDATA every MS ms (STT_TDATA)")
        ->check(CLI::Range(0, 60000));
    cmd_igtl->add_flag("--quiet", igtl_check.quiet, "print the summary only");
    bool igtl_no_requests = false;
    cmd_igtl->add_flag("--no-requests", igtl_no_requests, "send nothing, only listen");

    ProbeOptions probe;
    CLI::App* cmd_probe = app.add_subcommand(
        "probe", "First contact with a receiver: find it, learn its dialect, write the config");
    cmd_probe->footer(
        "Steps, each with a verdict line: 1 Find (Freescale 15a2 devices of any product ID and\n"
        "every CDC-ACM tty, with the udev rule and usb_product_ids to use), 2 Talk (handshake,\n"
        "index encoding, mask byte order, W, K, 16-bit mode), 3 Stream (frame rate, timestamps,\n"
        "losses, manage byte, 16-bit sample byte order), 4 Buttons (press each in turn), 5 Still\n"
        "(noise, |g| at rest), 6 Write (the zstard config keys that differ from the defaults).\n"
        "It opens the tty itself: stop zstard first (sudo systemctl stop zstard).\n"
        "Exit 0 works with the written config; 1 other failure; 2 command-line error; 3 no\n"
        "device; 4 no usable answer (silence, garbage, no frames, takes no bytes); 5 permission\n"
        "denied; 6 port busy (zstard); 7 hung up; 8 config written but the Stream or Still\n"
        "check failed; 130 interrupted (Ctrl-C), nothing written.\n"
        "Example: zstarctl probe --out zstard.conf");
    cmd_probe
        ->add_option("--device", probe.device, "the receiver's tty, or auto (the Find step's pick)")
        ->capture_default_str();
    cmd_probe->add_option("--out", probe.out, "write the config to FILE (default: stdout)");
    cmd_probe->add_option("--record", probe.record, "write the session (lines and bytes) to FILE");
    cmd_probe->add_flag("--yes", probe.yes, "nobody at the keyboard: skip the Buttons step");
    cmd_probe->add_option("--stream-seconds", probe.stream_seconds, "length of the Stream step")
        ->capture_default_str()
        ->check(CLI::Range(0.5, 60.0));
    cmd_probe->add_option("--still-seconds", probe.still_seconds, "length of the Still step")
        ->capture_default_str()
        ->check(CLI::Range(0.5, 60.0));
    cmd_probe
        ->add_option("--button-timeout",
                     probe.button_timeout_s,
                     "seconds to wait for each button (default 15, 0 with --yes; 0 skips)")
        ->check(CLI::Range(0.0, 600.0));

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int rc = app.exit(e);
        return rc == 0 ? 0 : 2;
    }

    install_sigint();
    Io io{std::cin, std::cout, std::cerr};
    io.out_is_tty = ::isatty(STDOUT_FILENO) == 1;
    io.stop_requested = [] {
        return g_stop != 0;
    };

    if (cmd_watch->parsed()) {
        return run_watch(socket, watch, io);
    }
    if (cmd_status->parsed()) {
        return run_status(socket, status_json, io);
    }
    if (cmd_devices->parsed()) {
        return run_devices(socket, devices_json, io);
    }
    if (cmd_record->parsed()) {
        return run_record(socket, record, io);
    }
    if (cmd_calibrate->parsed()) {
        return run_calibrate(socket, calibrate, io);
    }
    if (cmd_plot->parsed()) {
        return run_plot(socket, plot, io);
    }
    if (cmd_probe->parsed()) {
        probe.input_fd = STDIN_FILENO;  // Enter skips a button
        return run_probe(probe, io);
    }
    if (cmd_igtl->parsed()) {
        igtl_check.requests = !igtl_no_requests;
        return run_igtl_check(igtl_check, io);
    }
    return EXIT_FAILURE;
}
