// A seedable simulator of the surgical pointer: rest, minimum-jerk strokes with the button held,
// tilt, tremor, sensor errors and noise, quantised to receiver counts
// (docs/algorithm.md section 6).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

namespace zstar::sim {

/// Kinds of recordings, after the shared datasets: thesis-like 3 cm strokes, or free-hand ones.
enum class Preset : std::uint8_t { Replica, Full };

/// A closed interval [min, max] from which a value is drawn uniformly (min == max: a constant).
struct Range {
    double min = 0;
    double max = 0;
};

/// How the sensor travels from a stroke's start to its end (docs/algorithm.md 6.2). Every shape
/// starts and ends at rest (zero velocity and acceleration at both ends, acceleration continuous
/// in between) and ends exactly at the start plus the drawn displacement D u, so the truth is the
/// same whatever the shape. tau = (t - t_on) / T runs over the whole motion, 0 to 1.
enum class StrokeShape : std::uint8_t {
    /// s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 along the chord (Flash and Hogan): the symmetric
    /// bell of speed, peak at mid-stroke. The only shape before issue 12.
    MinimumJerk,
    /// Minimum jerk in warped time, s(tau) = s_mj(w(tau)), w = tau + c tau (1 - tau) with
    /// c ~ U(0.2, 0.7): a short hard acceleration and a long soft landing (peak speed at
    /// tau 0.30-0.43, peak acceleration 1.2-2.2 times minimum jerk's).
    FastStart,
    /// The mirror image (c < 0): a slow start and an abrupt stop (peak speed at tau 0.57-0.70).
    SlowStart,
    /// A hesitation: two minimum-jerk sub-movements along the chord, the first covering
    /// U(40 %, 70 %) of D, the second the rest, after a pause of U(0.05, 0.3) s or overlapping
    /// it by as much (at most a third of the shorter one, so that the speed still dips). Their
    /// durations split the drawn T so that both reach the same peak acceleration
    /// (T_i proportional to sqrt of their share); the motion lasts T plus the pause (minus the
    /// overlap).
    TwoSubmovements,
    /// A curved path: minimum jerk along the chord plus h sin(pi s(tau)) perpendicular to it in
    /// the horizontal plane, h = +-U(5 %, 25 %) of D (a via-point at mid-stroke, to either side).
    Bowed,
};

/// How each stroke's wrist rotation Delta unfolds, as the share r(t) of Delta done at time t
/// (docs/algorithm.md 6.2). tau as for StrokeShape.
enum class RotationProfile : std::uint8_t {
    /// r follows the translation's own progress along the chord (s(tau) of the stroke's shape).
    InStep,
    /// r = s_mj((tau - o) / d), o ~ U(-0.2, 0.2), d ~ U(0.6, 1.4): leading or lagging the motion,
    /// faster or slower than it.
    Shifted,
    /// r = tau: a constant angular rate from motion start to end, whatever the motion does.
    Linear,
    /// r = s_mj((tau - o) / d) with o ~ U(-0.1, 0.05), d ~ U(0.35, 0.55): mostly in the first half.
    Early,
    /// The same ending at tau ~ U(0.95, 1.1): mostly in the second half.
    Late,
};

/// Stable lower-case names ("minimum_jerk", "fast_start", ...; "in_step", "shifted", ...), as
/// zstar-simulate's options and truth files spell them.
[[nodiscard]] std::string_view name(StrokeShape shape) noexcept;
[[nodiscard]] std::string_view name(RotationProfile profile) noexcept;

/// Every shape and every rotation profile, in declaration order.
inline constexpr std::array kStrokeShapes{StrokeShape::MinimumJerk,
                                          StrokeShape::FastStart,
                                          StrokeShape::SlowStart,
                                          StrokeShape::TwoSubmovements,
                                          StrokeShape::Bowed};
inline constexpr std::array kRotationProfiles{RotationProfile::InStep,
                                              RotationProfile::Shifted,
                                              RotationProfile::Linear,
                                              RotationProfile::Early,
                                              RotationProfile::Late};

/// Weights of the stroke shapes: each stroke draws one with probability weight / sum. Weights
/// must be finite and >= 0 with a positive sum. The default is minimum jerk only, which draws
/// exactly the samples of the simulator before shapes existed.
struct ShapeMix {
    double minimum_jerk = 1;
    double fast_start = 0;
    double slow_start = 0;
    double two_submovements = 0;
    double bowed = 0;

    /// The weight of one shape.
    [[nodiscard]] double& weight(StrokeShape shape) noexcept;
    [[nodiscard]] double weight(StrokeShape shape) const noexcept;
    [[nodiscard]] double total() const noexcept;
};

/// Weights of the rotation profiles, per stroke, normalised like ShapeMix.
struct RotationMix {
    double in_step = 0;
    double shifted = 0;
    double linear = 0;
    double early = 0;
    double late = 0;

