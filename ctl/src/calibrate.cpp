// The guided calibration: one prompt per pose on io.in/io.out, samples from the daemon on a
// reader thread, stillness and averaging per pose, then zstar::core's fit and file writer.
//
// Why a reader thread: while the user turns the pen and before they press Enter, samples keep
// arriving. Left unread they queue up in the kernel and in zstard (seconds of them), and the
// first "still" data read after Enter would be the previous pose. The thread drains the socket
// all the time; Enter throws away what came before it.
#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <filesystem>
#include <istream>
#include <mutex>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <variant>
#include <vector>

#include <Eigen/Dense>

#include "zstar/core/calibration.hpp"
#include "zstar/core/types.hpp"
#include "zstar/proto/codec.hpp"
#include "zstar/proto/messages.hpp"
#include "zstar/proto/requests.hpp"
#include "zstar/text_file.hpp"

#include "commands.hpp"
#include "format.hpp"
#include "session.hpp"
#include "stillness.hpp"

namespace zstar::ctl {

namespace {

struct PoseSpec {
    const char* label;
    Eigen::Index axis;
    double sign;
};
constexpr std::array<PoseSpec, 6> kPoses = {{{"+X up", 0, 1.0},
                                             {"-X up", 0, -1.0},
                                             {"+Y up", 1, 1.0},
                                             {"-Y up", 1, -1.0},
                                             {"+Z up", 2, 1.0},
                                             {"-Z up", 2, -1.0}}};

/// A still pose should read about 1 g; outside this band it was not still, or is not this
/// sensor, or the daemon applies a wildly wrong calibration.
constexpr double kMinPoseNormG = 0.8;
constexpr double kMaxPoseNormG = 1.2;
/// The named axis must carry at least this much of gravity (about 60 degrees from vertical).
constexpr double kMinAxisShareG = 0.5;

/// Samples of one sensor, read by a thread that owns the connection.
class SampleFeed {
public:
    SampleFeed(Connection conn, unsigned sensor)
        : conn_(std::move(conn))
        , sensor_(sensor)
        , thread_([this] { run(); }) {}
    ~SampleFeed() {
        stop_ = true;
        thread_.join();
    }
    SampleFeed(const SampleFeed&) = delete;
    SampleFeed& operator=(const SampleFeed&) = delete;

    /// Drops every sample received so far.
    void discard() {
        const std::lock_guard lock(mutex_);
        queue_.clear();
    }

    enum class Next { Sample, Timeout, Closed };
    Next next(proto::Sample& sample, std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        cv_.wait_for(lock, timeout, [this] { return !queue_.empty() || closed_; });
        if (!queue_.empty()) {
            sample = queue_.front();
            queue_.pop_front();
            return Next::Sample;
        }
        return closed_ ? Next::Closed : Next::Timeout;
    }

    /// ERROR messages from the daemon since the last call.
    std::vector<std::string> take_errors() {
        const std::lock_guard lock(mutex_);
        return std::exchange(errors_, {});
    }

private:
    /// About 10 s at 120 Hz: more is stale anyway.
    static constexpr std::size_t kMaxQueued = 1200;

    void run() {
        std::string text;
        while (!stop_) {
            const Connection::Read r = conn_.read_line(text, std::chrono::milliseconds(50));
            if (r == Connection::Read::Closed) {
                const std::lock_guard lock(mutex_);
                closed_ = true;
                cv_.notify_all();
                return;
            }
            if (r != Connection::Read::Line) {
                continue;
            }
            const proto::Decoded decoded = proto::decode(text);
            const auto* message = std::get_if<proto::Message>(&decoded);
            if (message == nullptr) {
                continue;
            }
            if (const auto* s = std::get_if<proto::Sample>(message)) {
                if (s->sensor != sensor_) {
                    continue;
                }
                const std::lock_guard lock(mutex_);
                queue_.push_back(*s);
                if (queue_.size() > kMaxQueued) {
                    queue_.pop_front();
                }
                cv_.notify_all();
            } else if (const auto* error = std::get_if<proto::Error>(message)) {
                const std::lock_guard lock(mutex_);
                errors_.push_back(error->message);
            }
        }
    }

