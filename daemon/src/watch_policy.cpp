#include "watch_policy.hpp"

#include <cmath>
#include <limits>

namespace zstar::daemon {
namespace {

/// Slack on the rate limit, seconds of device time: samples 1/120 s apart are never split by
/// rounding (a rate of 10 Hz keeps every 12th sample at 120 Hz).
constexpr double kRateEpsilon = 1e-4;

/// The row of last_t_ for a rate-limited kind.
std::size_t row_of(MessageKind kind) noexcept {
    return kind == MessageKind::Sample ? 0 : 1;
}

}  // namespace

WatchPolicy::WatchPolicy() noexcept {
    restart_rate_limit();
}

void WatchPolicy::apply(const proto::WatchRequest& request) noexcept {
    watch_.enable = request.enable.value_or(watch_.enable);
    watch_.samples = request.samples.value_or(watch_.samples);
    watch_.positions = request.positions.value_or(watch_.positions);
    watch_.strokes = request.strokes.value_or(watch_.strokes);
    watch_.sensor = request.sensor.value_or(watch_.sensor);
    watch_.path = request.path.value_or(watch_.path);
    if (request.rate && *request.rate != watch_.rate) {
        watch_.rate = *request.rate;
        restart_rate_limit();
    }
}

WatchPolicy::Verdict WatchPolicy::decide(const OutboundMessage& m) const noexcept {
    const bool sensor_ok = watch_.sensor < 0 || m.sensor < 0 || m.sensor == watch_.sensor;
    bool wanted = false;
    switch (m.kind) {
        case MessageKind::Sample:
            wanted = watch_.enable && watch_.samples && sensor_ok;
            break;
        case MessageKind::Position:
            wanted = watch_.enable && watch_.positions && sensor_ok;
            break;
        case MessageKind::StrokeStart:
        case MessageKind::Stroke:
            wanted = watch_.enable && watch_.strokes && sensor_ok;
            break;
        case MessageKind::Gap:
            wanted = watch_.enable && sensor_ok;
            break;
        case MessageKind::Device:
            wanted = true;
            break;
    }
    if (!wanted) {
        return Verdict::Ignore;
    }
    if (is_lossy(m.kind) && watch_.rate > 0) {
        const double last = last_t_[row_of(m.kind)][slot_of(m.sensor)];
        if (!std::isnan(last) && m.t >= last && m.t - last < 1.0 / watch_.rate - kRateEpsilon) {
            return Verdict::Skip;
        }
    }
    return Verdict::Take;
}

void WatchPolicy::taken(const OutboundMessage& m) noexcept {
    if (is_lossy(m.kind)) {
        last_t_[row_of(m.kind)][slot_of(m.sensor)] = m.t;
    }
}

const WatchPolicy::Line& WatchPolicy::line(const OutboundMessage& m) const noexcept {
    return m.kind == MessageKind::Stroke && !watch_.path && m.line_without_path
               ? m.line_without_path
               : m.line;
}

void WatchPolicy::restart_rate_limit() noexcept {
    for (auto& row : last_t_) {
        row.fill(std::numeric_limits<double>::quiet_NaN());
    }
}

std::size_t WatchPolicy::slot_of(int sensor) noexcept {
    return sensor >= 0 && sensor <= kMaxSensorIndex ? static_cast<std::size_t>(sensor) : kSlots - 1;
}

}  // namespace zstar::daemon
