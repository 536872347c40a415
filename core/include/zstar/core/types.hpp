// Core data types: samples in, events out. SI units; frames named in the field names.
#pragma once

#include <array>
#include <cstdint>
#include <variant>
#include <vector>

#include <Eigen/Core>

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

/// Why a stroke's confidence was lowered (bit mask in StrokeResult::reasons).
enum ConfidenceReason : std::uint32_t {
    kLowSignal = 1U << 0,      ///< peak acceleration near one quantisation step
    kShortPreRest = 1U << 1,   ///< too little rest before the stroke
    kShortPostRest = 1U << 2,  ///< too little rest after the stroke
    kLostFrames = 1U << 3,     ///< samples inside the window were interpolated
    kMotionInRest = 1U << 4,   ///< a rest window moved: the zero-velocity assumption is weak
    kSaturation = 1U << 5,     ///< counts at the sensor's limits
    kTimeLimit = 1U << 6,      ///< finalised by the time limit, not by seen rest
    kTooShort = 1U << 7,       ///< fewer samples than a stroke can have
};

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
    double distance_m = 0;        ///< horizontal length of the displacement
    double confidence = 0;        ///< in [0, 1]
    std::uint32_t reasons = 0;    ///< ConfidenceReason bits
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

/// Lost samples were filled in (reported once per gap).
struct GapFilled {
    std::uint8_t sensor = 0;
    std::uint64_t first_seq = 0;
    std::uint64_t samples = 0;
};

using Event = std::variant<SampleOut, StrokeStarted, PositionUpdate, StrokeEnded, GapFilled>;

/// Receives the pipeline's events, synchronously, in order.
class EventSink {
public:
    virtual ~EventSink() = default;
    virtual void on_event(const Event& event) = 0;
};

}  // namespace zstar::core
