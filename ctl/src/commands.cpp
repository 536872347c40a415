// watch, status, devices, record and plot: a request, then a loop over the daemon's lines.
#include "commands.hpp"

#include <cstdint>
#include <deque>
#include <fstream>
#include <functional>
#include <istream>
#include <ostream>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "zstar/proto/codec.hpp"
#include "zstar/proto/messages.hpp"
#include "zstar/proto/requests.hpp"
#include "zstar/version.hpp"

#include "connection.hpp"
#include "format.hpp"
#include "session.hpp"
#include "svg_plot.hpp"

namespace zstar::ctl {

const char* release() {
    return kRelease;
}

std::optional<Connection> connect_or_report(const std::string& socket_path, Io& io) {
    try {
        return Connection(socket_path);
    } catch (const ConnectError& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return std::nullopt;
    }
}

std::optional<Connection> connect_and_watch(const std::string& socket_path,
                                            const proto::WatchRequest& watch,
                                            Io& io) {
    std::optional<Connection> conn = connect_or_report(socket_path, io);
    if (!conn) {
        return std::nullopt;
    }
    try {
        conn->send(proto::encode(watch));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return std::nullopt;
    }
    return conn;
}

void check_version(const proto::Version& v, Io& io) {
    if (v.proto_major != proto::kProtoMajor) {
        io.err << "zstarctl: warning: zstard " << v.release << " speaks protocol " << v.proto_major
               << "." << v.proto_minor << ", this zstarctl protocol " << proto::kProtoMajor
               << ".x; output may be incomplete\n";
    }
}

PumpEnd pump(Connection& conn,
             Io& io,
             const std::function<bool(const std::string&)>& on_line,
             std::optional<std::chrono::steady_clock::time_point> deadline,
             const std::function<void()>& on_tick) {
    constexpr std::chrono::milliseconds kSlice{100};
    std::string line;
    while (true) {
        if (io.stop_requested()) {
            return PumpEnd::Stopped;
        }
        auto slice = kSlice;
        if (deadline) {
            const auto now = std::chrono::steady_clock::now();
            if (now >= *deadline) {
                return PumpEnd::Deadline;
            }
            slice =
                std::min(slice,
                         std::chrono::duration_cast<std::chrono::milliseconds>(*deadline - now) +
                             std::chrono::milliseconds(1));
        }
        switch (conn.read_line(line, slice)) {
            case Connection::Read::Line:
                if (!on_line(line)) {
                    return PumpEnd::Finished;
                }
                break;
            case Connection::Read::Timeout:
                break;
            case Connection::Read::Closed:
                return PumpEnd::Closed;
        }
        if (on_tick) {
            on_tick();
        }
    }
}

PumpEnd pump_messages(
    Connection& conn,
    Io& io,
    const std::function<bool(const proto::Message& message, const std::string& text)>& on_message,
    std::optional<std::chrono::steady_clock::time_point> deadline,
    const std::function<void()>& on_tick) {
    const auto on_line = [&](const std::string& text) {
        const proto::Decoded decoded = proto::decode(text);
        const auto* message = std::get_if<proto::Message>(&decoded);
        if (message == nullptr) {
            return true;  // not a JSON object, or a newer daemon's class
        }
        if (const auto* version = std::get_if<proto::Version>(message)) {
            check_version(*version, io);
            return true;
        }
        return on_message(*message, text);
    };
    return pump(conn, io, on_line, deadline, on_tick);
}

// --- watch -------------------------------------------------------------------------------------

int run_watch(const std::string& socket_path, const WatchOptions& options, Io& io) {
    const proto::WatchRequest watch{.enable = true,
                                    .samples = options.samples,
                                    .positions = true,
                                    .strokes = true,
                                    .sensor = options.sensor,
                                    .rate = options.rate_hz,
                                    .path = options.path};
    std::optional<Connection> conn = connect_and_watch(socket_path, watch, io);
    if (!conn) {
        return 1;
    }

    CursorThrottle throttle;
    bool cursor_shown = false;
    // A full line must not land after a half-drawn cursor: erase the cursor first.
    auto clear_cursor = [&] {
        if (cursor_shown) {
            io.out << "\r\x1b[K";
            cursor_shown = false;
        }
    };
    auto draw_cursor = [&](const proto::Position& p) {
        io.out << "\r" << format_cursor(p) << "\x1b[K";
        cursor_shown = true;
    };

    const auto print_raw = [&](const std::string& text) {
        io.out << text << '\n' << std::flush;
        return true;
    };
    const auto on_message = [&](const proto::Message& message, const std::string&) {
        if (const auto* d = std::get_if<proto::Device>(&message)) {
            clear_cursor();
            io.out << format_device_event(*d) << '\n';
        } else if (const auto* list = std::get_if<proto::Devices>(&message)) {
            for (const proto::Device& device : list->devices) {
                clear_cursor();
                io.out << format_device_event(device) << '\n';
            }
        } else if (const auto* start = std::get_if<proto::StrokeStart>(&message)) {
            if (io.out_is_tty) {
                clear_cursor();
                draw_cursor(proto::Position{start->sensor, start->stroke, start->t, {}, true});
            }
        } else if (const auto* p = std::get_if<proto::Position>(&message)) {
            if (io.out_is_tty && throttle.due(p->sensor, p->stroke, p->t)) {
                draw_cursor(*p);
            }
        } else if (const auto* stroke = std::get_if<proto::Stroke>(&message)) {
            clear_cursor();
            io.out << format_stroke(*stroke) << '\n';
        } else if (const auto* sample = std::get_if<proto::Sample>(&message)) {
            if (options.samples) {
                clear_cursor();
                io.out << format_sample(*sample) << '\n';
            }
        } else if (const auto* gap = std::get_if<proto::Gap>(&message)) {
            clear_cursor();
            io.out << format_gap(*gap) << '\n';
        } else if (const auto* error = std::get_if<proto::Error>(&message)) {
            clear_cursor();
            io.err << "zstard: error: " << error->message << '\n';
        }
        // WATCH (the echo of our policy), replies nobody asked for, and classes this client does
        // not know (never passed on): ignored.
        io.out << std::flush;
        return true;
    };

    const PumpEnd end =
        options.json ? pump(*conn, io, print_raw) : pump_messages(*conn, io, on_message);
    clear_cursor();
    io.out << std::flush;
    if (end == PumpEnd::Closed) {
        io.err << "zstarctl: zstard closed the connection\n";
        return 1;
    }
    return 0;
}

// --- status, devices ---------------------------------------------------------------------------

namespace {

/// Sends `request` and waits for the first `Reply`; prints it with `format` (given the reply and
/// the line it came in), or the line itself with `json`.
template <typename Reply>
int ask(const std::string& socket_path,
        const proto::Request& request,
        bool json,
        const std::function<std::string(const Reply&, const std::string& text)>& format,
        Io& io) {
    const char* const cls = proto::class_name(proto::Message{Reply{}});
    std::optional<Connection> conn = connect_or_report(socket_path, io);
    if (!conn) {
        return 1;
    }
    try {
        conn->send(proto::encode(request));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return 1;
    }
    int rc = 1;
    bool answered = false;
    const auto on_message = [&](const proto::Message& message, const std::string& text) {
        if (const auto* reply = std::get_if<Reply>(&message)) {
            if (json) {
                io.out << text << '\n';
            } else {
                io.out << format(*reply, text);
            }
            answered = true;
            rc = 0;
            return false;
        } else if (const auto* error = std::get_if<proto::Error>(&message)) {
            io.err << "zstard: error: " << error->message << '\n';
            answered = true;
            return false;
        }
        return true;
    };
    constexpr std::chrono::seconds kAnswerTimeout{5};
    const PumpEnd end =
        pump_messages(*conn, io, on_message, std::chrono::steady_clock::now() + kAnswerTimeout);
    if (!answered) {
        if (end == PumpEnd::Closed) {
            io.err << "zstarctl: zstard closed the connection before answering\n";
        } else if (end == PumpEnd::Deadline) {
            io.err << "zstarctl: no " << cls << " answer from zstard within "
                   << kAnswerTimeout.count() << " s\n";
        }
        return end == PumpEnd::Stopped ? 0 : 1;
    }
    io.out << std::flush;
    return rc;
}

}  // namespace

int run_status(const std::string& socket_path, bool json, Io& io) {
    // The table is drawn from the line itself: it shows counters this zstarctl does not know.
    return ask<proto::Status>(
        socket_path,
        proto::StatusRequest{},
        json,
        [](const proto::Status&, const std::string& text) { return format_status(text); },
        io);
}

int run_devices(const std::string& socket_path, bool json, Io& io) {
    return ask<proto::Devices>(
        socket_path,
        proto::DevicesRequest{},
        json,
        [](const proto::Devices& devices, const std::string&) { return format_devices(devices); },
        io);
}

// --- record ------------------------------------------------------------------------------------

int run_record(const std::string& socket_path, const RecordOptions& options, Io& io) {
    std::ofstream file(options.file, std::ios::out | std::ios::trunc);
    if (!file) {
        io.err << "zstarctl: cannot write " << options.file << "\n";
        return 1;
    }
    const proto::WatchRequest watch{.enable = true,
                                    .samples = true,
                                    .positions = true,
                                    .strokes = true,
                                    .sensor = options.sensor,
                                    .rate = std::nullopt,
                                    .path = true};
    std::optional<Connection> conn = connect_and_watch(socket_path, watch, io);
    if (!conn) {
        return 1;
    }

    const auto start = std::chrono::steady_clock::now();
    std::uint64_t lines = 0, samples = 0, strokes = 0;
    auto progress = [&] {
        const double secs =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        return "recording " + options.file + ": " + std::to_string(samples) + " samples, " +
               std::to_string(strokes) + " strokes, " + fixed(secs, 1) + " s";
    };
    auto last_draw = start;
    const auto on_line = [&](const std::string& text) {
        file << text << '\n';
        ++lines;
        // Classify cheaply without parsing every sample: "class" is first on the daemon's lines,
        // but fall back to a parse for any other layout.
        if (text.rfind(R"({"class":"SAMPLE")", 0) == 0) {
            ++samples;
        } else {
            const proto::Decoded decoded = proto::decode(text);
            if (const auto* message = std::get_if<proto::Message>(&decoded)) {
                samples += std::holds_alternative<proto::Sample>(*message) ? 1U : 0U;
                strokes += std::holds_alternative<proto::Stroke>(*message) ? 1U : 0U;
                if (const auto* error = std::get_if<proto::Error>(message)) {
                    io.err << "zstard: error: " << error->message << '\n';
                }
            }
        }
        return true;
    };
    const auto on_tick = [&] {
        const auto now = std::chrono::steady_clock::now();
        if (io.out_is_tty && now - last_draw >= std::chrono::milliseconds(250)) {
            io.out << "\r" << progress() << "\x1b[K" << std::flush;
            last_draw = now;
        }
    };
    std::optional<std::chrono::steady_clock::time_point> deadline;
    if (options.duration_s) {
        deadline = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(*options.duration_s));
    }
    const PumpEnd end = pump(*conn, io, on_line, deadline, on_tick);
    file.flush();
    const bool written = static_cast<bool>(file);
    file.close();
    io.out << (io.out_is_tty ? "\r\x1b[K" : "") << progress() << " (" << lines << " lines)\n"
           << std::flush;
    if (!written) {
        io.err << "zstarctl: error writing " << options.file << "\n";
        return 1;
    }
    if (end == PumpEnd::Closed) {
        io.err << "zstarctl: zstard closed the connection; " << options.file
               << " holds what arrived\n";
        return 1;
    }
    return 0;
}

