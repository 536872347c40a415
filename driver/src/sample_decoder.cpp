// Frame-to-sample decoding shared by the live session and offline replay.
#include "zstar/driver/sample_decoder.hpp"

#include <cmath>

namespace zstar::driver {

AxisCalibration default_calibration(const ReceiverConfig& config) {
    AxisCalibration cal;
    cal.mode16 = config.mode16;
    const double scale =
        config.mode16 ? std::ldexp(1.0, static_cast<int>(config.justify_shift)) : 1.0;
    const auto one = static_cast<std::int32_t>(std::lround(config.default_counts_per_g * scale));
    cal.zero_g = {0, 0, 0};
    cal.one_g = {one, one, one};
    return cal;
}

std::optional<AxisCalibration> parse_calibration(const Reply& reply, bool mode16) noexcept {
    static constexpr std::array<char, 3> kLetters{'X', 'Y', 'Z'};
    const std::size_t stride = mode16 ? 5 : 3;
    if (reply.size < 3 * stride) {
        return std::nullopt;
    }
    AxisCalibration cal;
    cal.mode16 = mode16;
    cal.from_device = true;
    for (unsigned axis = 0; axis < 3; ++axis) {
        const std::size_t at = axis * stride;
        if (reply.bytes[at] != static_cast<std::uint8_t>(kLetters[axis])) {
            return std::nullopt;
        }
        if (mode16) {
            cal.zero_g[axis] = static_cast<std::int16_t>(
                static_cast<std::uint16_t>((reply.bytes[at + 1] << 8U) | reply.bytes[at + 2]));
            cal.one_g[axis] = static_cast<std::int16_t>(
                static_cast<std::uint16_t>((reply.bytes[at + 3] << 8U) | reply.bytes[at + 4]));
        } else {
            cal.zero_g[axis] = static_cast<std::int8_t>(reply.bytes[at + 1]);
            cal.one_g[axis] = static_cast<std::int8_t>(reply.bytes[at + 2]);
        }
        if (cal.one_g[axis] == cal.zero_g[axis]) {
            return std::nullopt;
        }
    }
    return cal;
}

SampleDecoder::SampleDecoder(const ReceiverConfig& config)
    : config_(config) {
    reset(0);
}

void SampleDecoder::reset(std::uint32_t epoch) noexcept {
    epoch_ = epoch;
    for (auto& clock : clocks_) {
        clock = TimestampUnwrapper(TimestampConfig{config_.frame_period_ticks});
    }
    calibrations_.fill(default_calibration(config_));
    last_sample_time_.fill(std::chrono::nanoseconds{0});
    for (unsigned sensor = 0; sensor < kMaxSensors; ++sensor) {
        update_linear(sensor);
    }
}

void SampleDecoder::update_linear(unsigned sensor) noexcept {
    // to_g(c) = (c * k - zero) / (one - zero) with k the layout factor: linear in c.
    const AxisCalibration& cal = calibrations_[sensor];
    for (unsigned axis = 0; axis < 3; ++axis) {
        for (unsigned layout = 0; layout < 2; ++layout) {
            const double at0 = to_g(0, axis, cal, layout == 1);
            const double at1 = to_g(1, axis, cal, layout == 1);
            linear_[sensor][axis][layout] = Linear{at1 - at0, -at0};
        }
    }
}

void SampleDecoder::set_calibration(std::uint8_t sensor,
                                    const AxisCalibration& calibration) noexcept {
    calibrations_[sensor & 0x0FU] = calibration;
    update_linear(sensor & 0x0FU);
}

bool SampleDecoder::decode(const BurstFrame& frame,
                           SampleSink& sink,
                           std::optional<std::chrono::nanoseconds> since_last) noexcept {
    const unsigned sensor = frame.sensor & 0x0FU;
    const unsigned n = frame.sample_count;
    if (n == 0 || n > kMaxSamplesPerFrame) {
        return false;  // the framer never produces this; guard the arithmetic below anyway
    }
    std::optional<std::uint64_t> elapsed_ticks;
    if (since_last && since_last->count() > 0) {
        elapsed_ticks = static_cast<std::uint64_t>(since_last->count() / kTickNanoseconds);
    }
    const TimestampStep ts = clocks_[sensor].step(frame.ticks, elapsed_ticks);
    if (ts.kind == TimestampStep::Kind::Duplicate) {
        ++stats_.duplicate_frames;
        return false;
    }
    if (ts.kind == TimestampStep::Kind::Backwards) {
        ++stats_.backwards_frames;
        return false;
    }
    ++stats_.frames;
    if (frame.mode16 != config_.mode16) {
        ++stats_.layout_mismatches;
    }
    const auto frame_time =
        std::chrono::nanoseconds(static_cast<std::int64_t>(ts.device_ticks) * kTickNanoseconds);
    // Samples of one frame are spread over its radio period, oldest first.
    const auto sample_step = std::chrono::nanoseconds(
        std::llround(config_.frame_period_ticks * static_cast<double>(kTickNanoseconds) / n));
    const std::uint64_t first_seq = ts.frame_index * n;

    if (ts.kind == TimestampStep::Kind::Gap) {
        Gap gap;
        gap.sensor = static_cast<std::uint8_t>(sensor);
        gap.epoch = epoch_;
        gap.lost_frames = ts.lost_frames;
        gap.lost_samples = static_cast<std::uint64_t>(ts.lost_frames) * n;
        gap.first_lost_seq = first_seq - gap.lost_samples;
        gap.from = last_sample_time_[sensor];
        gap.to = frame_time;
        ++stats_.gaps;
        stats_.lost_frames += ts.lost_frames;
        stats_.lost_samples += gap.lost_samples;
        sink.on_gap(gap);
    }

    const auto& linear = linear_[sensor];
    const unsigned layout = frame.mode16 ? 1U : 0U;
    Sample sample;
    sample.sensor = static_cast<std::uint8_t>(sensor);
    sample.epoch = epoch_;
    sample.frame_status = frame.frame_status;
    sample.buttons = map_buttons(frame.frame_status);
    for (unsigned k = 0; k < n; ++k) {
        sample.seq = first_seq + k;
        sample.device_time = frame_time + sample_step * k;
        sample.counts = frame.samples[k].counts;
        for (unsigned axis = 0; axis < 3; ++axis) {
            const Linear& l = linear[axis][layout];
            sample.accel_g[axis] = static_cast<double>(sample.counts[axis]) * l.gain - l.offset;
        }
        ++stats_.samples;
        sink.on_sample(sample);
    }
    last_sample_time_[sensor] = sample.device_time;
    return true;
}

double SampleDecoder::to_g(std::int32_t counts,
                           unsigned axis,
                           const AxisCalibration& cal,
                           bool frame_mode16) const noexcept {
    double c = counts;
    const double shift = std::ldexp(1.0, static_cast<int>(config_.justify_shift));
    if (frame_mode16 && !cal.mode16) {
        c /= shift;
    } else if (!frame_mode16 && cal.mode16) {
        c *= shift;
    }
    const double zero = cal.zero_g[axis];
    return (c - zero) / (static_cast<double>(cal.one_g[axis]) - zero);
}

std::uint8_t SampleDecoder::map_buttons(std::uint8_t status) const noexcept {
    unsigned buttons = 0;
    for (unsigned i = 0; i < config_.button_bits.size(); ++i) {
        if (((static_cast<unsigned>(status) >> (config_.button_bits[i] & 7U)) & 1U) != 0) {
            buttons |= 1U << i;
        }
    }
    return static_cast<std::uint8_t>(buttons);
}

}  // namespace zstar::driver
