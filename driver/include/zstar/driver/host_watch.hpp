// Whether the host watched a sensor's silence all along: the host-time hint that lets
// TimestampUnwrapper measure silences longer than half a timer wrap, shared by the live session
// (ReceiverProtocol) and offline decoding (CaptureDecoder) so that both count them alike.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>

#include "zstar/driver/receiver_config.hpp"
#include "zstar/sensors.hpp"

namespace zstar::driver {

/// Per sensor: when its last accepted frame arrived, as long as the host has been running since
/// (no pause between two wake-ups longer than `away_after`). Host time on any monotonic scale:
/// steady_clock's live, a capture's record times offline. No I/O, no allocation.
class HostWatch {
public:
    using Time = std::chrono::nanoseconds;

    /// The longest pause of a host that kept running: while a port is open the session's timers
    /// wake it at least every min(keepalive, rearm) (3 s by default; a capture then holds the
    /// `X` or `C` they send), so twice that plus a second.
    [[nodiscard]] static std::chrono::nanoseconds away_after(const ReceiverConfig& config) {
        return 2 * std::min(config.keepalive_interval, config.rearm_after) +
               std::chrono::seconds(1);
    }

    explicit HostWatch(std::chrono::nanoseconds away_after) noexcept
        : away_after_(away_after) {}

    /// A new session: no frame has been watched yet; `now` counts as a wake-up.
    void reset(Time now) noexcept {
        forget();
        last_wakeup_ = now;
    }
    /// The host ran at `now` (bytes read or written, a timer). After a longer pause it did not
    /// run (stopped, suspended, starved): frames read now may have waited in buffers, so host
    /// time says nothing about radio time, and what was watched is forgotten.
    void wake(Time now) noexcept {
        if (now - last_wakeup_ > away_after_) {
            forget();
        }
        last_wakeup_ = std::max(last_wakeup_, now);
    }
    /// Host time since `sensor`'s last accepted frame arrived, if the host watched all along:
    /// the `since_last` of SampleDecoder::decode for a frame that arrived at `now`.
    [[nodiscard]] std::optional<std::chrono::nanoseconds> since_last(std::uint8_t sensor,
                                                                     Time now) const noexcept {
        const auto& watched = watched_[sensor & 0x0FU];
        if (!watched) {
            return std::nullopt;
        }
        return now - *watched;
    }
    /// `sensor`'s frame that arrived at `now` was accepted by the decoder.
    void accepted(std::uint8_t sensor, Time now) noexcept { watched_[sensor & 0x0FU] = now; }
    /// Host time is unknown from here on: no hint until the sensors' next accepted frames.
    void forget() noexcept { watched_.fill(std::nullopt); }

private:
    std::chrono::nanoseconds away_after_;
    std::array<std::optional<Time>, kMaxSensors> watched_{};
    Time last_wakeup_{};
};

}  // namespace zstar::driver