    Connection conn_;
    unsigned sensor_;
    std::mutex mutex_;
    std::condition_variable cv_;
    std::deque<proto::Sample> queue_;
    std::vector<std::string> errors_;
    bool closed_ = false;
    std::atomic<bool> stop_{false};
    std::thread thread_;  ///< last: starts once everything above exists
};

std::string vec_text(const Eigen::Vector3d& v, int decimals) {
    return signed_fixed(v(0), decimals) + " " + signed_fixed(v(1), decimals) + " " +
           signed_fixed(v(2), decimals);
}

/// "+X up"-style name of the axis that carries most of gravity in `mean_g`.
std::string pose_name(const Eigen::Vector3d& mean_g) {
    Eigen::Index axis = 0;
    mean_g.cwiseAbs().maxCoeff(&axis);
    std::string s = mean_g(axis) >= 0 ? "+" : "-";
    s += static_cast<char>('X' + static_cast<int>(axis));
    return s + " up";
}

std::string trim_lower(std::string s) {
    const auto first = s.find_first_not_of(" \t\r");
    const auto last = s.find_last_not_of(" \t\r");
    s = first == std::string::npos ? std::string() : s.substr(first, last - first + 1);
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
        return static_cast<char>(std::tolower(c));
    });
    return s;
}

enum class Measured { Ok, Stopped, Closed };

struct PoseResult {
    Eigen::Vector3d mean_g = Eigen::Vector3d::Zero();
    double noise_g = 0;
};

Measured measure_pose(SampleFeed& feed,
                      const CalibrateOptions& options,
                      Io& io,
                      PoseResult& result) {
    const auto window = static_cast<std::size_t>(std::lround(options.window_s * options.rate_hz));
    const auto needed = static_cast<std::size_t>(std::lround(options.seconds * options.rate_hz));
    PoseAverager averager(std::max<std::size_t>(2, window), options.threshold_g, needed);
    auto last_sample = std::chrono::steady_clock::now();
    bool warned_no_data = false;
    int drawn = -1;  // last progress step drawn on the terminal
    auto status_line = [&](const std::string& text) {
        if (io.out_is_tty) {
            io.out << "\r  " << text << "\x1b[K" << std::flush;
        }
    };
    while (true) {
        if (io.stop_requested()) {
            return Measured::Stopped;
        }
        for (const std::string& e : feed.take_errors()) {
            io.err << "zstard: error: " << e << '\n';
        }
        proto::Sample sample;
        const SampleFeed::Next next = feed.next(sample, std::chrono::milliseconds(100));
        if (next == SampleFeed::Next::Closed) {
            return Measured::Closed;
        }
        const auto now = std::chrono::steady_clock::now();
        if (next == SampleFeed::Next::Timeout) {
            if (!warned_no_data && now - last_sample >= options.no_data_warning) {
                status_line("");
                io.out << (io.out_is_tty ? "\r" : "") << "  no samples from sensor "
                       << options.sensor
                       << " yet: is the pen switched on and in range? (zstarctl devices)\n"
                       << std::flush;
                warned_no_data = true;
            }
            continue;
        }
        last_sample = now;
        const Eigen::Vector3d g =
            Eigen::Vector3d(sample.acc[0], sample.acc[1], sample.acc[2]) / core::kGravityMps2;
        switch (averager.push(g)) {
            case PoseAverager::State::Settling: {
                const double sd = averager.detector().max_stddev_g();
                const int step = -2 - static_cast<int>(std::lround(sd * 1e4));
                if (step != drawn) {
                    status_line(averager.detector().full()
                                    ? "waiting for the pen to be still (moving " +
                                          fixed(sd * 1e3, 1) + " mg)"
                                    : std::string("waiting for the pen to be still"));
                    drawn = step;
                }
                break;
            }
            case PoseAverager::State::Moved:
                status_line("");
                io.out << (io.out_is_tty ? "\r" : "") << "  the pen moved (std-dev "
                       << fixed(averager.detector().max_stddev_g() * 1e3, 1) << " mg > "
                       << fixed(options.threshold_g * 1e3, 1)
                       << " mg): hold it still; averaging starts again\n"
                       << std::flush;
                drawn = -1;
                break;
            case PoseAverager::State::Averaging: {
                constexpr int kBar = 24;
                const int step = static_cast<int>(averager.progress() * kBar);
                if (step != drawn) {
                    status_line("[" + std::string(static_cast<std::size_t>(step), '#') +
                                std::string(static_cast<std::size_t>(kBar - step), '-') + "]  " +
                                fixed(averager.progress() * options.seconds, 1) + " / " +
                                fixed(options.seconds, 1) + " s still");
                    drawn = step;
                }
                break;
            }
            case PoseAverager::State::Done:
                status_line("");
                if (io.out_is_tty) {
                    io.out << "\r";
                }
                result.mean_g = averager.mean();
                result.noise_g = averager.noise_g();
                return Measured::Ok;
        }
    }
}