    /// The weight of one profile.
    [[nodiscard]] double& weight(RotationProfile profile) noexcept;
    [[nodiscard]] double weight(RotationProfile profile) const noexcept;
    [[nodiscard]] double total() const noexcept;
};

/// What the hand does, per stroke (docs/algorithm.md 6.2). Angles in degrees, lengths in metres,
/// times in seconds. `preset_motion()` gives the values of each preset.
///
/// Shapes and rotation profiles other than the presets' draw their random numbers from a stream
/// of their own, so the default mix gives the same samples, bit for bit, as before they existed,
/// and one seed gives the same durations, lengths, headings, rests and rotations under any mix.
struct MotionParams {
    Range distance_m{0.03, 0.03};  ///< stroke length D, uniform
    /// Stroke duration T: N(mean, sigma) clipped to duration_s when sigma > 0, else U(duration_s).
    double duration_mean_s = 0.57;
    double duration_sigma_s = 0.1;
    Range duration_s{0.35, 0.9};
    /// true: every stroke runs along the sensor's +y axis (heading = yaw + 90 deg, the thesis
    /// recordings); false: heading ~ U(0, 360 deg) in the navigation frame.
    bool along_body_y = true;
    Range rest_before_s{0.3, 1.0};    ///< T_pre; lengthened when a shifted rotation needs room
    Range rest_after_s{0.3, 1.0};     ///< T_post; likewise
    double tilt_max_deg = 10.0;       ///< initial roll and pitch ~ U(-max, max); yaw ~ U(-180, 180)
    double rotation_sigma_deg = 1.0;  ///< per-stroke rotation Delta ~ N(0, sigma) on each axis
    double shifted_profile_fraction = 0.5;  ///< share of strokes whose rotation is time-shifted
    double drift_sigma_deg_s = 0.0;  ///< postural drift rate ~ N(0, sigma), redrawn per stroke
    double lift_sigma_m = 0.0;       ///< vertical bump h ~ N(0, sigma): z = h sin^2(pi tau)
    ShapeMix shapes;                 ///< the stroke shapes drawn (default: minimum jerk only)
    /// The rotation profiles drawn. Unset (the presets): Shifted for shifted_profile_fraction of
    /// the strokes, InStep for the others.
    std::optional<RotationMix> rotation_mix;
    /// The pen put down in a new attitude before every stroke but the first: roll and pitch
    /// ~ U(-max, max) and yaw turned by U(-90, 90) deg, reached in `reorient_s` by a
    /// minimum-jerk rotation about the sensor (no translation), before the rest that precedes
    /// the stroke. 0: off (the tilt only wanders by the per-stroke rotation and drift).
    double reorient_max_deg = 0.0;
    double reorient_s = 0.8;
};

/// The motion parameters of a preset (docs/algorithm.md 6.2 table; Replica: the thesis recordings).
[[nodiscard]] MotionParams preset_motion(Preset preset) noexcept;

/// Everything the simulator draws from. Invalid values make the constructor throw
/// std::invalid_argument. Units: Hz, seconds, counts per g, micro-g/sqrt(Hz), milli-g.
struct SimConfig {
    Preset preset = Preset::Replica;
    std::uint64_t seed = 1;
    double sample_rate_hz = 120.0;
    double counts_per_g = 63.0;       ///< what the fake's K reply reports (0 g = 0, 1 g = 63)
    double noise_density_ug = 350.0;  ///< white noise, micro-g per sqrt(Hz)
    bool sensor_errors = true;        ///< bias/scale/misalignment of an uncalibrated sensor
    double tremor_max_mg = 20.0;      ///< tremor peak A ~ U(min(1.5, max), max); 0 = no tremor
    double button_lag_sigma_s = 0.06;
    bool button_bounce = false;

    /// Overrides the preset's motion parameters when set.
    std::optional<MotionParams> motion;
    /// After this many strokes the pen rests forever (0: rest only). Unset: endless strokes.
    std::optional<std::uint64_t> max_strokes;
    /// Holds roll, pitch, yaw (degrees) fixed: no initial tilt draw, rotation or drift.
    std::optional<std::array<double, 3>> fixed_attitude_deg;
    /// strokes() keeps the truth of only the last N strokes (0: none). Unset: all of them, which
    /// grows without end in a simulator that runs for days (about 3.5 MB a day).
    std::optional<std::size_t> truth_kept;

