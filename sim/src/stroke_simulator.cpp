// The pointer's motion model (stroke shapes, rotation profiles, tremor) and the MMA7456L-like
// sensor model (errors, low-pass, 125 Hz hold, 120 Hz host poll, 8-bit counts),
// docs/algorithm.md 6.
#include "zstar/sim/stroke_simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

namespace zstar::sim {

namespace {

using Vec3 = std::array<double, 3>;

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kG = detail::kGravityMps2;
constexpr double kMgToMps2 = 1e-3 * kG;
constexpr double kUgToMps2 = 1e-6 * kG;
/// Cycle 0 starts this long before sample 0, so that the sensor's filter has settled history.
constexpr double kPreRollS = 0.1;
/// A shifted rotation profile keeps at least this much true rest after it (or before it).
constexpr double kRotationSettleS = 0.1;
/// The button stays released this many samples inside each end of the rest around a stroke, so
/// that strokes are separated by released samples even with the worst bounce (2 x 3 samples).
constexpr double kButtonMarginSamples = 8.0;
/// A press comes at most this share of T after onset, a release at most this share before end:
/// the button is always held at mid-stroke.
constexpr double kButtonMaxInsideShare = 0.4;
/// Per-stroke pull of roll and pitch back towards their initial values, so that an endless
/// stream of random rotations and drift stays near the drawn tilt (a bounded random walk).
constexpr double kTiltReversion = 0.25;
/// Peak |s''| of the minimum-jerk profile: 10 / sqrt(3), at tau = 0.5 -+ sqrt(3) / 6.
constexpr double kMinJerkPeakAccel = 5.773502691896258;

// --- Deterministic random numbers: xoshiro256** seeded by splitmix64, own transforms. ---------

std::uint64_t splitmix64(std::uint64_t& state) noexcept {
    state += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state;
    z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31U);
}

/// xoshiro256** (Blackman & Vigna), with uniform and normal (Marsaglia polar) transforms written
/// here so that the stream does not depend on the standard library's distributions.
class Rng {
public:
    Rng() = default;
    Rng(std::uint64_t seed, std::uint64_t stream) noexcept {
        std::uint64_t sm = seed ^ (0xD1B54A32D192ED03ULL * (stream + 1));
        for (auto& word : s_) {
            word = splitmix64(sm);
        }
    }

    std::uint64_t next_u64() noexcept {
        const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
        const std::uint64_t t = s_[1] << 17U;
        s_[2] ^= s_[0];
        s_[3] ^= s_[1];
        s_[1] ^= s_[2];
        s_[0] ^= s_[3];
        s_[2] ^= t;
        s_[3] = rotl(s_[3], 45);
        return result;
    }

    /// Uniform in [0, 1), 53 random bits.
    double uniform() noexcept { return static_cast<double>(next_u64() >> 11U) * 0x1.0p-53; }
    double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
    double uniform(const Range& range) noexcept { return uniform(range.min, range.max); }

    /// Standard normal by the Marsaglia polar method (uses only log and sqrt).
    double normal() noexcept {
        if (has_spare_) {
            has_spare_ = false;
            return spare_;
        }
        double u = 0;
        double v = 0;
        double r2 = 0;
        do {
            u = 2.0 * uniform() - 1.0;
            v = 2.0 * uniform() - 1.0;
            r2 = u * u + v * v;
        } while (r2 >= 1.0 || r2 == 0.0);
        const double factor = std::sqrt(-2.0 * std::log(r2) / r2);
        spare_ = v * factor;
        has_spare_ = true;
        return u * factor;
    }
    double normal(double mean, double sigma) noexcept { return mean + sigma * normal(); }

private:
    static std::uint64_t rotl(std::uint64_t x, int k) noexcept {
        return (x << static_cast<unsigned>(k)) | (x >> static_cast<unsigned>(64 - k));
    }