// --- plot --------------------------------------------------------------------------------------

namespace {

bool wanted(const proto::Stroke& s, const std::optional<int>& sensor) {
    return !sensor || *sensor < 0 || static_cast<int>(s.sensor) == *sensor;
}

int write_plot(const std::vector<PlotStroke>& strokes,
               const std::string& title,
               const std::string& out,
               Io& io) {
    const PlotLayout layout = compute_layout(strokes);
    std::ofstream file(out, std::ios::out | std::ios::trunc);
    file << render_svg(strokes, layout, title);
    file.close();
    if (!file) {
        io.err << "zstarctl: cannot write " << out << "\n";
        return 1;
    }
    io.out << "wrote " << out << " (" << strokes.size()
           << (strokes.size() == 1 ? " stroke)\n" : " strokes)\n") << std::flush;
    return 0;
}

/// How the history phase of a live plot ended.
enum class History {
    Drawn,    ///< the strokes are in: draw them
    Wait,     ///< none to draw (a reason was printed): wait for new ones
    Failed,   ///< the daemon went away or cannot be reached (printed)
    Stopped,  ///< the user stopped
};

/// Asks for the daemon's last `last` strokes (?STROKES, 1.4) and keeps them (`keep`). Says why
/// when it falls back to waiting, and when it has fewer strokes than asked.
History ask_history(Connection& conn,
                    const PlotOptions& options,
                    std::size_t last,
                    const std::function<void(const proto::Stroke&)>& keep,
                    std::size_t& kept,
                    Io& io) {
    proto::StrokesRequest request;
    request.last = static_cast<std::uint32_t>(last);
    request.sensor = options.sensor;
    request.path = true;
    try {
        conn.send(proto::encode(request));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return History::Failed;
    }
    std::optional<proto::Strokes> summary;
    std::optional<std::string> refused;
    const auto on_message = [&](const proto::Message& message, const std::string&) {
        if (const auto* s = std::get_if<proto::Stroke>(&message)) {
            if (wanted(*s, options.sensor)) {
                keep(*s);
                ++kept;
            }
        } else if (const auto* done = std::get_if<proto::Strokes>(&message)) {
            summary = *done;
            return false;
        } else if (const auto* error = std::get_if<proto::Error>(&message)) {
            refused = error->message;  // a daemon before 1.4: "unknown request ?STROKES"
            return false;
        }
        return true;
    };
    constexpr std::chrono::seconds kAnswerTimeout{5};
    const PumpEnd end =
        pump_messages(conn, io, on_message, std::chrono::steady_clock::now() + kAnswerTimeout);
    const std::string waiting = ": waiting for " + std::to_string(last) + " new " +
                                (last == 1 ? "stroke" : "strokes") + " instead\n";
    if (refused) {
        io.err << "zstarctl: zstard keeps no strokes to draw (it predates protocol 1.4; it "
                  "answered: "
               << *refused << ")" << waiting;
        return History::Wait;
    }
    if (!summary) {
        if (end == PumpEnd::Closed) {
            io.err << "zstarctl: zstard closed the connection\n";
            return History::Failed;
        }
        if (end == PumpEnd::Stopped) {
            return History::Stopped;
        }
        io.err << "zstarctl: no answer to ?STROKES from zstard within " << kAnswerTimeout.count()
               << " s" << waiting;
        return History::Wait;
    }
    if (kept == 0) {
        if (summary->limit == 0) {
            io.err << "zstarctl: zstard keeps no strokes (its daemon.stroke_history is 0)"
                   << waiting;
        } else {
            io.err << "zstarctl: zstard has no finished stroke"
                   << (options.sensor ? " of sensor " + std::to_string(*options.sensor) : "")
                   << " yet" << waiting;
        }
        return History::Wait;
    }
    if (kept < last) {
        io.out << "drew " << kept << " of the " << last << " strokes asked: ";
        if (last > summary->limit && kept >= summary->limit) {
            io.out << "zstard keeps " << summary->limit << " (daemon.stroke_history)\n";
        } else {
            io.out << "zstard had only " << kept
                   << (options.sensor ? " of sensor " + std::to_string(*options.sensor) : "")
                   << " (--wait waits for new ones)\n";
        }
    }
    return History::Drawn;
}

}  // namespace

