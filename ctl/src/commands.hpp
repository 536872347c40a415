// The zstarctl subcommands as functions of streams and a socket path, so that tests run them
// against an in-process fake daemon. Each returns the process exit code: 0 success (also a
// user stop with Ctrl-C where that is the normal end), 1 failure or the daemon going away,
// 130 a calibration interrupted before its file was written.
#pragma once

#include <chrono>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>

namespace zstar::ctl {

/// Where a command reads answers and writes output. Borrowed for the call.
struct Io {
    std::istream& in;
    std::ostream& out;
    std::ostream& err;
    bool out_is_tty = false;  ///< rewrite lines in place with '\r' (cursor, progress bars)
    /// Polled at least every 100 ms while waiting; true once the user asked to stop (SIGINT).
    std::function<bool()> stop_requested = [] {
        return false;
    };
};

/// The release, for --version.
const char* release();

struct WatchOptions {
    bool samples = false;  ///< also SAMPLE lines
    bool json = false;     ///< raw JSON lines through unchanged
    bool path = false;     ///< ask for trajectories in STROKE (only useful with json)
    std::optional<int> sensor;
    std::optional<double> rate_hz;
};
/// Subscribes and prints until Ctrl-C (exit 0) or the daemon closes the connection (exit 1).
int run_watch(const std::string& socket_path, const WatchOptions& options, Io& io);

/// ?STATUS; as a table (or the raw line with json).
int run_status(const std::string& socket_path, bool json, Io& io);
/// ?DEVICES; as a list (or the raw line with json).
int run_devices(const std::string& socket_path, bool json, Io& io);

struct RecordOptions {
    std::string file;
    std::optional<double> duration_s;  ///< stop after this long (wall clock)
    std::optional<int> sensor;
};
/// Writes every line of a WATCH with samples, positions, strokes and paths to the file (ndjson,
/// VERSION and WATCH included). Ctrl-C or the duration end it with exit 0, the file complete.
int run_record(const std::string& socket_path, const RecordOptions& options, Io& io);

struct PlotOptions {
    std::string out = "zstar-strokes.svg";
    int last = 10;     ///< strokes to draw
    std::string from;  ///< an ndjson recording; empty: live from the daemon
    std::optional<int> sensor;
    bool wait = false;  ///< live: wait for `last` new strokes instead of the daemon's last ones
};
/// Writes the SVG of the last `last` strokes. Live, it asks the daemon for the strokes it keeps
/// (?STROKES, protocol 1.4) and draws those at once (saying so when there are fewer than
/// `last`); with `wait`, or when the daemon keeps none (older than 1.4, history off, no stroke
/// yet), it waits for `last` new ones (Ctrl-C draws what has arrived so far).
int run_plot(const std::string& socket_path, const PlotOptions& options, Io& io);

struct CalibrateOptions {
    std::string out = "zstar-calibration.txt";
    double seconds = 2.0;    ///< still data averaged per pose
    bool ellipsoid = false;  ///< least-squares fit over 6+ poses instead of the six-position method
    int sensor = 0;
    double threshold_g = 0.02;  ///< still: per-axis std-dev over the window below this
    double window_s = 1.0;      ///< stillness window
    double rate_hz = 120.0;     ///< sample rate (window and averaging lengths in samples)
    /// The calibration zstard applies now, if any: the result is composed with it so that the
    /// written file applies to uncorrected readings. Empty: zstard applies none.
    std::string current;
    std::chrono::milliseconds no_data_warning{5000};
};
/// The guided calibration (README "Calibration"). Reads one answer line per pose from io.in.
int run_calibrate(const std::string& socket_path, const CalibrateOptions& options, Io& io);

}  // namespace zstar::ctl