    std::array<std::uint64_t, 4> s_{};
    double spare_ = 0;
    bool has_spare_ = false;
};

// Stream numbers: each concern has its own generator so that switching one feature off does
// not reshuffle the others.
constexpr std::uint64_t kStreamSubject = 0;
constexpr std::uint64_t kStreamMotion = 1;
constexpr std::uint64_t kStreamButton = 2;
constexpr std::uint64_t kStreamSensor = 3;
constexpr std::uint64_t kStreamNoise = 4;
/// Stroke shapes and rotation profiles: a stream of their own, added with them, so that the
/// default mix leaves every other stream (and so every default sample) as it was.
constexpr std::uint64_t kStreamShape = 5;

// Shape parameters (docs/algorithm.md 6.2; MotionParams' enums say what each one means).
constexpr Range kWarpRange{0.2, 0.7};             ///< FastStart/SlowStart: |c| of the time warp
constexpr Range kFirstShareRange{0.4, 0.7};       ///< TwoSubmovements: share of D in the first
constexpr Range kSubmovementGapRange{0.05, 0.3};  ///< TwoSubmovements: pause or overlap, s
constexpr double kMaxOverlapShare = 1.0 / 3.0;    ///< of the shorter sub-movement
constexpr Range kBowRange{0.05, 0.25};            ///< Bowed: |h| / D
constexpr Range kEarlyOffsetRange{-0.1, 0.05};    ///< Early: start of the rotation, in tau
constexpr Range kProfileSpanRange{0.35, 0.55};    ///< Early/Late: length of the rotation, in tau
constexpr Range kLateEndRange{0.95, 1.1};         ///< Late: end of the rotation, in tau
/// Grid of the peak-acceleration search for the shapes without a closed form, then refined.
constexpr int kPeakGridSteps = 1000;
/// The pen put down in a new attitude between strokes (MotionParams::reorient_max_deg).
constexpr std::uint64_t kStreamReorient = 6;

// --- Motion. -----------------------------------------------------------------------------------

double min_jerk_accel(double tau) noexcept {
    if (tau <= 0.0 || tau >= 1.0) {
        return 0.0;
    }
    return tau * (60.0 + tau * (-180.0 + tau * 120.0));
}

/// s'(tau) of the minimum-jerk profile, 30 tau^2 (1 - tau)^2, zero outside (0, 1).
double min_jerk_speed(double tau) noexcept {
    if (tau <= 0.0 || tau >= 1.0) {
        return 0.0;
    }
    const double u = tau * (1.0 - tau);
    return 30.0 * u * u;
}

/// One stroke with the rest before and after it: [start_s, end_s) tiles the time line.
struct Cycle {
    double start_s = 0;
    double end_s = 0;
    bool has_stroke = false;
    bool published = false;
    double onset_s = 0;
    double duration_s = 1;
    double press_s = 0;
    double release_s = 0;
    int bounce_press_samples = 0;  ///< samples after the press edge that chatter (0: none)
    int bounce_release_samples = 0;
    Vec3 start_nav_m{};
    Vec3 step_nav_m{};  ///< D u_hat
    double lift_m = 0;
    Vec3 base_rad{};            ///< roll, pitch, yaw at start_s
    Vec3 drift_rad_s{};         ///< postural drift over the cycle
    Vec3 rotation_rad{};        ///< Delta, applied along the profile r
    double profile_offset = 0;  ///< r = s((tau - offset) / span)
    double profile_span = 1;
    RotationProfile rotation_profile = RotationProfile::InStep;
    StrokeShape shape = StrokeShape::MinimumJerk;
    double warp = 0;          ///< FastStart (> 0), SlowStart (< 0): w = tau + c tau (1 - tau)
    double first_share = 1;   ///< TwoSubmovements: share of D in the first sub-movement
    double first_span = 1;    ///< ... its end, in tau
    double second_start = 0;  ///< ... the second's start, in tau (it ends at tau = 1)
    Vec3 bow_nav_m{};         ///< Bowed: h times the horizontal unit normal to the chord
    Vec3 reorient_rad{};      ///< attitude change of the put-down at the start of the cycle
    double reorient_s = 0;    ///< its duration (0: none)
    TruthStroke truth;
};

/// Progress along the chord s(tau) and its second derivative d2s/dtau2, and the lateral
/// (bow) factor and its second derivative, of a shape other than MinimumJerk.
struct ShapePoint {
    double along = 0;
    double along_dd = 0;
    double lateral = 0;
    double lateral_dd = 0;
};

/// The shape's profile at tau, clipped to [0, 1]: along is exactly 0 before and 1 after, and
/// lateral exactly 0 at both ends, so the end point is the start plus D u.
ShapePoint shape_point(const Cycle& cycle, double tau) noexcept {
    ShapePoint p;
    if (tau <= 0.0) {
        return p;
    }
    if (tau >= 1.0) {
        p.along = 1.0;
        return p;
    }
    switch (cycle.shape) {
        case StrokeShape::MinimumJerk:
        case StrokeShape::Bowed: {
            p.along = detail::min_jerk(tau);
            p.along_dd = min_jerk_accel(tau);
            if (cycle.shape == StrokeShape::Bowed) {
                // l = sin(pi s): l'' = pi (cos(pi s) s'' - pi sin(pi s) s'^2), 0 at both ends.
                const double speed = min_jerk_speed(tau);
                p.lateral = std::sin(kPi * std::min(p.along, 1.0 - p.along));
                p.lateral_dd = kPi * (std::cos(kPi * p.along) * p.along_dd -
                                      kPi * std::sin(kPi * p.along) * speed * speed);
            }
            break;
        }
        case StrokeShape::FastStart:
        case StrokeShape::SlowStart: {
            // s = s_mj(w), s'' = s_mj''(w) w'^2 + s_mj'(w) w'' with w' = 1 + c (1 - 2 tau),
            // w'' = -2 c; s_mj' and s_mj'' vanish at w = 0 and 1, so the ends stay at rest.
            const double c = cycle.warp;
            const double w = tau * (1.0 + c * (1.0 - tau));
            const double dw = 1.0 + c * (1.0 - 2.0 * tau);
            p.along = detail::min_jerk(w);
            p.along_dd = min_jerk_accel(w) * dw * dw - 2.0 * c * min_jerk_speed(w);
            break;
        }
        case StrokeShape::TwoSubmovements: {
            const double f1 = cycle.first_share;
            const double a1 = cycle.first_span;
            const double b2 = cycle.second_start;
            const double a2 = 1.0 - b2;
            const double x1 = tau / a1;
            const double x2 = (tau - b2) / a2;
            p.along = f1 * detail::min_jerk(x1) + (1.0 - f1) * detail::min_jerk(x2);
            p.along_dd =
                f1 * min_jerk_accel(x1) / (a1 * a1) + (1.0 - f1) * min_jerk_accel(x2) / (a2 * a2);
            break;
        }
    }
    return p;
}

/// The share of the rotation Delta done at tau (RotationProfile).
double rotation_share(const Cycle& cycle, double tau) noexcept {
    switch (cycle.rotation_profile) {
        case RotationProfile::InStep:
            if (cycle.shape != StrokeShape::MinimumJerk) {
                return shape_point(cycle, tau).along;
            }
            break;  // s_mj(tau) = s_mj((tau - 0) / 1), below: the same bits as before shapes
        case RotationProfile::Linear:
            return std::clamp((tau - cycle.profile_offset) / cycle.profile_span, 0.0, 1.0);
        case RotationProfile::Shifted:
        case RotationProfile::Early:
        case RotationProfile::Late:
            break;
    }
    return detail::min_jerk((tau - cycle.profile_offset) / cycle.profile_span);
}

double progress(const Cycle& cycle, double t) noexcept {
    return (t - cycle.onset_s) / cycle.duration_s;
}

Vec3 attitude_at(const Cycle& cycle, double t) noexcept {
    const double r = rotation_share(cycle, progress(cycle, t));
    const double since_start = t - cycle.start_s;
    const double put_down =
        cycle.reorient_s > 0 ? detail::min_jerk(since_start / cycle.reorient_s) : 0.0;
    Vec3 angles{};
    for (std::size_t i = 0; i < 3; ++i) {
        angles[i] = cycle.base_rad[i] + cycle.reorient_rad[i] * put_down +
                    cycle.drift_rad_s[i] * since_start + cycle.rotation_rad[i] * r;
    }
    return angles;
}

Vec3 position_at(const Cycle& cycle, double t) noexcept {
    if (!cycle.has_stroke) {
        return cycle.start_nav_m;
    }
    const double tau = std::clamp(progress(cycle, t), 0.0, 1.0);
    const double bump = std::sin(kPi * tau);
    Vec3 p{};
    if (cycle.shape == StrokeShape::MinimumJerk) {
        const double s = detail::min_jerk(tau);
        for (std::size_t i = 0; i < 3; ++i) {
            p[i] = cycle.start_nav_m[i] + cycle.step_nav_m[i] * s;
        }
    } else {
        const ShapePoint sp = shape_point(cycle, tau);
        for (std::size_t i = 0; i < 3; ++i) {
            p[i] = cycle.start_nav_m[i] + cycle.step_nav_m[i] * sp.along +
                   cycle.bow_nav_m[i] * sp.lateral;
        }
    }
    p[2] += cycle.lift_m * bump * bump;
    return p;
}

/// Translational acceleration of the sensor origin, without tremor.
Vec3 motion_accel_at(const Cycle& cycle, double t) noexcept {
    Vec3 a{};
    if (!cycle.has_stroke) {
        return a;
    }
    const double tau = progress(cycle, t);
    if (tau <= 0.0 || tau >= 1.0) {
        return a;
    }
    const double inv_t2 = 1.0 / (cycle.duration_s * cycle.duration_s);
    if (cycle.shape == StrokeShape::MinimumJerk) {
        const double sdd = min_jerk_accel(tau) * inv_t2;
        for (std::size_t i = 0; i < 3; ++i) {
            a[i] = cycle.step_nav_m[i] * sdd;
        }
    } else {
        const ShapePoint sp = shape_point(cycle, tau);
        for (std::size_t i = 0; i < 3; ++i) {
            a[i] =
                (cycle.step_nav_m[i] * sp.along_dd + cycle.bow_nav_m[i] * sp.lateral_dd) * inv_t2;
        }
    }
    // z = h sin^2(pi tau) = h (1 - cos(2 pi tau)) / 2  =>  z'' = 2 pi^2 h cos(2 pi tau) / T^2.
    a[2] += 2.0 * kPi * kPi * cycle.lift_m * std::cos(2.0 * kPi * tau) * inv_t2;
    return a;
}

double accel_norm_at(const Cycle& cycle, double t) noexcept {
    const Vec3 a = motion_accel_at(cycle, t);
    return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/// Peak |a_N| of a shape without a closed form: the largest of a fine grid, refined by a
/// golden-section search between the grid points around it (relative error far below 1e-6).
double searched_peak_accel_mps2(const Cycle& cycle) noexcept {
    const double dt = cycle.duration_s / kPeakGridSteps;
    int best = 0;
    double peak = 0;
    for (int i = 0; i <= kPeakGridSteps; ++i) {
        const double a = accel_norm_at(cycle, cycle.onset_s + dt * i);
        if (a > peak) {
            peak = a;
            best = i;
        }
    }
    constexpr double kInvPhi = 0.6180339887498949;
    double lo = cycle.onset_s + dt * std::max(0, best - 1);
    double hi = cycle.onset_s + dt * std::min(kPeakGridSteps, best + 1);
    double x1 = hi - kInvPhi * (hi - lo);
    double x2 = lo + kInvPhi * (hi - lo);
    double f1 = accel_norm_at(cycle, x1);
    double f2 = accel_norm_at(cycle, x2);
    for (int k = 0; k < 40; ++k) {
        if (f1 > f2) {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - kInvPhi * (hi - lo);
            f1 = accel_norm_at(cycle, x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + kInvPhi * (hi - lo);
            f2 = accel_norm_at(cycle, x2);
        }
    }
    return std::max({peak, f1, f2});
}

double peak_accel_mps2(const Cycle& cycle) noexcept {
    if (cycle.shape != StrokeShape::MinimumJerk) {
        return searched_peak_accel_mps2(cycle);
    }
    const double horizontal = std::hypot(cycle.step_nav_m[0], cycle.step_nav_m[1]) /
                              (cycle.duration_s * cycle.duration_s);
    if (cycle.lift_m == 0.0) {
        return kMinJerkPeakAccel * horizontal;
    }
    // With a lift bump the peak is off the analytic points: search finely (once per stroke).
    constexpr int kSteps = 400;
    double peak = 0;
    for (int i = 0; i <= kSteps; ++i) {
        const double t = cycle.onset_s + cycle.duration_s * static_cast<double>(i) / kSteps;
        const Vec3 a = motion_accel_at(cycle, t);
        peak = std::max(peak, std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]));
    }
    return peak;
}

struct Subject {
    double press_mean_s = 0;
    double release_mean_s = 0;
    double tremor_mps2 = 0;
    double tremor_rad_s = 0;
    Vec3 tremor_cos{};  ///< cos and sin of the per-axis tremor phases
    Vec3 tremor_sin{};
};

/// The uncalibrated sensor's errors: f_2 = (I + S + M) f_B + b + b_rw.
struct SensorErrors {
    std::array<Vec3, 3> gain{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};  ///< I + S + M, row-major
    Vec3 bias_mps2{};
    double walk_step_mps2 = 0;  ///< random-walk sigma per conversion
};

/// The sensor's conversion chain between host samples.
struct Converter {
    double period_s = 0;     ///< conversion spacing in host time (sensor clock error included)
    double next_time_s = 0;  ///< time of the next conversion
    int substeps = 1;
    double lp_decay = 0;   ///< exp(-h_sub / tau) of the first-order low-pass
    double lp_ramp = 0;    ///< tau (1 - decay) / h_sub, the first-order-hold correction
    double noise_rho = 0;  ///< AR(1) coefficient of the low-passed noise between conversions
    double noise_innovation_mps2 = 0;
    Vec3 input_prev{};  ///< (I + S + M) f_B at the last evaluation
    Vec3 filtered{};    ///< low-pass state of the input
    Vec3 noise{};       ///< low-passed noise at the last conversion
    Vec3 walk{};        ///< bias random walk
    Vec3 output{};      ///< held value of the last conversion
};

/// Everything the simulator carries between samples (StrokeSimulator::State is this).
struct Engine {
    MotionParams motion;
    Rng motion_rng;
    Rng shape_rng;
    Rng button_rng;
    Rng sensor_rng;
    Rng noise_rng;
    Rng reorient_rng;
    Subject subject;
    SensorErrors errors;
    Converter conv;
    Cycle cycle;
    Vec3 reference_rad{};  ///< the drawn initial attitude, which roll and pitch revert to
    std::uint64_t strokes_begun = 0;
    double last_time_s = 0;
    bool has_sample = false;
};

}  // namespace

