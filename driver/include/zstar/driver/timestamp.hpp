// Unwraps the receiver's 24-bit frame timestamps into monotonic device time and finds lost frames.
#pragma once

#include <cstdint>
#include <optional>

namespace zstar::driver {

struct TimestampConfig {
    /// Expected ticks between two frames of one sensor (the 30 Hz radio period).
    double frame_period_ticks = 8333.333333333333;
};

/// What one new frame timestamp means.
struct TimestampStep {
    enum class Kind : std::uint8_t {
        First,      ///< first frame seen: device time starts here
        Next,       ///< the frame that follows the previous one
        Gap,        ///< frames were lost before this one (lost_frames > 0)
        Duplicate,  ///< same or nearly the same time as the previous frame: drop it
        Backwards,  ///< earlier than the previous frame (more than half a wrap back): drop it
    };
    Kind kind = Kind::First;
    std::uint64_t device_ticks = 0;  ///< unwrapped ticks since the first frame (0 for First)
    std::uint32_t lost_frames = 0;   ///< frames missing between the previous frame and this one
    std::uint64_t frame_index =
        0;  ///< 0-based frame slot since the first frame, lost ones included
};

/// One per sensor. Wraps are recovered modulo 2^24 ticks (67.1 s). From the device clock alone a
/// silence longer than half a wrap cannot be told apart from a backwards step (and is reported
/// as Backwards) or, beyond a wrap, from a shorter one; an `elapsed` hint resolves that.
class TimestampUnwrapper {
public:
    TimestampUnwrapper() noexcept = default;
    explicit TimestampUnwrapper(TimestampConfig config) noexcept
        : config_(config) {}

    /// Classifies `ticks24` (the frame's raw 24-bit time) against the previous accepted frame.
    /// Duplicate and Backwards steps do not advance the state.
    ///
    /// `elapsed`: ticks of host time since the previous accepted frame arrived, when the host
    /// watched all along (a host that was not running says nothing: the frames may have waited
    /// in buffers). Used only when it is at least kHintFromTicks, a quarter wrap (16.8 s; below,
    /// the device clock alone is right): the step forward is then `ticks24 - previous` plus the
    /// whole wraps that make it nearest to `elapsed`, and Backwards only if that is negative.
    [[nodiscard]] TimestampStep step(std::uint32_t ticks24,
                                     std::optional<std::uint64_t> elapsed = std::nullopt) noexcept;

    /// The shortest `elapsed` hint that step() uses: a quarter of the 2^24-tick wrap.
    static constexpr std::uint64_t kHintFromTicks = 1U << 22U;

    void reset() noexcept;
    [[nodiscard]] bool started() const noexcept { return last_raw_.has_value(); }

private:
    TimestampConfig config_;
    std::optional<std::uint32_t> last_raw_;
    std::uint64_t device_ticks_ = 0;
    std::uint64_t frame_index_ = 0;
};

}  // namespace zstar::driver
