// Unwraps 24-bit receiver timestamps into monotonic device time (contract in timestamp.hpp).
#include "zstar/driver/timestamp.hpp"

#include <cmath>

#include "zstar/driver/frame.hpp"

namespace zstar::driver {

TimestampStep TimestampUnwrapper::step(std::uint32_t ticks24,
                                       std::optional<std::uint64_t> elapsed) noexcept {
    const std::uint32_t raw = ticks24 % kTimestampModulo;
    TimestampStep result;
    if (!last_raw_) {
        last_raw_ = raw;
        device_ticks_ = 0;
        frame_index_ = 0;
        result.kind = TimestampStep::Kind::First;
        return result;
    }
    // Unsigned arithmetic gives the forward distance modulo 2^24 even across a wrap.
    const std::uint32_t delta = (raw - *last_raw_) % kTimestampModulo;
    result.device_ticks = device_ticks_;
    result.frame_index = frame_index_;
    std::uint64_t forward = delta;
    if (elapsed && *elapsed >= kHintFromTicks) {
        // A long silence watched by the host: add the whole wraps that bring the step nearest
        // to the host's measure (its error, milliseconds, is far below half a wrap).
        const double wraps =
            std::round((static_cast<double>(*elapsed) - static_cast<double>(delta)) /
                       static_cast<double>(kTimestampModulo));
        if (wraps < 0) {
            result.kind = TimestampStep::Kind::Backwards;  // an old frame, not a long silence
            return result;
        }
        forward += static_cast<std::uint64_t>(wraps) * kTimestampModulo;
    } else if (delta > kTimestampModulo / 2) {
        result.kind = TimestampStep::Kind::Backwards;
        return result;
    }
    // A non-positive period would divide by zero; fall back to the radio period (the config is
    // not validated because the constructor is noexcept).
    const double period =
        config_.frame_period_ticks > 0.0 ? config_.frame_period_ticks : kRadioPeriodTicks;
    // llround rounds half away from zero; forward is far below 2^53.
    const auto frames =
        static_cast<std::uint64_t>(std::llround(static_cast<double>(forward) / period));
    if (frames == 0) {
        result.kind = TimestampStep::Kind::Duplicate;
        return result;
    }
    last_raw_ = raw;
    device_ticks_ += forward;
    frame_index_ += frames;
    result.device_ticks = device_ticks_;
    result.frame_index = frame_index_;
    if (frames == 1) {
        result.kind = TimestampStep::Kind::Next;
    } else {
        result.kind = TimestampStep::Kind::Gap;
        result.lost_frames = static_cast<std::uint32_t>(frames - 1);
    }
    return result;
}

void TimestampUnwrapper::reset() noexcept {
    last_raw_.reset();
    device_ticks_ = 0;
    frame_index_ = 0;
}

}  // namespace zstar::driver