MotionParams preset_motion(Preset preset) noexcept {
    MotionParams m;  // the defaults are the Replica preset
    if (preset == Preset::Full) {
        m.distance_m = {0.01, 0.10};
        m.duration_mean_s = 0;
        m.duration_sigma_s = 0;
        m.duration_s = {0.3, 1.5};
        m.along_body_y = false;
        m.tilt_max_deg = 30.0;
        m.rotation_sigma_deg = 2.0;
        m.shifted_profile_fraction = 0.5;
        m.drift_sigma_deg_s = 0.2;
        m.lift_sigma_m = 0.0;
    }
    return m;
}

std::string_view name(StrokeShape shape) noexcept {
    switch (shape) {
        case StrokeShape::MinimumJerk:
            return "minimum_jerk";
        case StrokeShape::FastStart:
            return "fast_start";
        case StrokeShape::SlowStart:
            return "slow_start";
        case StrokeShape::TwoSubmovements:
            return "two_submovements";
        case StrokeShape::Bowed:
            return "bowed";
    }
    return "unknown";
}

std::string_view name(RotationProfile profile) noexcept {
    switch (profile) {
        case RotationProfile::InStep:
            return "in_step";
        case RotationProfile::Shifted:
            return "shifted";
        case RotationProfile::Linear:
            return "linear";
        case RotationProfile::Early:
            return "early";
        case RotationProfile::Late:
            return "late";
    }
    return "unknown";
}

