// Streaming part of the stroke pipeline: per-sensor ring buffer, gap filling, causal FIR,
// debounced button segmentation, live positions, and when to hand a stroke to its solver.
#include "zstar/core/pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "zstar/core/attitude.hpp"
#include "zstar/core/rest_detector.hpp"

namespace zstar::core {
namespace {

std::uint64_t to_samples(double seconds, double rate_hz) {
    return static_cast<std::uint64_t>(std::llround(std::max(0.0, seconds) * rate_hz));
}

/// Rest before a press whose mean gives the live cursor's attitude.
constexpr double kLiveRestS = 0.3;
/// A gap longer than this many samples (2 s) restarts the sensor instead of being interpolated.
constexpr std::uint64_t kMaxFillSamples = 240;
/// The thesis's filter start-up: the first samples of a recording repeat the 21st filtered one.
constexpr std::uint64_t kThesisStartup = 20;

}  // namespace

std::string_view to_string(Method method) noexcept {
    return method == Method::Thesis ? "thesis" : "default";
}

struct Pipeline::SensorState {
    enum class Phase { Idle, InStroke, AwaitPost };

    explicit SensorState(const PipelineConfig& config)
        : ring(config.history_samples)
        , causal(config.fir) {
        record.reserve(config.history_samples);
        scratch.prepare(config.history_samples, config.default_method.fir);
    }

    std::vector<BufferedSample> ring;
    std::uint64_t count = 0;  ///< samples admitted since reset: index of the next one
    bool started = false;
    std::uint64_t last_seq = 0;
    BufferedSample last{};
    FirFilter causal;

    bool pressed = false;    ///< debounced state
    bool candidate = false;  ///< raw state waiting to hold long enough
    std::uint64_t candidate_since = 0;

    Phase phase = Phase::Idle;
    std::uint64_t press = 0;
    std::uint64_t release = 0;
    std::uint64_t rest_start = 0;  ///< first sample after the previous stroke's button window
    std::uint32_t stroke = 0;
    bool cut = false;  ///< the stroke was cut by max_stroke_s or the history

    Eigen::Matrix3d live_r = Eigen::Matrix3d::Identity();
    double live_g = 1.0;
    Eigen::Vector3d live_v{0, 0, 0};
    Eigen::Vector3d live_p{0, 0, 0};
    Eigen::Vector3d live_a{0, 0, 0};
    std::uint64_t live_next = 0;

    std::vector<BufferedSample> record;  ///< contiguous copy handed to the solver
    SolverScratch scratch;

    BufferedSample& at(std::uint64_t index) noexcept { return ring[index % ring.size()]; }
    [[nodiscard]] std::uint64_t oldest() const noexcept {
        return count > ring.size() ? count - ring.size() : 0;
    }
};

struct Pipeline::SelfCalibration {
    SelfCalibration(const PipelineConfig& config, const SensorCalibration& base)
        : detector(config.self_calibration, config.sample_rate_hz)
        , calibrator(config.self_calibration, base) {}

