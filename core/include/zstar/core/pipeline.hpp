// The streaming stroke pipeline: per sensor, calibrate, buffer, segment strokes from the button,
// emit samples, stroke starts and live positions, and solve each stroke once enough rest after
// it has been seen. Deterministic; no I/O, no logging, no allocation per sample after set-up.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "zstar/core/calibration.hpp"
#include "zstar/core/fir_filter.hpp"
#include "zstar/core/self_calibrator.hpp"
#include "zstar/core/stroke_solver.hpp"
#include "zstar/core/types.hpp"
#include "zstar/sensors.hpp"

namespace zstar::core {

enum class Method { Default, Thesis };

/// Every parameter of the pipeline, with its default (the daemon loads it from its config).
struct PipelineConfig {
    Method method = Method::Default;
    double sample_rate_hz = 120.0;  ///< nominal; dt for integration is 1 / this
    double counts_per_g = 63.0;     ///< one LSB = 1 / counts_per_g g (thresholds, confidence)
    std::int16_t saturation_counts = 127;  ///< |count| at or above this is saturated
    /// Applied to every sensor unless `per_sensor_calibration` has one for it.
    SensorCalibration calibration;
    std::array<SensorCalibration, kMaxSensors> per_sensor_calibration{};
    std::array<bool, kMaxSensors> has_sensor_calibration{};
    FirConfig fir;                    ///< the causal filter (thesis); designed at sample_rate_hz
    std::uint8_t button_mask = 0x01;  ///< which button marks a stroke (bit i = button i+1)
    unsigned debounce_samples = 2;    ///< a change must hold this many samples (0: none)
    double pre_rest_max_s = 1.5;      ///< rest kept before a press for the default method
    double post_rest_s = 0.6;         ///< rest after a release before solving (default method)
    double max_stroke_s = 20.0;       ///< a longer press is cut and solved (confidence lowered)
    double thesis_max_post_rest_s = 30.0;  ///< thesis: solve at the next press, or after this
    std::size_t history_samples = 8192;    ///< per sensor ring (68 s at 120 Hz)
    bool emit_samples = true;
    bool emit_positions = true;
    bool emit_path = true;
    ThesisMethodConfig thesis;
    DefaultMethodConfig default_method;
    /// Self-calibration from the rests between strokes (core/METHODS.md "Self-calibration"):
    /// per sensor, still rests refine the calibration above; in Apply mode the refined one is
    /// used for the strokes after it engages, never for one already in progress (the default
    /// method only: the thesis method keeps the configured calibration, as the thesis did).
    SelfCalibrationConfig self_calibration;
};

struct PipelineStats {
    std::uint64_t samples = 0;
    std::uint64_t interpolated_samples = 0;
    std::uint64_t strokes = 0;
    std::uint64_t strokes_cut = 0;           ///< finalised by a time or history limit
    std::uint64_t out_of_order = 0;          ///< samples whose seq did not advance (dropped)
    std::uint64_t gaps_too_long = 0;         ///< gaps over 2 s: not filled, the sensor restarted
    std::uint64_t rests = 0;                 ///< still rests handed to the self-calibration
    std::uint64_t calibration_switches = 0;  ///< times a sensor's applied calibration changed
};

class Pipeline {
public:
    /// Validates the configuration (throws std::invalid_argument naming the field).
    explicit Pipeline(const PipelineConfig& config);
    ~Pipeline();
    Pipeline(Pipeline&&) noexcept;
    Pipeline& operator=(Pipeline&&) noexcept;

    void push(const RawSample& sample, EventSink& sink) noexcept;
    /// Samples lost before the next sample of `gap.sensor`: filled by interpolation on arrival.
    /// Every hole in a sensor's seq is reported once by a GapFilled event (`filled` false when
    /// it is over 2 s, too long to fill: the sensor then restarts, as after reset_sensor).
    void gap(const GapEvent& gap, EventSink& sink) noexcept;
    /// End of input: solves strokes still waiting for rest (confidence lowered if short).
    void flush(EventSink& sink) noexcept;
    /// Forgets a sensor's state (its device clock restarted, e.g. after a reconnect). Its stroke
    /// numbers go on: they are unique per sensor for the pipeline's lifetime.
    void reset_sensor(std::uint8_t sensor) noexcept;