namespace {

/// The field of a (const or not) mix that holds one shape's or profile's weight: one switch for
/// both accessors.
template <typename Mix>
auto& weight_field(Mix& m, StrokeShape shape) noexcept {
    switch (shape) {
        case StrokeShape::MinimumJerk:
            return m.minimum_jerk;
        case StrokeShape::FastStart:
            return m.fast_start;
        case StrokeShape::SlowStart:
            return m.slow_start;
        case StrokeShape::TwoSubmovements:
            return m.two_submovements;
        case StrokeShape::Bowed:
            break;
    }
    return m.bowed;
}

template <typename Mix>
auto& weight_field(Mix& m, RotationProfile profile) noexcept {
    switch (profile) {
        case RotationProfile::InStep:
            return m.in_step;
        case RotationProfile::Shifted:
            return m.shifted;
        case RotationProfile::Linear:
            return m.linear;
        case RotationProfile::Early:
            return m.early;
        case RotationProfile::Late:
            break;
    }
    return m.late;
}

template <typename Mix, typename Entries>
double weight_total(const Mix& m, const Entries& entries) noexcept {
    double sum = 0;
    for (const auto entry : entries) {
        sum += m.weight(entry);
    }
    return sum;
}

}  // namespace

double& ShapeMix::weight(StrokeShape shape) noexcept {
    return weight_field(*this, shape);
}

double ShapeMix::weight(StrokeShape shape) const noexcept {
    return weight_field(*this, shape);
}

double ShapeMix::total() const noexcept {
    return weight_total(*this, kStrokeShapes);
}

double& RotationMix::weight(RotationProfile profile) noexcept {
    return weight_field(*this, profile);
}

double RotationMix::weight(RotationProfile profile) const noexcept {
    return weight_field(*this, profile);
}

double RotationMix::total() const noexcept {
    return weight_total(*this, kRotationProfiles);
}

namespace detail {

std::array<double, 3> specific_force_body(double roll_rad,
                                          double pitch_rad,
                                          double yaw_rad,
                                          const std::array<double, 3>& accel_nav_mps2) noexcept {
    // f_B = Rx(roll)^T Ry(pitch)^T Rz(yaw)^T (a_N + g e_z), one axis at a time.
    const double vx = accel_nav_mps2[0];
    const double vy = accel_nav_mps2[1];
    const double vz = accel_nav_mps2[2] + kGravityMps2;
    const double cy = std::cos(yaw_rad);
    const double sy = std::sin(yaw_rad);
    const double cp = std::cos(pitch_rad);
    const double sp = std::sin(pitch_rad);
    const double cr = std::cos(roll_rad);
    const double sr = std::sin(roll_rad);
    const double wx = cy * vx + sy * vy;
    const double wy = -sy * vx + cy * vy;
    const double ux = cp * wx - sp * vz;
    const double uz = sp * wx + cp * vz;
    return {ux, cr * wy + sr * uz, -sr * wy + cr * uz};
}

double min_jerk(double tau) noexcept {
    const double x = std::clamp(tau, 0.0, 1.0);
    return x * x * x * (10.0 + x * (-15.0 + x * 6.0));
}

}  // namespace detail

struct StrokeSimulator::State : Engine {};