int run_plot(const std::string& socket_path, const PlotOptions& options, Io& io) {
    const auto last = static_cast<std::size_t>(std::max(1, options.last));
    std::deque<PlotStroke> strokes;
    auto keep = [&](const proto::Stroke& s) {
        strokes.push_back(plot_stroke_from(s));
        if (strokes.size() > last) {
            strokes.pop_front();
        }
    };
    const auto draw = [&] {
        const std::vector<PlotStroke> v(strokes.begin(), strokes.end());
        return write_plot(
            v,
            "Last " + std::to_string(v.size()) + (v.size() == 1 ? " stroke" : " strokes"),
            options.out,
            io);
    };

    if (!options.from.empty()) {
        std::ifstream file(options.from);
        if (!file) {
            io.err << "zstarctl: cannot read " << options.from << "\n";
            return 1;
        }
        std::string text;
        while (std::getline(file, text)) {
            const proto::Decoded decoded = proto::decode(text);
            const auto* message = std::get_if<proto::Message>(&decoded);
            const auto* s = message != nullptr ? std::get_if<proto::Stroke>(message) : nullptr;
            if (s != nullptr && wanted(*s, options.sensor)) {
                keep(*s);
            }
        }
        if (strokes.empty()) {
            io.err << "zstarctl: no STROKE in " << options.from << "\n";
            return 1;
        }
        const std::vector<PlotStroke> v(strokes.begin(), strokes.end());
        return write_plot(
            v, "Last " + std::to_string(v.size()) + " strokes of " + options.from, options.out, io);
    }

    std::optional<Connection> conn = connect_or_report(socket_path, io);
    if (!conn) {
        return 1;
    }
    if (!options.wait) {
        // The strokes just made, from the daemon's history: drawn at once.
        std::size_t kept = 0;
        switch (ask_history(*conn, options, last, keep, kept, io)) {
            case History::Drawn:
                return draw();
            case History::Failed:
                return 1;
            case History::Stopped:
                return 0;
            case History::Wait:
                strokes.clear();  // a history cut short is not drawn: the new strokes are
                break;
        }
    }

    const proto::WatchRequest watch{.enable = true,
                                    .samples = false,
                                    .positions = false,
                                    .strokes = true,
                                    .sensor = options.sensor,
                                    .rate = std::nullopt,
                                    .path = true};
    try {
        conn->send(proto::encode(watch));
    } catch (const std::exception& e) {
        io.err << "zstarctl: " << e.what() << "\n";
        return 1;
    }
    io.out << "waiting for " << last << (last == 1 ? " stroke" : " strokes")
           << " (Ctrl-C draws those that have arrived)\n"
           << std::flush;
    const auto on_message = [&](const proto::Message& message, const std::string&) {
        if (const auto* s = std::get_if<proto::Stroke>(&message)) {
            if (wanted(*s, options.sensor)) {
                keep(*s);
                io.out << "[" << strokes.size() << "/" << last << "] " << format_stroke(*s) << "\n"
                       << std::flush;
            }
        } else if (const auto* error = std::get_if<proto::Error>(&message)) {
            io.err << "zstard: error: " << error->message << '\n';
        }
        return strokes.size() < last;
    };
    const PumpEnd end = pump_messages(*conn, io, on_message);
    if (strokes.empty()) {
        io.err << (end == PumpEnd::Closed ? "zstarctl: zstard closed the connection; "
                                          : "zstarctl: ")
               << "no stroke arrived, nothing to draw\n";
        return 1;
    }
    const int rc = draw();
    if (end == PumpEnd::Closed) {
        io.err << "zstarctl: zstard closed the connection\n";
        return 1;
    }
    return rc;
}

}  // namespace zstar::ctl