    /// The self-calibration of a sensor: null when it is off, or before the sensor's first
    /// sample (or restore_self_calibration).
    [[nodiscard]] const SelfCalibrator* self_calibrator(std::uint8_t sensor) const noexcept;
    /// The calibration applied to the sensor's samples now: its configured one, or the refined
    /// one once self-calibration engaged in Apply mode.
    [[nodiscard]] const SensorCalibration& active_calibration(std::uint8_t sensor) const noexcept;
    /// The sensor's configured calibration (per_sensor_calibration or calibration).
    [[nodiscard]] const SensorCalibration& base_calibration(std::uint8_t sensor) const noexcept;
    /// True when an engaged self-calibration is applied: mode Apply and the default method (the
    /// thesis method keeps the configured calibration; its self-calibration only reports).
    [[nodiscard]] bool applies_self_calibration() const noexcept;
    /// Counts every change of any sensor's self-calibration (a rest stored, a calibration
    /// engaged or dropped): the owner persists its state when this moves.
    [[nodiscard]] std::uint64_t self_calibration_changes() const noexcept {
        return self_calibration_changes_;
    }
    /// Hands the sensor's self-calibration the rests an earlier run persisted (oldest first) and
    /// fits once; in Apply mode a passing fit is applied at once. No-op when self-calibration is
    /// off. Allocates (the sensor's calibrator): call it before streaming. Throws
    /// std::bad_alloc only.
    void restore_self_calibration(std::uint8_t sensor, std::span<const RestObservation> rests);

    [[nodiscard]] const PipelineStats& stats() const noexcept { return stats_; }
    [[nodiscard]] const PipelineConfig& config() const noexcept { return config_; }

private:
    struct SensorState;
    SensorState& state(std::uint8_t sensor);
    void admit(SensorState& s,
               std::uint8_t sensor,
               BufferedSample sample,
               bool raw_pressed,
               std::uint64_t seq,
               EventSink& sink) noexcept;
    void on_press(SensorState& s,
                  std::uint8_t sensor,
                  std::uint64_t edge,
                  EventSink& sink) noexcept;
    void advance_live(SensorState& s, std::uint8_t sensor, EventSink& sink) noexcept;
    void finish_stroke(SensorState& s,
                       std::uint8_t sensor,
                       std::uint64_t end,
                       EventSink& sink) noexcept;
    void flush_sensor(SensorState& s, std::uint8_t sensor, EventSink& sink) noexcept;
    struct SelfCalibration;
    SelfCalibration* self_calibration(std::uint8_t sensor) noexcept;
    void on_rest(std::uint8_t sensor, const RestObservation& rest) noexcept;
    /// Ends the rest the sensor's detector is in (a gap, a reset, the end of input), keeping it
    /// if it was long enough.
    void interrupt_rest(std::uint8_t sensor) noexcept;
    void engage(std::uint8_t sensor) noexcept;

    PipelineConfig config_;
    std::uint64_t max_stroke_samples_ = 0;  ///< max_stroke_s in samples
    std::uint64_t post_wait_samples_ = 0;   ///< rest awaited after a release, in samples
    PipelineStats stats_;
    std::array<std::unique_ptr<SensorState>, kMaxSensors> sensors_;
    std::array<std::uint32_t, kMaxSensors> last_stroke_{};  ///< survives reset_sensor
    /// Per sensor: rest detector and calibrator (survive reset_sensor), and what push applies.
    std::array<std::unique_ptr<SelfCalibration>, kMaxSensors> self_calibration_;
    std::array<SensorCalibration, kMaxSensors> active_{};
    std::uint64_t self_calibration_changes_ = 0;
};

std::string_view to_string(Method method) noexcept;

}  // namespace zstar::core