namespace {

/// Every weight finite and >= 0, with a positive sum.
template <typename Mix, typename Entries>
bool valid_weights(const Mix& mix, const Entries& entries) noexcept {
    for (const auto entry : entries) {
        if (!(mix.weight(entry) >= 0)) {
            return false;
        }
    }
    return std::isfinite(mix.total()) && mix.total() > 0;
}

void require(bool condition, const char* what) {
    if (!condition) {
        throw std::invalid_argument(std::string("zstar::sim::SimConfig: ") + what);
    }
}

bool valid_range(const Range& r, double lowest) {
    return std::isfinite(r.min) && std::isfinite(r.max) && r.min >= lowest && r.min <= r.max;
}

void validate(const SimConfig& c, const MotionParams& m) {
    require(std::isfinite(c.sample_rate_hz) && c.sample_rate_hz > 0, "sample_rate_hz must be > 0");
    require(std::isfinite(c.counts_per_g) && c.counts_per_g > 0, "counts_per_g must be > 0");
    require(c.noise_density_ug >= 0 && std::isfinite(c.noise_density_ug),
            "noise_density_ug must be >= 0");
    require(c.tremor_max_mg >= 0 && std::isfinite(c.tremor_max_mg), "tremor_max_mg must be >= 0");
    require(c.button_lag_sigma_s >= 0 && std::isfinite(c.button_lag_sigma_s),
            "button_lag_sigma_s must be >= 0");
    require(c.button_lag_mean_max_s >= 0 && std::isfinite(c.button_lag_mean_max_s),
            "button_lag_mean_max_s must be >= 0");
    require(std::isfinite(c.conversion_rate_hz) && c.conversion_rate_hz > 0,
            "conversion_rate_hz must be > 0");
    require(std::isfinite(c.lowpass_hz) && c.lowpass_hz > 0, "lowpass_hz must be > 0");
    require(c.clock_error_max >= 0 && c.clock_error_max < 0.5,
            "clock_error_max must be in [0, 0.5)");
    require(c.substeps >= 1 && c.substeps <= 1000, "substeps must be in [1, 1000]");
    require(c.bias_max_mg >= 0 && c.scale_error_max >= 0 && c.misalignment_max >= 0 &&
                c.bias_walk_mg_sqrt_min >= 0,
            "sensor error magnitudes must be >= 0");
    if (c.fixed_attitude_deg) {
        for (const double angle : *c.fixed_attitude_deg) {
            require(std::isfinite(angle), "fixed_attitude_deg must be finite");
        }
    }
    require(valid_range(m.distance_m, 0.0), "motion.distance_m must be 0 <= min <= max");
    require(valid_range(m.duration_s, 1e-3) && m.duration_s.max <= 3600,
            "motion.duration_s must be 1 ms <= min <= max <= 1 h");
    require(m.duration_sigma_s >= 0 && std::isfinite(m.duration_mean_s),
            "motion.duration_sigma_s must be >= 0");
    require(valid_range(m.rest_before_s, 1e-3) && valid_range(m.rest_after_s, 1e-3) &&
                m.rest_before_s.max <= 3600 && m.rest_after_s.max <= 3600,
            "motion rest ranges must be 1 ms <= min <= max <= 1 h");
    require(m.tilt_max_deg >= 0 && m.tilt_max_deg <= 80, "motion.tilt_max_deg must be in [0, 80]");
    require(m.rotation_sigma_deg >= 0 && m.rotation_sigma_deg <= 45,
            "motion.rotation_sigma_deg must be in [0, 45]");
    require(m.shifted_profile_fraction >= 0 && m.shifted_profile_fraction <= 1,
            "motion.shifted_profile_fraction must be in [0, 1]");
    require(m.drift_sigma_deg_s >= 0 && m.drift_sigma_deg_s <= 10,
            "motion.drift_sigma_deg_s must be in [0, 10]");
    require(m.lift_sigma_m >= 0 && m.lift_sigma_m <= 0.1,
            "motion.lift_sigma_m must be in [0, 0.1]");
    require(valid_weights(m.shapes, kStrokeShapes),
            "motion.shapes weights must be finite and >= 0, with a sum > 0");
    if (m.rotation_mix) {
        require(valid_weights(*m.rotation_mix, kRotationProfiles),
                "motion.rotation_mix weights must be finite and >= 0, with a sum > 0");
    }
    require(m.reorient_max_deg >= 0 && m.reorient_max_deg <= 80,
            "motion.reorient_max_deg must be in [0, 80]");
    require(m.reorient_s > 0 && m.reorient_s <= 10, "motion.reorient_s must be in (0, 10]");
}

/// The entry that u in [0, 1) falls on, in proportion to the mix's weights (all >= 0, sum > 0);
/// a zero weight is never picked.
template <typename Mix, typename Entries>
auto pick(const Mix& mix, const Entries& entries, double u) noexcept {
    double edge = u * mix.total();
    auto last = entries.front();
    for (const auto value : entries) {
        const double weight = mix.weight(value);
        if (weight <= 0.0) {
            continue;
        }
        last = value;
        if (edge < weight) {
            return value;
        }
        edge -= weight;
    }
    return last;  // rounding at the top end
}

StrokeShape pick_shape(const ShapeMix& w, double u) noexcept {
    return pick(w, kStrokeShapes, u);
}

RotationProfile pick_rotation(const RotationMix& w, double u) noexcept {
    return pick(w, kRotationProfiles, u);
}

/// Draws the cycle that follows `prev` (or the first one when prev is null).
Cycle make_cycle(Engine& st, const SimConfig& config, const Cycle* prev) {
    const MotionParams& m = st.motion;
    Cycle c;
    c.start_s = prev != nullptr ? prev->end_s : -kPreRollS;
    c.base_rad = prev != nullptr ? attitude_at(*prev, prev->end_s) : st.reference_rad;
    c.start_nav_m = prev != nullptr ? position_at(*prev, prev->end_s) : Vec3{};
    c.has_stroke = !config.max_strokes || st.strokes_begun < *config.max_strokes;
    if (!c.has_stroke) {
        c.end_s = std::numeric_limits<double>::infinity();
        return c;  // rest forever, with no drift so that the attitude stays bounded
    }
    ++st.strokes_begun;

    // Every draw happens in a fixed order whatever the options, so that streams stay aligned.
    Rng& rng = st.motion_rng;
    const double duration = m.duration_sigma_s > 0
                                ? std::clamp(rng.normal(m.duration_mean_s, m.duration_sigma_s),
                                             m.duration_s.min,
                                             m.duration_s.max)
                                : rng.uniform(m.duration_s);
    const double distance = rng.uniform(m.distance_m);
    const double heading_nav = rng.uniform(0.0, 2.0 * kPi);
    double rest_before = rng.uniform(m.rest_before_s);
    double rest_after = rng.uniform(m.rest_after_s);
    const bool shifted = rng.uniform() < m.shifted_profile_fraction;
    const double offset = rng.uniform(-0.2, 0.2);
    const double span = rng.uniform(0.6, 1.4);
    Vec3 drift{};
    Vec3 rotation{};
    for (auto& w : drift) {
        w = rng.normal() * m.drift_sigma_deg_s * kDegToRad;
    }
    for (auto& r : rotation) {
        r = rng.normal() * m.rotation_sigma_deg * kDegToRad;
    }
    const double lift = rng.normal() * m.lift_sigma_m;

    // Shapes and rotation profiles draw from their own stream, all of it for every stroke and in
    // a fixed order whatever the mix, so that a mix changes only what it selects.
    Rng& shape_rng = st.shape_rng;
    const double shape_pick = shape_rng.uniform();
    const double rotation_pick = shape_rng.uniform();
    const double warp = shape_rng.uniform(kWarpRange);
    const double first_share = shape_rng.uniform(kFirstShareRange);
    const bool pause = shape_rng.uniform() < 0.5;
    const double gap = shape_rng.uniform(kSubmovementGapRange);
    const double bow_share = shape_rng.uniform(kBowRange);
    const bool bow_left = shape_rng.uniform() < 0.5;
    const double early_offset = shape_rng.uniform(kEarlyOffsetRange);
    const double early_span = shape_rng.uniform(kProfileSpanRange);
    const double late_end = shape_rng.uniform(kLateEndRange);
    const double late_span = shape_rng.uniform(kProfileSpanRange);

    c.shape = pick_shape(m.shapes, shape_pick);
    if (prev != nullptr && m.reorient_max_deg > 0 && !config.fixed_attitude_deg) {
        // Put down in a new attitude (its own stream: the other draws stay as they were); roll
        // and pitch then revert towards the new attitude, not the first one.
        Rng& rr = st.reorient_rng;
        const double max = m.reorient_max_deg * kDegToRad;
        const Vec3 target{rr.uniform(-max, max),
                          rr.uniform(-max, max),
                          c.base_rad[2] + rr.uniform(-0.5 * kPi, 0.5 * kPi)};
        for (std::size_t i = 0; i < 3; ++i) {
            c.reorient_rad[i] = target[i] - c.base_rad[i];
        }
        c.reorient_s = m.reorient_s;
        st.reference_rad[0] = target[0];
        st.reference_rad[1] = target[1];
    }
    c.duration_s = duration;
    if (c.shape == StrokeShape::FastStart || c.shape == StrokeShape::SlowStart) {
        c.warp = c.shape == StrokeShape::FastStart ? warp : -warp;
    } else if (c.shape == StrokeShape::TwoSubmovements) {
        // Durations in proportion to sqrt(share): both sub-movements peak at the same |a|.
        const double root1 = std::sqrt(first_share);
        const double root2 = std::sqrt(1.0 - first_share);
        const double first_s = duration * root1 / (root1 + root2);
        const double second_s = duration - first_s;
        const double shift_s =
            pause ? gap : -std::min(gap, kMaxOverlapShare * std::min(first_s, second_s));
        c.duration_s = first_s + shift_s + second_s;
        c.first_share = first_share;
        c.first_span = first_s / c.duration_s;
        c.second_start = (first_s + shift_s) / c.duration_s;
    }
    c.lift_m = lift;
    c.rotation_profile = shifted ? RotationProfile::Shifted : RotationProfile::InStep;
    if (m.rotation_mix) {
        c.rotation_profile = pick_rotation(*m.rotation_mix, rotation_pick);
    }
    switch (c.rotation_profile) {
        case RotationProfile::InStep:
        case RotationProfile::Linear:
            c.profile_offset = 0.0;
            c.profile_span = 1.0;
            break;
        case RotationProfile::Shifted:
            c.profile_offset = offset;
            c.profile_span = span;
            break;
        case RotationProfile::Early:
            c.profile_offset = early_offset;
            c.profile_span = early_span;
            break;
        case RotationProfile::Late:
            c.profile_offset = late_end - late_span;
            c.profile_span = late_span;
            break;
    }
    // A shifted rotation may begin before the onset or end after the motion: make the rests
    // long enough that it completes inside this cycle, followed by some true rest.
    rest_before =
        std::max(rest_before, std::max(0.0, -c.profile_offset) * c.duration_s + kRotationSettleS);
    rest_after = std::max(
        rest_after,
        std::max(0.0, c.profile_offset + c.profile_span - 1.0) * c.duration_s + kRotationSettleS);
    const double rest_start = std::max(c.start_s, 0.0) + c.reorient_s;
    c.onset_s = rest_start + rest_before;
    const double motion_end = c.onset_s + c.duration_s;
    c.end_s = motion_end + rest_after;

    if (!config.fixed_attitude_deg) {
        c.drift_rad_s = drift;
        c.rotation_rad = rotation;
        for (std::size_t i = 0; i < 2; ++i) {  // roll and pitch revert; yaw wanders freely
            const double end_error = c.base_rad[i] + c.reorient_rad[i] +
                                     drift[i] * (c.end_s - c.start_s) - st.reference_rad[i];
            c.rotation_rad[i] -= kTiltReversion * end_error;
        }
    }

    // The Replica strokes run along the sensor's y axis: heading = yaw at onset + 90 deg.
    const double yaw_on = attitude_at(c, c.onset_s)[2];
    const double heading = m.along_body_y ? yaw_on + 0.5 * kPi : heading_nav;
    c.step_nav_m = {distance * std::cos(heading), distance * std::sin(heading), 0.0};
    if (c.shape == StrokeShape::Bowed) {
        // h [-sin a, cos a, 0] with h = +-bow_share D: the unit normal to the chord, scaled.
        const double h = bow_left ? bow_share : -bow_share;
        c.bow_nav_m = {-h * c.step_nav_m[1], h * c.step_nav_m[0], 0.0};
    }

    // Button: per-subject mean lag plus scatter, clipped so that the press and release stay in
    // the rest around this stroke and the button is held at mid-stroke.
    Rng& brng = st.button_rng;
    const double lag_press = brng.normal(st.subject.press_mean_s, config.button_lag_sigma_s);
    const double lag_release = brng.normal(st.subject.release_mean_s, config.button_lag_sigma_s);
    c.bounce_press_samples = 1 + static_cast<int>(brng.next_u64() % 3U);
    c.bounce_release_samples = 1 + static_cast<int>(brng.next_u64() % 3U);
    if (!config.button_bounce) {
        c.bounce_press_samples = 0;
        c.bounce_release_samples = 0;
    }
    const double margin = std::min(kButtonMarginSamples / config.sample_rate_hz,
                                   0.25 * std::min(rest_before, rest_after));
    c.press_s =
        c.onset_s +
        std::clamp(lag_press, -(rest_before - margin), kButtonMaxInsideShare * c.duration_s);
    c.release_s =
        motion_end +
        std::clamp(lag_release, -kButtonMaxInsideShare * c.duration_s, rest_after - margin);

    TruthStroke& truth = c.truth;
    truth.motion_start_s = c.onset_s;
    truth.motion_end_s = motion_end;
    truth.press_s = c.press_s;
    truth.release_s = c.release_s;
    // Reporting frame S: the navigation frame turned by -yaw at onset (the lift returns to 0).
    const double cy = std::cos(yaw_on);
    const double sy = std::sin(yaw_on);
    truth.displacement_m = {cy * c.step_nav_m[0] + sy * c.step_nav_m[1],
                            -sy * c.step_nav_m[0] + cy * c.step_nav_m[1],
                            0.0};
    truth.distance_m = std::hypot(truth.displacement_m[0], truth.displacement_m[1]);
    truth.peak_lsb = peak_accel_mps2(c) / kG * config.counts_per_g;
    truth.shape = c.shape;
    truth.rotation = c.rotation_profile;
    return c;
}

void publish(Cycle& cycle, const SimConfig& config, std::vector<TruthStroke>& strokes) {
    if (cycle.has_stroke && !cycle.published) {
        cycle.published = true;
        if (config.truth_kept && strokes.size() >= *config.truth_kept) {
            if (*config.truth_kept == 0) {
                return;
            }
            strokes.erase(strokes.begin());  // the bound is small: a short move, no reallocation
        }
        strokes.push_back(cycle.truth);
    }
}

/// Moves the current cycle forward until it contains t (t never goes back).
void advance_to(Engine& st, const SimConfig& config, std::vector<TruthStroke>& strokes, double t) {
    while (t >= st.cycle.end_s) {
        publish(st.cycle, config, strokes);
        Cycle next = make_cycle(st, config, &st.cycle);
        st.cycle = next;
    }
}

/// (I + S + M) f_B at time t, tremor included.
Vec3 sensor_input(Engine& st,
                  const SimConfig& config,
                  std::vector<TruthStroke>& strokes,
                  double t) {
    advance_to(st, config, strokes, t);
    const Cycle& cycle = st.cycle;
    Vec3 accel = motion_accel_at(cycle, t);
    const Subject& subject = st.subject;
    if (subject.tremor_mps2 != 0.0) {
        // A sin(w t + phase_i) = A (sin(w t) cos(phase_i) + cos(w t) sin(phase_i)).
        const double arg = subject.tremor_rad_s * t;
        const double s = std::sin(arg);
        const double c = std::cos(arg);
        for (std::size_t i = 0; i < 3; ++i) {
            accel[i] +=
                subject.tremor_mps2 * (s * subject.tremor_cos[i] + c * subject.tremor_sin[i]);
        }
    }
    const Vec3 angles = attitude_at(cycle, t);
    const Vec3 f = detail::specific_force_body(angles[0], angles[1], angles[2], accel);
    const auto& gain = st.errors.gain;
    return {gain[0][0] * f[0] + gain[0][1] * f[1] + gain[0][2] * f[2],
            gain[1][0] * f[0] + gain[1][1] * f[1] + gain[1][2] * f[2],
            gain[2][0] * f[0] + gain[2][1] * f[1] + gain[2][2] * f[2]};
}

/// Runs the sensor's conversion at conv.next_time_s: the low-pass across the interval (input
/// evaluated at substeps points, first-order hold, exact discretisation), then noise and bias.
void convert(Engine& st, const SimConfig& config, std::vector<TruthStroke>& strokes) {
    Converter& conv = st.conv;
    const double end = conv.next_time_s;
    const double begin = end - conv.period_s;
    for (int k = 1; k <= conv.substeps; ++k) {
        const double t = k == conv.substeps
                             ? end
                             : begin + conv.period_s * static_cast<double>(k) / conv.substeps;
        const Vec3 u = sensor_input(st, config, strokes, t);
        for (std::size_t i = 0; i < 3; ++i) {
            // y(h) = a y0 + u1 - a u0 - (u1 - u0) tau (1 - a) / h for a linear input ramp.
            conv.filtered[i] = conv.lp_decay * conv.filtered[i] + u[i] -
                               conv.lp_decay * conv.input_prev[i] -
                               (u[i] - conv.input_prev[i]) * conv.lp_ramp;
        }
        conv.input_prev = u;
    }
    if (conv.noise_innovation_mps2 > 0.0) {
        for (auto& n : conv.noise) {
            n = conv.noise_rho * n + conv.noise_innovation_mps2 * st.noise_rng.normal();
        }
    }
    if (config.sensor_errors && st.errors.walk_step_mps2 > 0.0) {
        for (auto& w : conv.walk) {
            w += st.errors.walk_step_mps2 * st.sensor_rng.normal();
        }
    }
    for (std::size_t i = 0; i < 3; ++i) {
        conv.output[i] = conv.filtered[i] + conv.noise[i] + conv.walk[i] + st.errors.bias_mps2[i];
    }
    conv.next_time_s += conv.period_s;
}

std::uint8_t button_at(const Cycle& cycle, double t, double rate_hz) noexcept {
    if (!cycle.has_stroke || t < cycle.press_s) {
        return 0;
    }
    // Bounce: for 2n samples after an edge, every other sample reads the previous state.
    const auto chatters = [&](double edge, int samples) {
        if (samples <= 0) {
            return false;
        }
        const double since = std::floor((t - edge) * rate_hz);
        return since < 2.0 * samples && std::fmod(since, 2.0) == 1.0;
    };
    if (t < cycle.release_s) {
        return chatters(cycle.press_s, cycle.bounce_press_samples) ? 0 : 1;
    }
    return chatters(cycle.release_s, cycle.bounce_release_samples) ? 1 : 0;
}

}  // namespace