    double button_lag_mean_max_s = 0.10;  ///< per-subject press/release mean ~ U(-max, max)
    double conversion_rate_hz = 125.0;    ///< sensor output data rate, held between conversions
    double lowpass_hz = 62.5;             ///< sensor's first-order anti-alias filter cut-off
    /// Sensor clock error: conversions run at conversion_rate_hz (1 + eps) in host time, with
    /// eps ~ U(-max, max) and a random phase; sample k is host time k / sample_rate_hz.
    double clock_error_max = 0.005;
    int substeps = 4;  ///< input evaluations per conversion (first-order hold, exact low-pass)
    double bias_max_mg = 150.0;          ///< sensor_errors: bias ~ U(-max, max) per axis
    double scale_error_max = 0.03;       ///< sensor_errors: scale s_i ~ U(-max, max)
    double misalignment_max = 0.02;      ///< sensor_errors: cross-axis m_ij ~ U(-max, max)
    double bias_walk_mg_sqrt_min = 0.5;  ///< sensor_errors: bias random walk, mg per sqrt(minute)
};

/// One sample as the sensor board delivers it.
struct SimSample {
    std::array<std::int16_t, 3> counts{};  ///< 8-bit +-2 g counts (clipped to -128..127)
    std::uint8_t buttons = 0;              ///< bit 0 = button 1 (the stroke button)
};

/// Ground truth of one stroke, times in seconds since the first sample (sample k at k / rate).
struct TruthStroke {
    double motion_start_s = 0;
    double motion_end_s = 0;
    double press_s = 0;    ///< first pressed instant (the button reads pressed from here ...
    double release_s = 0;  ///< ... until here, bounce aside)
    std::array<double, 3> displacement_m{};  ///< in the pen's heading frame at the stroke start
    double distance_m = 0;                   ///< horizontal length of the displacement
    double peak_lsb = 0;                     ///< peak |a_N| of the motion (no tremor), in counts
    StrokeShape shape = StrokeShape::MinimumJerk;
    RotationProfile rotation = RotationProfile::InStep;
};

/// The simulator's hidden state at the last sample, for tests and tools (not what a sensor sees).
struct SimProbe {
    double time_s = 0;  ///< host time of the last sample
    /// The value that was quantised: low-passed, held, with errors and noise, in m/s^2.
    std::array<double, 3> sensor_output_mps2{};
    std::array<double, 3> attitude_rad{};  ///< roll, pitch, yaw: R_NB = Rz(yaw) Ry(pitch) Rx(roll)
    std::array<double, 3> position_nav_m{};  ///< sensor origin in the navigation frame (z up)
};

/// Endless, deterministic stream of samples: same config and seed, same samples, bit for bit
/// (on the same build and libm). Motion, button timing, sensor errors and noise draw from
/// separate streams, so e.g. noise_density_ug or sensor_errors do not change the strokes.
/// Not thread-safe; copies are independent.
class StrokeSimulator {
public:
    explicit StrokeSimulator(const SimConfig& config);
    StrokeSimulator(const StrokeSimulator& other);
    StrokeSimulator& operator=(const StrokeSimulator& other);
    StrokeSimulator(StrokeSimulator&& other) noexcept;
    StrokeSimulator& operator=(StrokeSimulator&& other) noexcept;
    ~StrokeSimulator();

    /// The next sample at 1 / sample_rate_hz after the previous one. No allocation except when
    /// a stroke's truth is appended.
    SimSample next() noexcept;

    /// Strokes whose motion has started so far (the last one may still be in progress); only
    /// the last SimConfig::truth_kept of them when that is set.
    [[nodiscard]] const std::vector<TruthStroke>& strokes() const noexcept { return strokes_; }
    [[nodiscard]] std::uint64_t samples_emitted() const noexcept { return index_; }
    [[nodiscard]] const SimConfig& config() const noexcept { return config_; }
    /// The motion parameters in use (the preset's or the override).
    [[nodiscard]] const MotionParams& motion() const noexcept;
    /// Hidden state at the last sample returned by next() (all zero before the first).
    [[nodiscard]] SimProbe probe() const noexcept;

private:
    // Implementation state lives in the .cpp's private structs through these members.
    SimConfig config_;
    std::uint64_t index_ = 0;
    std::vector<TruthStroke> strokes_;
    struct State;
    std::unique_ptr<State> state_;
};

namespace detail {

/// Specific force in the body frame, f_B = R_NB^T (a_N + [0, 0, g]), R_NB = Rz(yaw) Ry(pitch)
/// Rx(roll); angles in radians, accelerations in m/s^2.
[[nodiscard]] std::array<double, 3> specific_force_body(
    double roll_rad,
    double pitch_rad,
    double yaw_rad,
    const std::array<double, 3>& accel_nav_mps2) noexcept;

/// Minimum-jerk position profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau clipped to [0, 1].
[[nodiscard]] double min_jerk(double tau) noexcept;

inline constexpr double kGravityMps2 = 9.80665;

}  // namespace detail

}  // namespace zstar::sim
