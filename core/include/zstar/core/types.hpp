// Core data types: samples in, events out. SI units; frames named in the field names.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "zstar/core/uncertainty.hpp"

namespace zstar::core {

/// Standard gravity, m/s^2 (the simulator and the datasets use it too).
inline constexpr double kGravityMps2 = 9.80665;

/// One sample from the receiver, adapted from the driver by the daemon.
struct RawSample {
    std::uint8_t sensor = 0;
    std::uint64_t seq = 0;             ///< sample slot, lost samples counted (driver seq)
    double t_s = 0;                    ///< device time, seconds since the epoch's first sample
    Eigen::Vector3d accel_g{0, 0, 0};  ///< from the receiver's K calibration, in g, body frame
    std::array<std::int16_t, 3> counts{};
    std::uint8_t buttons = 0;  ///< bit i = button i+1
};

/// Samples lost before the next sample (from the driver's Gap event).
struct GapEvent {
    std::uint8_t sensor = 0;
    std::uint64_t first_lost_seq = 0;
    std::uint64_t lost_samples = 0;
};

/// Why a stroke's confidence was lowered. The value is the bit index in a ReasonSet; the names
/// (what clients see in STROKE "reasons") are kept beside them in kConfidenceReasons.
enum class ConfidenceReason : std::uint8_t {
    LowSignal,      ///< peak acceleration near one quantisation step
    ShortPreRest,   ///< too little rest before the stroke
    ShortPostRest,  ///< too little rest after the stroke
    LostFrames,     ///< samples inside the window were interpolated
    MotionInRest,   ///< a rest window moved: the zero-velocity assumption is weak
    Saturation,     ///< counts at the sensor's limits
    TimeLimit,      ///< finalised by the time limit, not by seen rest
    TooShort,       ///< fewer samples than a stroke can have
};

struct ConfidenceReasonName {
    ConfidenceReason reason;
    std::string_view name;
};

/// Every reason with its wire name, in bit order (checked below, so the two cannot drift).
inline constexpr std::array kConfidenceReasons{
    ConfidenceReasonName{ConfidenceReason::LowSignal, "low_signal"},
    ConfidenceReasonName{ConfidenceReason::ShortPreRest, "short_pre_rest"},
    ConfidenceReasonName{ConfidenceReason::ShortPostRest, "short_post_rest"},
    ConfidenceReasonName{ConfidenceReason::LostFrames, "lost_frames"},
    ConfidenceReasonName{ConfidenceReason::MotionInRest, "motion_in_rest"},
    ConfidenceReasonName{ConfidenceReason::Saturation, "saturation"},
    ConfidenceReasonName{ConfidenceReason::TimeLimit, "time_limit"},
    ConfidenceReasonName{ConfidenceReason::TooShort, "too_short"},
};

constexpr bool confidence_reasons_in_bit_order() {
    for (std::size_t i = 0; i < kConfidenceReasons.size(); ++i) {
        if (static_cast<std::size_t>(kConfidenceReasons[i].reason) != i) {
            return false;
        }
    }
    return true;
}
static_assert(confidence_reasons_in_bit_order(),
              "kConfidenceReasons must list every reason in order");

/// The wire name of a reason ("low_signal", ...).
constexpr std::string_view name(ConfidenceReason r) {
    return kConfidenceReasons[static_cast<std::size_t>(r)].name;
}

/// A set of ConfidenceReason (a bit mask underneath).
class ReasonSet {
public:
    constexpr ReasonSet() = default;
    constexpr ReasonSet(ConfidenceReason r)
        : bits_(bit(r)) {}  // NOLINT(google-explicit-constructor)

    [[nodiscard]] constexpr bool has(ConfidenceReason r) const { return (bits_ & bit(r)) != 0U; }
    [[nodiscard]] constexpr bool has_any(ReasonSet s) const { return (bits_ & s.bits_) != 0U; }
    [[nodiscard]] constexpr bool empty() const { return bits_ == 0U; }
    [[nodiscard]] constexpr std::uint32_t bits() const { return bits_; }