    RestDetector detector;
    SelfCalibrator calibrator;
    bool pending = false;  ///< a new calibration waits for the stroke in progress to end
};

Pipeline::Pipeline(const PipelineConfig& config)
    : config_(config) {
    // One rate: both filters are designed at the rate the samples arrive at (a FirConfig left at
    // its 120 Hz default would put the cut-off elsewhere on a stick configured for another rate).
    config_.fir.sample_rate_hz = config_.sample_rate_hz;
    config_.default_method.fir.sample_rate_hz = config_.sample_rate_hz;
    if (!(config_.sample_rate_hz > 0)) {
        throw std::invalid_argument("pipeline: sample_rate_hz must be positive");
    }
    if (!(config_.counts_per_g > 0)) {
        throw std::invalid_argument("pipeline: counts_per_g must be positive");
    }
    if (config_.button_mask == 0) {
        throw std::invalid_argument("pipeline: button_mask selects no button");
    }
    if (!(config_.max_stroke_s > 0) || !(config_.post_rest_s >= 0) ||
        !(config_.pre_rest_max_s >= 0) || !(config_.thesis_max_post_rest_s > 0)) {
        throw std::invalid_argument("pipeline: stroke and rest durations must be positive");
    }
    const auto window =
        to_samples(config_.pre_rest_max_s + config_.max_stroke_s + config_.post_rest_s,
                   config_.sample_rate_hz);
    if (config_.history_samples < 256 || window + 16 > config_.history_samples) {
        throw std::invalid_argument(
            "pipeline: history_samples must hold pre_rest_max_s + max_stroke_s + post_rest_s");
    }
    static_cast<void>(design_lowpass(config_.fir));  // validates the filter now
    for (std::size_t i = 0; i < kMaxSensors; ++i) {
        active_[i] = config_.has_sensor_calibration[i] ? config_.per_sensor_calibration[i]
                                                       : config_.calibration;
    }
    if (config_.self_calibration.mode != SelfCalibrationMode::Off) {
        // Validates the self-calibration's parameters now (throws std::invalid_argument).
        static_cast<void>(SelfCalibration(config_, active_[0]));
    }
    // Converted once here, not at every sample of a stroke.
    max_stroke_samples_ = to_samples(config_.max_stroke_s, config_.sample_rate_hz);
    post_wait_samples_ = to_samples(
        config_.method == Method::Thesis ? config_.thesis_max_post_rest_s : config_.post_rest_s,
        config_.sample_rate_hz);
}

Pipeline::~Pipeline() = default;
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;

Pipeline::SensorState& Pipeline::state(std::uint8_t sensor) {
    auto& slot = sensors_[sensor & 0x0FU];
    if (!slot) {
        slot = std::make_unique<SensorState>(config_);  // once per sensor, at its first sample
    }
    return *slot;
}

void Pipeline::reset_sensor(std::uint8_t sensor) noexcept {
    sensor &= 0x0FU;
    sensors_[sensor].reset();
    interrupt_rest(sensor);
}

const SelfCalibrator* Pipeline::self_calibrator(std::uint8_t sensor) const noexcept {
    const auto& sc = self_calibration_[sensor & 0x0FU];
    return sc ? &sc->calibrator : nullptr;
}

const SensorCalibration& Pipeline::active_calibration(std::uint8_t sensor) const noexcept {
    return active_[sensor & 0x0FU];
}

const SensorCalibration& Pipeline::base_calibration(std::uint8_t sensor) const noexcept {
    sensor &= 0x0FU;
    return config_.has_sensor_calibration[sensor] ? config_.per_sensor_calibration[sensor]
                                                  : config_.calibration;
}

Pipeline::SelfCalibration* Pipeline::self_calibration(std::uint8_t sensor) noexcept {
    auto& slot = self_calibration_[sensor];
    if (!slot && config_.self_calibration.mode != SelfCalibrationMode::Off) {
        try {
            slot = std::make_unique<SelfCalibration>(config_, base_calibration(sensor));
        } catch (...) {
            return nullptr;  // out of memory: no self-calibration for this sensor
        }
    }
    return slot.get();
}

void Pipeline::restore_self_calibration(std::uint8_t sensor,
                                        std::span<const RestObservation> rests) {
    sensor &= 0x0FU;
    if (config_.self_calibration.mode == SelfCalibrationMode::Off) {
        return;
    }
    if (!self_calibration_[sensor]) {
        self_calibration_[sensor] =
            std::make_unique<SelfCalibration>(config_, base_calibration(sensor));
    }
    ++self_calibration_changes_;
    if (self_calibration_[sensor]->calibrator.restore(rests) && applies_self_calibration()) {
        engage(sensor);
    }
}

bool Pipeline::applies_self_calibration() const noexcept {
    // The thesis method is the 2010 thesis as written: it keeps the configured calibration (its
    // rest is the whole gap between strokes, moves included), self-calibration only reports.
    return config_.self_calibration.mode == SelfCalibrationMode::Apply &&
           config_.method == Method::Default;
}

void Pipeline::on_rest(std::uint8_t sensor, const RestObservation& rest) noexcept {
    SelfCalibration& sc = *self_calibration_[sensor];
    ++stats_.rests;
    ++self_calibration_changes_;
    if (sc.calibrator.add_rest(rest) && applies_self_calibration()) {
        engage(sensor);
    }
}

void Pipeline::interrupt_rest(std::uint8_t sensor) noexcept {
    if (SelfCalibration* sc = self_calibration_[sensor].get(); sc != nullptr) {
        if (const auto rest = sc->detector.interrupt()) {
            on_rest(sensor, *rest);
        }
    }
}

void Pipeline::engage(std::uint8_t sensor) noexcept {
    SelfCalibration& sc = *self_calibration_[sensor];
    SensorState* s = sensors_[sensor].get();
    if (s != nullptr && s->phase != SensorState::Phase::Idle) {
        sc.pending = true;  // never inside a stroke: at its end (finish_stroke)
        return;
    }
    sc.pending = false;
    const SensorCalibration& next = sc.calibrator.calibration();
    const SensorCalibration& prev = active_[sensor];
    if (next.bias_g == prev.bias_g && next.matrix == prev.matrix) {
        return;
    }
    if (s != nullptr) {
        // The samples buffered since the last stroke are the next stroke's rest: re-calibrate
        // them (an affine map, exact up to rounding) so that its record is in one calibration.
        const Eigen::Matrix3d a = next.matrix * prev.matrix.inverse();
        const Eigen::Vector3d t = next.matrix * (prev.bias_g - next.bias_g);
        for (std::uint64_t i = std::max(s->rest_start, s->oldest()); i < s->count; ++i) {
            BufferedSample& b = s->at(i);
            b.accel_g = a * b.accel_g + t;
        }
        s->last.accel_g = a * s->last.accel_g + t;
    }
    active_[sensor] = next;
    ++stats_.calibration_switches;
    ++self_calibration_changes_;
}

void Pipeline::gap(const GapEvent& gap, EventSink& sink) noexcept {
    // The next sample's seq shows the hole and fills it; the event itself carries nothing more.
    static_cast<void>(gap);
    static_cast<void>(sink);
}

void Pipeline::push(const RawSample& raw, EventSink& sink) noexcept {
    const auto sensor = static_cast<std::uint8_t>(raw.sensor & 0x0FU);
    SensorState* sp = nullptr;
    try {
        sp = &state(sensor);
    } catch (...) {
        return;  // out of memory at a sensor's first sample: drop it
    }
    SensorState& s = *sp;
    const SensorCalibration& cal = active_[sensor];
    BufferedSample sample;
    sample.t_s = raw.t_s;
    sample.accel_g = cal.apply(raw.accel_g);
    const double saturation = static_cast<double>(config_.saturation_counts) / config_.counts_per_g;
    sample.saturated = raw.accel_g.cwiseAbs().maxCoeff() >= saturation - 1e-9;
    const bool raw_pressed = (raw.buttons & config_.button_mask) != 0;

    bool gap = false;
    if (s.started) {
        if (raw.seq <= s.last_seq) {
            ++stats_.out_of_order;
            return;
        }
        const std::uint64_t missing = raw.seq - s.last_seq - 1;
        if (missing > kMaxFillSamples) {
            // Too long to bridge: finish what is pending, say what was lost, and start the
            // sensor afresh (its stroke numbers go on).
            ++stats_.gaps_too_long;
            const std::uint64_t first_seq = s.last_seq + 1;
            flush_sensor(s, sensor, sink);
            reset_sensor(sensor);
            sink.on_event(GapFilled{sensor, first_seq, missing, false});
            push(raw, sink);
            return;
        }
        gap = missing > 0;
        if (missing > 0) {
            // Linear interpolation on the device-time grid; the button keeps its state.
            const BufferedSample before = s.last;
            const std::uint64_t first_seq = s.last_seq + 1;
            for (std::uint64_t k = 1; k <= missing; ++k) {
                const double w = static_cast<double>(k) / static_cast<double>(missing + 1);
                BufferedSample fill;
                fill.t_s = before.t_s + w * (sample.t_s - before.t_s);
                fill.accel_g = before.accel_g + w * (sample.accel_g - before.accel_g);
                fill.interpolated = true;
                admit(s, sensor, fill, s.candidate, first_seq + k - 1, sink);
            }
            stats_.interpolated_samples += missing;
            sink.on_event(GapFilled{sensor, first_seq, missing});
        }
    }
    s.started = true;
    admit(s, sensor, sample, raw_pressed, raw.seq, sink);
    // Rests for the self-calibration, on the raw readings: a held button, a saturated count
    // or a gap ends a rest. After admit: a calibration that engages here re-calibrates this
    // sample with the rest of the buffer.
    if (SelfCalibration* sc = self_calibration(sensor); sc != nullptr) {
        if (gap) {
            interrupt_rest(sensor);
        }
        if (const auto rest = sc->detector.push(raw.accel_g, !raw_pressed && !sample.saturated)) {
            on_rest(sensor, *rest);
        }
    }
}

void Pipeline::admit(SensorState& s,
                     std::uint8_t sensor,
                     BufferedSample sample,
                     bool raw_pressed,
                     std::uint64_t seq,
                     EventSink& sink) noexcept {
    const std::uint64_t index = s.count;
    if (config_.method == Method::Thesis) {
        // Only the thesis method reads the causal output (the default method filters the record
        // itself, zero-phase): the default method leaves causal_g at zero and saves the filter.
        sample.causal_g = s.causal.process(sample.accel_g);
        if (index == kThesisStartup) {
            // The filter's start-up transient is not a rest reading (reference implementation).
            for (std::uint64_t i = 0; i < kThesisStartup; ++i) {
                s.at(i).causal_g = sample.causal_g;
            }
        }
    }

    // Debounce: a change of the raw button must hold `debounce_samples` samples; the edge is
    // then placed at the first of them, and those samples are re-marked.
    std::optional<std::uint64_t> edge;
    if (raw_pressed == s.pressed) {
        s.candidate = s.pressed;
    } else {
        if (s.candidate != raw_pressed) {
            s.candidate = raw_pressed;
            s.candidate_since = index;
        }
        const std::uint64_t held = index - s.candidate_since + 1;
        if (held >= std::max(1U, config_.debounce_samples)) {
            s.pressed = raw_pressed;
            edge = s.candidate_since;
            for (std::uint64_t i = s.candidate_since; i < index; ++i) {
                s.at(i).pressed = s.pressed;
            }
        }
    }
    sample.pressed = s.pressed;
    s.at(index) = sample;
    s.last = sample;
    s.last_seq = seq;
    ++s.count;
    ++stats_.samples;

    if (config_.emit_samples) {
        sink.on_event(SampleOut{sensor,
                                seq,
                                sample.t_s,
                                sample.accel_g * kGravityMps2,
                                static_cast<std::uint8_t>(s.pressed ? config_.button_mask : 0),
                                sample.interpolated});
    }

    if (edge) {
        if (s.pressed) {
            if (s.phase == SensorState::Phase::AwaitPost) {
                finish_stroke(s, sensor, *edge, sink);  // its rest ends where this stroke begins
            }
            if (s.phase == SensorState::Phase::Idle) {
                on_press(s, sensor, *edge, sink);
            }
        } else if (s.phase == SensorState::Phase::InStroke) {
            s.phase = SensorState::Phase::AwaitPost;
            s.release = *edge;
        }
    }

    switch (s.phase) {
        case SensorState::Phase::InStroke:
            advance_live(s, sensor, sink);
            if (s.count - s.press >= max_stroke_samples_) {
                // Held too long: solve what there is; the rest of this press is ignored.
                s.cut = true;
                s.release = s.count;
                s.phase = SensorState::Phase::AwaitPost;
            }
            break;
        case SensorState::Phase::AwaitPost: {
            const std::uint64_t wait = post_wait_samples_;
            // The record [rest_start or press - pre, now) must still fit in the history.
            const bool history_full =
                s.count - std::max(s.rest_start, s.oldest()) + 2 >= s.ring.size();
            if (s.count - s.release >= wait || history_full) {
                finish_stroke(s, sensor, s.count, sink);
            }
            break;
        }
        case SensorState::Phase::Idle:
            break;
    }
}

void Pipeline::on_press(SensorState& s,
                        std::uint8_t sensor,
                        std::uint64_t edge,
                        EventSink& sink) noexcept {
    s.phase = SensorState::Phase::InStroke;
    s.press = edge;
    s.cut = false;
    s.stroke = ++last_stroke_[sensor];
    sink.on_event(StrokeStarted{sensor, s.stroke, s.at(edge).t_s});

    // Live cursor: attitude from the rest just before the press, gravity removed, integrated
    // without any correction. Provisional by nature.
    const auto rest = to_samples(kLiveRestS, config_.sample_rate_hz);
    const std::uint64_t lo = std::max({s.rest_start, s.oldest(), edge > rest ? edge - rest : 0});
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (std::uint64_t i = lo; i < edge; ++i) {
        mean += s.at(i).accel_g;
    }
    mean = edge > lo ? Eigen::Vector3d(mean / static_cast<double>(edge - lo)) : s.at(edge).accel_g;
    s.live_g = mean.norm() > 0.1 ? mean.norm() : 1.0;
    s.live_r = nav_from_gravity(mean);
    s.live_v.setZero();
    s.live_p.setZero();
    s.live_a = kGravityMps2 * (s.live_r * s.at(edge).accel_g - Eigen::Vector3d(0, 0, s.live_g));
    s.live_next = edge + 1;
    if (config_.emit_positions) {
        sink.on_event(PositionUpdate{sensor, s.stroke, s.at(edge).t_s, s.live_p, s.live_r});
    }
}

void Pipeline::advance_live(SensorState& s, std::uint8_t sensor, EventSink& sink) noexcept {
    const double dt = 1.0 / config_.sample_rate_hz;
    for (; s.live_next < s.count; ++s.live_next) {
        const BufferedSample& b = s.at(s.live_next);
        const Eigen::Vector3d a =
            kGravityMps2 * (s.live_r * b.accel_g - Eigen::Vector3d(0, 0, s.live_g));
        const Eigen::Vector3d v = s.live_v + 0.5 * dt * (s.live_a + a);
        s.live_p += 0.5 * dt * (s.live_v + v);
        s.live_v = v;
        s.live_a = a;
        if (config_.emit_positions) {
            sink.on_event(PositionUpdate{sensor, s.stroke, b.t_s, s.live_p, s.live_r});
        }
    }
}

void Pipeline::finish_stroke(SensorState& s,
                             std::uint8_t sensor,
                             std::uint64_t end,
                             EventSink& sink) noexcept {
    const bool thesis = config_.method == Method::Thesis;
    const double rate = config_.sample_rate_hz;
    std::uint64_t first = std::max(s.rest_start, s.oldest());
    if (!thesis) {
        const auto pre = to_samples(config_.pre_rest_max_s, rate);
        first = std::max(first, s.press > pre ? s.press - pre : 0);
    }
    first = std::min(first, s.press);
    end = std::max(end, s.release);
    s.record.clear();
    for (std::uint64_t i = first; i < end; ++i) {
        s.record.push_back(s.at(i));  // capacity reserved at set-up: no allocation
    }
    StrokeInput input;
    input.sensor = sensor;
    input.stroke = s.stroke;
    input.samples = s.record;
    input.press = static_cast<std::size_t>(s.press - first);
    input.release = static_cast<std::size_t>(s.release - first);
    input.dt_s = 1.0 / rate;
    input.lsb_g = 1.0 / config_.counts_per_g;
    input.by_time_limit = s.cut;
    input.want_path = config_.emit_path;

    StrokeEnded ended;
    ended.result = thesis ? solve_thesis(input, config_.thesis, s.scratch, &config_.default_method)
                          : solve_default(input, config_.default_method, s.scratch);
    ended.result.sensor = sensor;
    ended.result.stroke = s.stroke;
    ++stats_.strokes;
    if (s.cut) {
        ++stats_.strokes_cut;
    }
    sink.on_event(ended);
    s.rest_start = s.release;
    s.phase = SensorState::Phase::Idle;
    s.cut = false;
    if (const auto& sc = self_calibration_[sensor]; sc && sc->pending) {
        engage(sensor);  // a calibration that engaged during the stroke applies from now on
    }
}

void Pipeline::flush_sensor(SensorState& s, std::uint8_t sensor, EventSink& sink) noexcept {
    if (s.phase == SensorState::Phase::InStroke) {
        s.release = s.count;  // the input ended with the button held
        s.phase = SensorState::Phase::AwaitPost;
    }
    if (s.phase == SensorState::Phase::AwaitPost) {
        finish_stroke(s, sensor, s.count, sink);
    }
}

void Pipeline::flush(EventSink& sink) noexcept {
    for (unsigned i = 0; i < sensors_.size(); ++i) {
        if (sensors_[i]) {
            flush_sensor(*sensors_[i], static_cast<std::uint8_t>(i), sink);
        }
        interrupt_rest(static_cast<std::uint8_t>(i));
    }
}

}  // namespace zstar::core
