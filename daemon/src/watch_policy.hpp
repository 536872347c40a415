// One client's WATCH policy (proto/PROTOCOL.md, "WATCH fields"): which of the messages the
// daemon publishes this client takes, and which of their lines. Sans-I/O: no socket, no timer,
// no logger, no clock (the rate limit goes by the messages' device time); single-threaded.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "zstar/proto/messages.hpp"
#include "zstar/proto/requests.hpp"
#include "zstar/sensors.hpp"

namespace zstar::daemon {

/// How the fan-out treats a message.
enum class MessageKind : std::uint8_t {
    Sample,       ///< only to clients watching samples; rate-limited; dropped when a queue is full
    Position,     ///< only to clients watching positions; rate-limited; dropped when full
    StrokeStart,  ///< to clients watching strokes; never dropped (overflow disconnects)
    Stroke,       ///< to clients watching strokes; never dropped
    Gap,          ///< to watching clients; never dropped
    Device,       ///< to every client, watching or not; never dropped
};

/// SAMPLE and POSITION: rate-limited by WATCH, and dropped (counted) rather than queued past a
/// client's soft queue bound. Every other kind is delivered whole or the client disconnected.
[[nodiscard]] constexpr bool is_lossy(MessageKind kind) noexcept {
    return kind == MessageKind::Sample || kind == MessageKind::Position;
}

/// A message serialised once and shared by every client it goes to.
struct OutboundMessage {
    std::shared_ptr<const std::string> line;  ///< one JSON line, '\n' included
    /// The same message without the trajectory, for clients that asked for no paths (STROKE
    /// only; null otherwise).
    std::shared_ptr<const std::string> line_without_path;
    MessageKind kind = MessageKind::Device;
    int sensor = -1;  ///< -1: not about one sensor
    double t = 0;     ///< device seconds (rate limiting of SAMPLE/POSITION)
};

/// A client's WATCH state and what follows from it for each published message. The queue is
/// not its business: a message it says the client takes may still be dropped (a SAMPLE over
/// the soft queue bound); only what taken() is told about counts for the rate limit.
class WatchPolicy {
public:
    using Line = std::shared_ptr<const std::string>;

    enum class Verdict : std::uint8_t {
        Ignore,  ///< not watched: a kind, or a sensor, the client did not ask for
        Skip,    ///< watched, but left out by the client's `rate` (STATUS `skipped`)
        Take,    ///< to be queued: line() says which line
    };

    WatchPolicy() noexcept;

    /// A WATCH request: changes the fields it names, keeps the others. A new `rate` restarts
    /// the rate limit (the next SAMPLE and POSITION of every sensor are taken).
    void apply(const proto::WatchRequest& request) noexcept;

    /// Whether the client takes `m`. DEVICE always; the others only with `enable`, their kind
    /// watched and (for a message about one sensor) that sensor watched; a SAMPLE or POSITION
    /// is skipped if it comes less than 1/rate after the last one taken of its kind and sensor,
    /// by device time (a message older than that one is taken: the device time went back).
    [[nodiscard]] Verdict decide(const OutboundMessage& m) const noexcept;

    /// `m`, which decide() said to take, is queued: the rate limit of its kind and sensor
    /// counts from its device time. Nothing for kinds that are not rate-limited.
    void taken(const OutboundMessage& m) noexcept;

    /// The line to queue: a STROKE without its path for a client that asked for no paths
    /// (when the message has one), otherwise `m.line`. A reference into `m`.
    [[nodiscard]] const Line& line(const OutboundMessage& m) const noexcept;

    /// The policy as the WATCH reply states it.
    [[nodiscard]] const proto::Watch& watch() const noexcept { return watch_; }
    [[nodiscard]] bool enabled() const noexcept { return watch_.enable; }

private:
    /// Rate-limit slots: one per sensor, plus one for messages about no particular sensor.
    static constexpr std::size_t kSlots = kMaxSensors + 1;

    void restart_rate_limit() noexcept;
    [[nodiscard]] static std::size_t slot_of(int sensor) noexcept;

    proto::Watch watch_;
    /// Device time of the last SAMPLE [0] / POSITION [1] taken, per sensor slot; NaN: none
    /// since the rate last changed.
    std::array<std::array<double, kSlots>, 2> last_t_{};
};

}  // namespace zstar::daemon