/// corrected = M2 (M1 (r - b1) - b2) = M2 M1 (r - (b1 + M1^-1 b2)).
core::SensorCalibration compose(const core::SensorCalibration& current,
                                const core::SensorCalibration& refinement) {
    core::SensorCalibration c;
    c.matrix = refinement.matrix * current.matrix;
    c.bias_g = current.bias_g + current.matrix.inverse() * refinement.bias_g;
    c.residual_g = refinement.residual_g;
    return c;
}

void print_result(const core::SensorCalibration& cal,
                  const CalibrateOptions& options,
                  std::size_t poses,
                  Io& io) {
    // The sensor's own scale (reading per g of input) is the inverse of the correction's
    // diagonal; what is left after taking it out is the misalignment (unit diagonal).
    const Eigen::Vector3d scale = cal.matrix.diagonal().cwiseInverse();
    const Eigen::Matrix3d misalignment = cal.matrix * scale.asDiagonal();
    io.out << "\nCalibration of sensor " << options.sensor << " ("
           << (options.ellipsoid ? "ellipsoid fit" : "six-position method") << ", " << poses
           << " poses)\n";
    io.out << "  bias (g)       " << vec_text(cal.bias_g, 5) << "\n";
    io.out << "  scale          " << fixed(scale(0), 5) << " " << fixed(scale(1), 5) << " "
           << fixed(scale(2), 5) << "   (sensor reading per g)\n";
    for (Eigen::Index r = 0; r < 3; ++r) {
        io.out << (r == 0 ? "  misalignment   [ " : "                 [ ")
               << vec_text(misalignment.row(r).transpose(), 5) << " ]\n";
    }
    io.out << "  residual       " << fixed(cal.residual_g * 1e3, 2)
           << " mg RMS of |corrected| - 1 g over the poses\n";
}

/// Why the poses cannot be measured now, from the daemon's STATUS ("" when they can). In apply
/// mode zstard's self-calibration refines a sensor's calibration from the still rests it sees,
/// and applies it to every SAMPLE from the next sample outside a stroke: the poses of a guided
/// calibration are exactly such rests, in six attitudes 90 degrees apart, so a refinement can
/// engage (or change) between two poses and the poses would be read in different calibrations;
/// one already applied corrects SAMPLE too and is in no file --current reads. Report mode never
/// applies, off collects nothing, and a daemon older than protocol 1.6 has no self-calibration.
std::string self_calibration_conflict(const proto::Status& status, int sensor) {
    if (!status.self_calibration || status.self_calibration->mode != "apply") {
        return {};
    }
    std::string now = "it may engage while the poses are measured";
    for (const proto::SensorSelfCalibration& s : status.self_calibration->sensors) {
        if (static_cast<int>(s.sensor) == sensor) {
            now =
                s.applied
                    ? "it is applied to sensor " + std::to_string(sensor) +
                          " now (its SAMPLE readings carry a refinement no calibration file holds)"
                    : "sensor " + std::to_string(sensor) + " is " + s.state + " with " +
                          std::to_string(s.rests) +
                          " rests and may engage while the "
                          "poses are measured";
        }
    }
    return "zstard's self-calibration applies its refinements ([calibration] self_calibration = "
           "apply), and " +
           now +
           ": the six poses are the still rests it learns from, so the readings averaged for "
           "them could change calibration between poses. Set `self_calibration = report` (or "
           "`off`) in the [calibration] section of zstard's configuration, restart zstard, run "
           "zstarctl calibrate, then set it back; nothing was measured";
}