StrokeSimulator::StrokeSimulator(const SimConfig& config)
    : config_(config)
    , state_(std::make_unique<State>()) {
    State& st = *state_;
    st.motion = config.motion ? *config.motion : preset_motion(config.preset);
    validate(config_, st.motion);
    const std::uint64_t seed = config.seed;
    Rng subject_rng(seed, kStreamSubject);
    st.motion_rng = Rng(seed, kStreamMotion);
    st.shape_rng = Rng(seed, kStreamShape);
    st.button_rng = Rng(seed, kStreamButton);
    st.sensor_rng = Rng(seed, kStreamSensor);
    st.noise_rng = Rng(seed, kStreamNoise);
    st.reorient_rng = Rng(seed, kStreamReorient);

    // The subject: initial attitude, tremor, button habits.
    const double tilt = st.motion.tilt_max_deg * kDegToRad;
    st.reference_rad = {subject_rng.uniform(-tilt, tilt),
                        subject_rng.uniform(-tilt, tilt),
                        subject_rng.uniform(-kPi, kPi)};
    if (config.fixed_attitude_deg) {
        for (std::size_t i = 0; i < 3; ++i) {
            st.reference_rad[i] = (*config.fixed_attitude_deg)[i] * kDegToRad;
        }
    }
    const double tremor_min_mg = std::min(1.5, config.tremor_max_mg);
    st.subject.tremor_mps2 = subject_rng.uniform(tremor_min_mg, config.tremor_max_mg) * kMgToMps2;
    st.subject.tremor_rad_s = 2.0 * kPi * subject_rng.uniform(6.0, 12.0);
    for (std::size_t i = 0; i < 3; ++i) {
        const double phase = subject_rng.uniform(0.0, 2.0 * kPi);
        st.subject.tremor_cos[i] = std::cos(phase);
        st.subject.tremor_sin[i] = std::sin(phase);
    }
    const double lag_max = config.button_lag_mean_max_s;
    st.subject.press_mean_s = subject_rng.uniform(-lag_max, lag_max);
    st.subject.release_mean_s = subject_rng.uniform(-lag_max, lag_max);

    // The sensor: clock, then its errors (drawn even when unused, to keep the stream aligned).
    Rng& srng = st.sensor_rng;
    const double clock_error = srng.uniform(-config.clock_error_max, config.clock_error_max);
    const double phase = srng.uniform();
    std::array<Vec3, 3> gain{};
    for (std::size_t i = 0; i < 3; ++i) {
        for (std::size_t j = 0; j < 3; ++j) {
            gain[i][j] = i == j
                             ? 1.0 + srng.uniform(-config.scale_error_max, config.scale_error_max)
                             : srng.uniform(-config.misalignment_max, config.misalignment_max);
        }
    }
    Vec3 bias{};
    for (auto& b : bias) {
        b = srng.uniform(-config.bias_max_mg, config.bias_max_mg) * kMgToMps2;
    }
    if (config.sensor_errors) {
        st.errors.gain = gain;
        st.errors.bias_mps2 = bias;
    }

    Converter& conv = st.conv;
    conv.period_s = 1.0 / (config.conversion_rate_hz * (1.0 + clock_error));
    conv.substeps = config.substeps;
    const double tau_s = 1.0 / (2.0 * kPi * config.lowpass_hz);
    const double sub_s = conv.period_s / config.substeps;
    conv.lp_decay = std::exp(-sub_s / tau_s);
    conv.lp_ramp = tau_s * (1.0 - conv.lp_decay) / sub_s;
    // White noise of one-sided density n_d through the first-order low-pass has variance
    // n_d^2 (pi / 2) f_c; sampled every period it is an AR(1) process.
    const double noise_sigma =
        config.noise_density_ug * kUgToMps2 * std::sqrt(0.5 * kPi * config.lowpass_hz);
    conv.noise_rho = std::exp(-conv.period_s / tau_s);
    conv.noise_innovation_mps2 = noise_sigma * std::sqrt(1.0 - conv.noise_rho * conv.noise_rho);
    st.errors.walk_step_mps2 =
        config.bias_walk_mg_sqrt_min * kMgToMps2 * std::sqrt(conv.period_s / 60.0);

    st.cycle = make_cycle(st, config_, nullptr);
    // The first conversion falls in (-period, 0]; the filter starts settled one period earlier.
    conv.next_time_s = -phase * conv.period_s;
    conv.input_prev = sensor_input(st, config_, strokes_, conv.next_time_s - conv.period_s);
    conv.filtered = conv.input_prev;
    if (noise_sigma > 0.0) {
        for (auto& n : conv.noise) {
            n = noise_sigma * st.noise_rng.normal();
        }
    }
}