    constexpr ReasonSet& operator|=(ReasonSet s) {
        bits_ |= s.bits_;
        return *this;
    }
    friend constexpr ReasonSet operator|(ReasonSet a, ReasonSet b) { return a |= b; }
    friend constexpr bool operator==(ReasonSet, ReasonSet) = default;

private:
    static constexpr std::uint32_t bit(ConfidenceReason r) {
        return 1U << static_cast<unsigned>(r);
    }
    std::uint32_t bits_ = 0;
};

constexpr ReasonSet operator|(ConfidenceReason a, ConfidenceReason b) {
    return ReasonSet{a} | ReasonSet{b};
}

struct PathPoint {
    double t_s = 0;
    Eigen::Vector3d position_m{0, 0, 0};
};

/// A finished stroke. Displacement in the navigation frame: x, y horizontal, z up, x/y in the
/// pen's heading at the stroke start (yaw 0, as in the thesis).
struct StrokeResult {
    std::uint8_t sensor = 0;
    std::uint32_t stroke = 0;  ///< 1-based per sensor
    double t_start = 0;        ///< start of the integration window, device seconds
    double t_end = 0;          ///< end of the integration window
    double press_t = 0;        ///< button press (after debounce)
    double release_t = 0;
    Eigen::Vector3d displacement_m{0, 0, 0};
    double distance_m = 0;  ///< horizontal length of the displacement
    /// Predicted 1-sigma error of distance_m, metres (the error model, uncertainty.hpp); the
    /// confidence is derived from it (confidence_from_uncertainty).
    double uncertainty_m = 0;
    /// Covariance of the horizontal displacement, m^2 (xx, xy, yy; horizontal_covariance)
    std::array<double, 3> covariance_m2{};
    double confidence = 0;        ///< in [0, 1]
    ReasonSet reasons;            ///< why confidence was lowered
    ErrorInputs error_inputs;     ///< what the error model was given (diagnostics, fitting)
    double peak_accel_lsb = 0;    ///< peak horizontal motion acceleration, in counts
    std::vector<PathPoint> path;  ///< one point per sample of the window (empty if disabled)
};

// --- events ------------------------------------------------------------------------------------

struct SampleOut {
    std::uint8_t sensor = 0;
    std::uint64_t seq = 0;
    double t_s = 0;
    Eigen::Vector3d accel_body_mps2{0, 0, 0};  ///< calibrated, body frame, gravity included
    std::uint8_t buttons = 0;
    bool interpolated = false;  ///< filled in for a lost sample
};

struct StrokeStarted {
    std::uint8_t sensor = 0;
    std::uint32_t stroke = 0;
    double t_s = 0;
};

/// Provisional live position during a stroke (dead reckoning from the rest attitude, no
/// correction): a cursor that moves, not a measurement.
struct PositionUpdate {
    std::uint8_t sensor = 0;
    std::uint32_t stroke = 0;
    double t_s = 0;
    Eigen::Vector3d position_m{0, 0, 0};
    /// The rest tilt the cursor integrates with: body to navigation frame, yaw 0.
    Eigen::Matrix3d nav_from_body = Eigen::Matrix3d::Identity();
};

struct StrokeEnded {
    StrokeResult result;
};

/// Samples lost before the next sample (reported once per gap, whatever its length): filled in
/// by interpolation, or, when `filled` is false (longer than the pipeline fills, 2 s), not
/// filled: the sensor's segmentation restarted at the next sample (pending strokes were solved
/// first) and its device time jumps over the gap.
struct GapFilled {
    std::uint8_t sensor = 0;
    std::uint64_t first_seq = 0;
    std::uint64_t samples = 0;
    bool filled = true;
};

using Event = std::variant<SampleOut, StrokeStarted, PositionUpdate, StrokeEnded, GapFilled>;

/// Receives the pipeline's events, synchronously, in order.
class EventSink {
public:
    virtual ~EventSink() = default;
    virtual void on_event(const Event& event) = 0;
};

}  // namespace zstar::core