/// ?STATUS; on `conn`, waiting up to 5 s for the answer; nullopt after printing why.
std::optional<proto::Status> ask_status(Connection& conn, Io& io) {
    try {
        conn.send(proto::encode(proto::Request{proto::StatusRequest{}}));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return std::nullopt;
    }
    std::optional<proto::Status> status;
    bool failed = false;
    const auto on_message = [&](const proto::Message& message, const std::string&) {
        if (const auto* reply = std::get_if<proto::Status>(&message)) {
            status = *reply;
            return false;
        }
        if (const auto* error = std::get_if<proto::Error>(&message)) {
            io.err << "zstard: error: " << error->message << '\n';
            failed = true;
            return false;
        }
        return true;
    };
    constexpr std::chrono::seconds kAnswerTimeout{5};
    const PumpEnd end =
        pump_messages(conn, io, on_message, std::chrono::steady_clock::now() + kAnswerTimeout);
    if (!status && !failed) {
        io.err << (end == PumpEnd::Closed ? "zstarctl: zstard closed the connection before "
                                            "answering ?STATUS;\n"
                   : end == PumpEnd::Stopped
                       ? "zstarctl: interrupted; no calibration written\n"
                       : "zstarctl: no STATUS answer from zstard within 5 s\n");
    }
    return status;
}

}  // namespace

