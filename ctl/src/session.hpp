// Helpers shared by the subcommands: connect with the user-facing error, build WATCH requests,
// and the read loop with Ctrl-C, deadline and end-of-stream handling.
#pragma once

#include <chrono>
#include <functional>
#include <optional>
#include <string>

#include "commands.hpp"
#include "connection.hpp"
#include "decode.hpp"

namespace zstar::ctl {

/// A connection, or nullopt after printing "zstarctl: <why>" to io.err.
std::optional<Connection> connect_or_report(const std::string& socket_path, Io& io);

/// What a ?WATCH asks for (PROTOCOL.md requests).
struct WatchFlags {
    bool samples = false;
    bool positions = true;
    bool strokes = true;
    bool path = false;
    std::optional<int> sensor;
    std::optional<double> rate_hz;
};

/// connect_or_report(), then the ?WATCH request for `flags`; nullopt after printing why.
std::optional<Connection> connect_and_watch(const std::string& socket_path,
                                            const WatchFlags& flags,
                                            Io& io);
/// "?WATCH={"enable":true,...};\n"
std::string watch_request(const WatchFlags& flags);

/// Warns on io.err when the daemon's protocol major differs from ours.
void check_version(const ServerLine& line, Io& io);

enum class PumpEnd {
    Finished,  ///< on_line returned false
    Stopped,   ///< io.stop_requested()
    Closed,    ///< the daemon closed the connection
    Deadline,  ///< `deadline` passed
};
/// Hands each line to `on_line` until it returns false, the user stops, the daemon closes or
/// `deadline` passes; `on_tick` (optional) runs after each line or idle slice (<= 100 ms).
PumpEnd pump(Connection& conn,
             Io& io,
             const std::function<bool(const std::string&)>& on_line,
             std::optional<std::chrono::steady_clock::time_point> deadline = std::nullopt,
             const std::function<void()>& on_tick = {});

/// pump() for the daemon's messages: lines that are not a JSON object with a "class" are
/// skipped, and VERSION banners are checked (check_version) without reaching `on_message`.
PumpEnd pump_messages(
    Connection& conn,
    Io& io,
    const std::function<bool(const ServerLine& line, const std::string& text)>& on_message,
    std::optional<std::chrono::steady_clock::time_point> deadline = std::nullopt,
    const std::function<void()>& on_tick = {});

}  // namespace zstar::ctl
