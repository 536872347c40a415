// Helpers shared by the subcommands: connect with the user-facing error, send the WATCH request,
// and the read loop with Ctrl-C, deadline and end-of-stream handling.
#pragma once

#include <chrono>
#include <functional>
#include <optional>
#include <string>

#include "zstar/proto/messages.hpp"
#include "zstar/proto/requests.hpp"

#include "commands.hpp"
#include "connection.hpp"

namespace zstar::ctl {

/// A connection, or nullopt after printing "zstarctl: <why>" to io.err.
std::optional<Connection> connect_or_report(const std::string& socket_path, Io& io);

/// connect_or_report(), then `watch` (proto::encode); nullopt after printing why. The
/// subcommands state enable, samples, positions, strokes and path every time, so that what
/// arrives never depends on the daemon's defaults.
std::optional<Connection> connect_and_watch(const std::string& socket_path,
                                            const proto::WatchRequest& watch,
                                            Io& io);

/// Warns on io.err when the daemon's protocol major differs from ours.
void check_version(const proto::Version& version, Io& io);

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

/// pump() for the daemon's messages (proto::decode): lines that are not a message this zstarctl
/// knows (not a JSON object, or a class it does not know) are skipped, and VERSION banners are
/// checked (check_version) without reaching `on_message`.
PumpEnd pump_messages(
    Connection& conn,
    Io& io,
    const std::function<bool(const proto::Message& message, const std::string& text)>& on_message,
    std::optional<std::chrono::steady_clock::time_point> deadline = std::nullopt,
    const std::function<void()>& on_tick = {});

}  // namespace zstar::ctl