int run_calibrate(const std::string& socket_path, const CalibrateOptions& options, Io& io) {
    if (!(options.seconds > 0.0) || !(options.threshold_g > 0.0) || !(options.window_s > 0.0) ||
        !(options.rate_hz > 0.0) || options.sensor < 0) {
        io.err << "zstarctl: calibrate: --seconds, --threshold and the window must be > 0 and "
                  "--sensor >= 0\n";
        return 1;
    }
    std::optional<core::SensorCalibration> current;
    if (!options.current.empty()) {
        try {
            current = core::parse_calibration_text(
                read_text_file(options.current, 64 * 1024, "calibration file"), options.current);
        } catch (const std::exception& e) {
            io.err << "zstarctl: " << e.what() << "\n";
            return 1;
        }
    }
    const proto::WatchRequest watch{.enable = true,
                                    .samples = true,
                                    .positions = false,
                                    .strokes = false,
                                    .sensor = options.sensor,
                                    .rate = std::nullopt,
                                    .path = false};
    // STATUS first, on the connection that then watches: refuse while zstard's self-calibration
    // could change the calibration of the readings being averaged.
    std::optional<Connection> conn = connect_or_report(socket_path, io);
    if (!conn) {
        return 1;
    }
    const std::optional<proto::Status> status = ask_status(*conn, io);
    if (!status) {
        return io.stop_requested() ? 130 : 1;
    }
    if (const std::string why = self_calibration_conflict(*status, options.sensor); !why.empty()) {
        io.err << "zstarctl: calibrate: " << why << "\n";
        return 1;
    }
    try {
        conn->send(proto::encode(watch));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return 1;
    }
    SampleFeed feed(std::move(*conn), static_cast<unsigned>(options.sensor));

    io.out << (options.ellipsoid ? "Ellipsoid calibration" : "Six-position calibration")
           << " of sensor " << options.sensor << ".\n"
           << (current
                   ? "zstard applies " + options.current + " now; the result is composed with it.\n"
                   : std::string("zstard must run without a calibration file for this "
                                 "(otherwise pass --current FILE).\n"))
           << "For each pose: lay the pen down in that orientation, let go or hold it still, "
              "press Enter. 'q' aborts.\n"
           << std::flush;

    std::vector<Eigen::Vector3d> poses;
    while (true) {
        const std::size_t index = poses.size();
        if (!options.ellipsoid && index == kPoses.size()) {
            break;
        }
        const PoseSpec* spec = index < kPoses.size() ? &kPoses[index] : nullptr;
        io.out << "Pose " << index + 1;
        if (!options.ellipsoid) {
            io.out << "/" << kPoses.size();
        }
        if (spec != nullptr) {
            io.out << ": place the pen with " << spec->label << ", hold still, press Enter";
        } else {
            io.out << ": any other orientation (tilted between axes), hold still, press Enter;"
                      " or type 'done' to fit ("
                   << (index < 9 ? "6 to 8 poses: bias and scale only; 9 or more add the "
                                   "cross-axis terms"
                                 : "full fit")
                   << ")";
        }
        io.out << "\n> " << std::flush;
        std::string answer;
        if (!std::getline(io.in, answer)) {
            if (io.stop_requested()) {
                io.out << "\n";
                io.err << "zstarctl: interrupted; no calibration written\n";
                return 130;
            }
            io.err << "zstarctl: input ended before the calibration was complete; nothing "
                      "written\n";
            return 1;
        }
        answer = trim_lower(answer);
        if (answer == "q" || answer == "quit") {
            io.err << "zstarctl: aborted; no calibration written\n";
            return 1;
        }
        if (answer == "done") {
            if (options.ellipsoid && index >= kPoses.size()) {
                break;
            }
            io.out << "  not yet: " << (options.ellipsoid ? "at least 6" : "all 6")
                   << " poses are needed (" << index << " so far)\n";
            continue;
        }
        feed.discard();
        PoseResult pose;
        switch (measure_pose(feed, options, io, pose)) {
            case Measured::Ok:
                break;
            case Measured::Stopped:
                io.out << "\n";
                io.err << "zstarctl: interrupted; no calibration written\n";
                return 130;
            case Measured::Closed:
                io.out << "\n";
                io.err << "zstarctl: zstard closed the connection; no calibration written\n";
                return 1;
        }
        const double norm = pose.mean_g.norm();
        io.out << "  " << (spec != nullptr ? spec->label : pose_name(pose.mean_g).c_str()) << ": "
               << vec_text(pose.mean_g, 4) << " g  |g| " << fixed(norm, 4) << "  noise "
               << fixed(pose.noise_g * 1e3, 1) << " mg\n";
        if (norm < kMinPoseNormG || norm > kMaxPoseNormG) {
            io.out << "  that is not about 1 g: was the pen resting, and is it sensor "
                   << options.sensor << "? Press Enter to measure this pose again.\n";
            continue;
        }
        if (spec != nullptr && pose.mean_g(spec->axis) * spec->sign < kMinAxisShareG) {
            io.out << "  that looks like " << pose_name(pose.mean_g) << ", not " << spec->label
                   << ": turn the pen and press Enter to measure this pose again.\n";
            continue;
        }
        poses.push_back(pose.mean_g);
    }

    core::SensorCalibration cal;
    try {
        if (options.ellipsoid) {
            cal = core::ellipsoid_fit(poses);
        } else {
            cal = core::six_position_calibration(
                core::SixPoses{poses[0], poses[1], poses[2], poses[3], poses[4], poses[5]});
        }
    } catch (const std::invalid_argument& e) {
        io.err << "zstarctl: calibration failed: " << e.what() << "\n";
        return 1;
    }
    print_result(cal, options, poses.size(), io);
    if (current) {
        cal = compose(*current, cal);
        io.out << "  composed with " << options.current << ": bias " << vec_text(cal.bias_g, 5)
               << " g\n";
    }
    try {
        write_text_file(options.out, core::format_calibration(cal));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return 1;
    }
    std::error_code ec;
    const std::filesystem::path absolute = std::filesystem::absolute(options.out, ec);
    io.out << "wrote " << options.out << "\n"
           << "Use it: `calibration = " << (ec ? options.out : absolute.string())
           << "` in the [pipeline] section of zstard's configuration (or calibration.sensor"
           << options.sensor << " = ...), then restart zstard.\n"
           << std::flush;
    return 0;
}

}  // namespace zstar::ctl
