// Unwraps 24-bit receiver timestamps into monotonic device time (contract in timestamp.hpp).
#include "zstar/driver/timestamp.hpp"

#include <cmath>

#include "zstar/driver/frame.hpp"

namespace zstar::driver {

TimestampStep TimestampUnwrapper::step(std::uint32_t ticks24) noexcept {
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
    if (delta > kTimestampModulo / 2) {
        result.kind = TimestampStep::Kind::Backwards;
        return result;
    }
    // A non-positive period would divide by zero; fall back to the radio period (the config is
    // not validated because the constructor is noexcept).
    const double period =
        config_.frame_period_ticks > 0.0 ? config_.frame_period_ticks : kRadioPeriodTicks;
    // delta <= 2^23, so the quotient fits easily; llround rounds half away from zero.
    const auto frames =
        static_cast<std::uint64_t>(std::llround(static_cast<double>(delta) / period));
    if (frames == 0) {
        result.kind = TimestampStep::Kind::Duplicate;
        return result;
    }
    last_raw_ = raw;
    device_ticks_ += delta;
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
