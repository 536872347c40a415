// Human-readable lines for the daemon's messages (locale-independent number formatting):
// the live stroke cursor, the finished-stroke line, devices, samples and the status table.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "zstar/proto/messages.hpp"

namespace zstar::ctl {

/// `value` with `decimals` digits after the point ("2.98"); "-0.00" prints as "0.00".
std::string fixed(double value, int decimals);
/// Always signed: "+1.23", "-0.40", "+0.00".
std::string signed_fixed(double value, int decimals);

/// "stroke 4: 2.98 cm +- 0.11  (dx +0.21 dy +2.97 cm)  0.58 s  confidence 0.93" — the length is
/// `distance` and "+- 0.11" its 1-sigma `uncertainty` in cm (1.5; left out when the daemon sends
/// none), the duration release - press (the time the button was held), and reasons follow
/// the confidence in parentheses when there are any. Sensors other than 0 get a
/// "sensor N " prefix.
std::string format_stroke(const proto::Stroke& stroke);

/// The live cursor: "stroke 4  ●  x +1.23 cm  y -0.40 cm" (no newline; provisional position).
std::string format_cursor(const proto::Position& position);

/// "receiver /dev/ttyACM0 connected" / "receiver /dev/ttyACM0 lost (absent)".
std::string format_device_event(const proto::Device& device);

/// One compact line per sample: "s0  12.342 s  acc  +0.016  +0.032  +0.984 g  buttons 1".
std::string format_sample(const proto::Sample& sample);

/// "sensor 0: 4 samples lost by the radio (from seq 1532), interpolated".
std::string format_gap(const proto::Gap& gap);

/// A two-column table of every scalar field of a STATUS line (in the daemon's order), then a
/// table per array of objects (per_client). It reads the line's JSON, not proto::Status, so that
/// fields this zstarctl does not know are shown as they come.
std::string format_status(std::string_view status_line);

/// The self-calibration of a STATUS (1.6), one line per sensor, e.g.
///   self-calibration: apply, kept in /var/lib/zstard/sensor0.cal.self
///     sensor 0: applied (21 rests, spread 48 deg, bias +12/-8/+31 mg, scale +1.2/-0.8/+0.3 %,
///       cross 0.4 %; |a| error 42.0 -> 1.0 mg, held out 1.3 mg, confidence 0.97)
///     sensor 1: collecting (5 of 12 rests, spread 3 of 30 deg)
std::string format_self_calibration(const proto::SelfCalibration& self_calibration);

/// One block per receiver of a DEVICES message, or a line saying there is none.
std::string format_devices(const proto::Devices& devices);

/// Limits the live cursor to about `max_hz` redraws per second of device time; a new stroke is
/// always drawn.
class CursorThrottle {
public:
    explicit CursorThrottle(double max_hz = 20.0)
        : period_s_(1.0 / max_hz) {}
    /// True if the position at device time `t` of `stroke` should be drawn now.
    bool due(unsigned sensor, std::uint32_t stroke, double t) noexcept;

private:
    double period_s_;
    bool any_ = false;
    unsigned sensor_ = 0;
    std::uint32_t stroke_ = 0;
    double last_t_ = 0;
};

}  // namespace zstar::ctl
