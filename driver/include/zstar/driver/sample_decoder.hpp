// Turns burst frames into samples: unwrapped device time, sequence numbers, gaps from lost
// frames, g from the receiver's calibration, buttons through the configured bit map.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>

#include "zstar/driver/frame.hpp"
#include "zstar/driver/receiver_config.hpp"
#include "zstar/driver/timestamp.hpp"
#include "zstar/sensors.hpp"

namespace zstar::driver {

/// Per-axis calibration from `K`: raw reading at 0 g and at +1 g.
struct AxisCalibration {
    std::array<std::int32_t, 3> zero_g{0, 0, 0};
    std::array<std::int32_t, 3> one_g{63, 63, 63};
    bool mode16 = false;  ///< layout the values were read in
    bool from_device = false;
};

/// One decoded acceleration sample.
struct Sample {
    std::uint8_t sensor = 0;
    std::uint32_t epoch = 0;  ///< increments at every (re)connect; seq/time restart with it
    std::uint64_t seq = 0;    ///< sample slot since the epoch's first frame, lost ones counted
    std::chrono::nanoseconds device_time{0};  ///< receiver time since the epoch's first frame
    std::array<std::int16_t, 3> counts{};
    std::array<double, 3> accel_g{};  ///< from the receiver's K calibration
    std::uint8_t buttons = 0;         ///< bit i = button i+1 pressed (after the configured bit map)
    std::uint8_t frame_status = 0;
    bool polled = false;  ///< from `v` polling: device_time is host time
};

/// Frames lost between two received frames of one sensor.
struct Gap {
    std::uint8_t sensor = 0;
    std::uint32_t epoch = 0;
    std::uint32_t lost_frames = 0;
    std::uint64_t lost_samples = 0;
    std::uint64_t first_lost_seq = 0;
    std::chrono::nanoseconds from{0};  ///< device time of the last sample before the gap
    std::chrono::nanoseconds to{0};    ///< device time of the first sample after it
};

/// Receives decoded samples and gap events.
class SampleSink {
public:
    virtual ~SampleSink() = default;
    virtual void on_sample(const Sample& sample) = 0;
    virtual void on_gap(const Gap& gap) = 0;
};

struct DecoderStats {
    std::uint64_t frames = 0;
    std::uint64_t samples = 0;
    std::uint64_t gaps = 0;
    std::uint64_t lost_frames = 0;
    std::uint64_t lost_samples = 0;
    std::uint64_t duplicate_frames = 0;
    std::uint64_t backwards_frames = 0;
    std::uint64_t layout_mismatches = 0;  ///< 16-bit frames in 8-bit mode or vice versa
};

/// The calibration assumed until `K` is read: 0 g = 0, 1 g = default_counts_per_g (shifted into
/// the high byte in 16-bit mode).
AxisCalibration default_calibration(const ReceiverConfig& config);

/// Parses a `K` reply (9 bytes in 8-bit mode, 15 in 16-bit mode). Nullopt if the echo letters
/// are wrong or an axis has 0 g == 1 g (then the default calibration stays in force).
std::optional<AxisCalibration> parse_calibration(const Reply& reply, bool mode16) noexcept;

/// Per-sensor decoding state for one epoch (one connection, or one file). No I/O, no allocation.
class SampleDecoder {
public:
    explicit SampleDecoder(const ReceiverConfig& config);

    /// Starts a new epoch: clocks restart, calibrations return to the defaults.
    void reset(std::uint32_t epoch) noexcept;
    void set_calibration(std::uint8_t sensor, const AxisCalibration& calibration) noexcept;
    [[nodiscard]] const AxisCalibration& calibration(std::uint8_t sensor) const noexcept {
        return calibrations_[sensor & 0x0FU];
    }

    /// Emits a Gap (if frames were lost) and the frame's samples to `sink`. Returns false when
    /// the frame was dropped as a duplicate or a step back in time. `since_last`: host time
    /// since this sensor's previous accepted frame arrived, if the host watched all along
    /// (TimestampUnwrapper::step: it measures silences longer than half a timer wrap).
    bool decode(const BurstFrame& frame,
                SampleSink& sink,
                std::optional<std::chrono::nanoseconds> since_last = std::nullopt) noexcept;

    /// Counts to g for one axis; `frame_mode16` is the layout the counts came in.
    [[nodiscard]] double to_g(std::int32_t counts,
                              unsigned axis,
                              const AxisCalibration& cal,
                              bool frame_mode16) const noexcept;
    /// Frame status byte to buttons (bit i = button i+1).
    [[nodiscard]] std::uint8_t map_buttons(std::uint8_t status) const noexcept;

    [[nodiscard]] std::uint32_t epoch() const noexcept { return epoch_; }
    [[nodiscard]] const DecoderStats& stats() const noexcept { return stats_; }

private:
    ReceiverConfig config_;
    DecoderStats stats_;
    std::uint32_t epoch_ = 0;
    std::array<TimestampUnwrapper, kMaxSensors> clocks_{};
    std::array<AxisCalibration, kMaxSensors> calibrations_{};
    /// Per sensor, axis and frame layout (8/16-bit): g = counts * gain - offset, precomputed
    /// from the calibration so the per-sample path has no division.
    struct Linear {
        double gain = 0;
        double offset = 0;
    };
    std::array<std::array<std::array<Linear, 2>, 3>, kMaxSensors> linear_{};
    void update_linear(unsigned sensor) noexcept;
    std::array<std::chrono::nanoseconds, kMaxSensors> last_sample_time_{};
};

}  // namespace zstar::driver