StrokeSimulator::StrokeSimulator(const StrokeSimulator& other)
    : config_(other.config_)
    , index_(other.index_)
    , strokes_(other.strokes_)
    , state_(other.state_ ? std::make_unique<State>(*other.state_) : nullptr) {}

StrokeSimulator& StrokeSimulator::operator=(const StrokeSimulator& other) {
    if (this != &other) {
        StrokeSimulator copy(other);
        *this = std::move(copy);
    }
    return *this;
}

StrokeSimulator::StrokeSimulator(StrokeSimulator&& other) noexcept = default;
StrokeSimulator& StrokeSimulator::operator=(StrokeSimulator&& other) noexcept = default;
StrokeSimulator::~StrokeSimulator() = default;

const MotionParams& StrokeSimulator::motion() const noexcept {
    return state_->motion;
}

SimSample StrokeSimulator::next() noexcept {
    State& st = *state_;
    const double t = static_cast<double>(index_) / config_.sample_rate_hz;
    // The host poll takes the latest finished conversion.
    while (st.conv.next_time_s <= t) {
        convert(st, config_, strokes_);
    }
    advance_to(st, config_, strokes_, t);
    if (t >= st.cycle.onset_s) {
        publish(st.cycle, config_, strokes_);
    }

    SimSample sample;
    for (std::size_t i = 0; i < 3; ++i) {
        const double counts =
            std::clamp(st.conv.output[i] / kG * config_.counts_per_g, -128.0, 127.0);
        sample.counts[i] = static_cast<std::int16_t>(std::round(counts));
    }
    sample.buttons = button_at(st.cycle, t, config_.sample_rate_hz);
    st.last_time_s = t;
    st.has_sample = true;
    ++index_;
    return sample;
}

SimProbe StrokeSimulator::probe() const noexcept {
    SimProbe p;
    const State& st = *state_;
    if (!st.has_sample) {
        return p;
    }
    p.time_s = st.last_time_s;
    p.sensor_output_mps2 = st.conv.output;
    p.attitude_rad = attitude_at(st.cycle, st.last_time_s);
    p.position_nav_m = position_at(st.cycle, st.last_time_s);
    return p;
}

}  // namespace zstar::sim
