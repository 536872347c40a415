// Self-calibration from the rests of a session (core/METHODS.md "Self-calibration"): at rest the
// accelerometer reads 1 g, so the mean readings of still rests in many attitudes refine the
// sensor's bias, scale and cross-axis terms, with a gate, a confidence and its own text file.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "zstar/core/calibration.hpp"

namespace zstar::core {

/// off: nothing is collected; report: rests are collected and fitted, the result is reported but
/// never applied; apply: the refined calibration is used for the strokes after it engages.
enum class SelfCalibrationMode : std::uint8_t { Off, Report, Apply };

/// One still rest: its mean reading in raw g (the receiver's K, before any calibration) and how
/// still it was.
struct RestObservation {
    Eigen::Vector3d mean_g{0, 0, 0};
    double rms_dev_g = 0;       ///< RMS of |reading - mean| over the rest, g
    std::uint32_t samples = 0;  ///< samples averaged

    bool operator==(const RestObservation&) const = default;
};

/// Every parameter of rest detection, the fit and its gate (daemon/CONFIG.md [calibration]).
struct SelfCalibrationConfig {
    SelfCalibrationMode mode = SelfCalibrationMode::Apply;
    // Rest detection (RestDetector), on the raw readings.
    double block_s = 0.25;      ///< stillness is judged on blocks of this length
    double min_rest_s = 0.5;    ///< still time a rest needs, its first and last block left out
    double max_range_g = 0.06;  ///< a block is still if every axis spans at most this (4 counts)
    double max_step_g = 0.016;  ///< ... and its mean is within this of the rest's (1 count)
    // Storage and the robust first pass.
    std::size_t capacity = 64;     ///< rests kept (at most SelfCalibrator::kMaxRests)
    double max_rest_dev_g = 0.04;  ///< a rest whose RMS deviation exceeds this moved: rejected
    double max_norm_error = 0.3;   ///< a rest with | |a| - 1 | above this (base) is rejected
    double outlier_mads = 5.0;     ///< ... and one this many MADs of |a| from the median
    // The fit (bias + symmetric scale/cross-axis correction, ridge towards the base).
    double rest_sigma_g = 0.005;  ///< assumed 1-sigma error of a rest's |a| (quantisation)
    double prior_bias_g = 0.1;    ///< prior 1-sigma of the bias correction, per axis
    double prior_scale = 0.05;    ///< prior 1-sigma of a scale correction
    double prior_cross = 0.03;    ///< prior 1-sigma of a cross-axis correction
    // The gate.
    std::size_t min_rests = 12;  ///< usable rests before a fit is tried
    double min_spread_deg = 30;  ///< attitude spread (narrowest direction) before a fit is tried
    double min_gain = 0.25;      ///< the held-out |a| error must drop by at least this share
    double min_error_g = 0.004;  ///< ... from at least this RMS (else nothing to correct)
};

/// Where the self-calibration stands.
enum class SelfCalibrationState : std::uint8_t {
    Collecting,  ///< fewer than min_rests usable rests, or a spread under min_spread_deg
    Refused,     ///< enough rests and spread, but the fit does not pass its own check
    Ready,       ///< the fit passes: the refined calibration is calibration()
};

std::string_view to_string(SelfCalibrationState state) noexcept;
std::string_view to_string(SelfCalibrationMode mode) noexcept;

/// The last fit, for STATUS and logs.
struct SelfCalibrationReport {
    SelfCalibrationState state = SelfCalibrationState::Collecting;
    std::size_t rests = 0;     ///< usable rests (stored minus rejected)
    std::size_t rejected = 0;  ///< stored rests the robust first pass or the fit rejected
    double spread_deg = 0;     ///< attitude spread of the usable rests, narrowest direction
    double before_g = 0;       ///< RMS of |a| - 1 over the usable rests, base calibration
    double after_g = 0;        ///< the same with the fit (in sample)
    double heldout_g = 0;      ///< the same on held-out rests (k-fold cross-validation)
    double confidence = 0;     ///< 1 - heldout^2 / before^2, in [0, 1]
    unsigned determined = 0;   ///< of the 9 parameter directions, how many the rests determine
    /// The last fit (or, when none ran, the calibration kept applied) relative to the base: bias
    /// change (raw g), scale change (diagonal of matrix * base^-1, minus 1) and the largest
    /// cross-axis term. Zero until a fit ran.
    Eigen::Vector3d bias_change_g{0, 0, 0};
    Eigen::Vector3d scale_change{0, 0, 0};
    double cross_max = 0;
    bool engaged =
        false;  ///< calibration() is the refined one (applied by the pipeline in apply mode)
    std::uint64_t fits = 0;
};

/// Collects rest means and refines the base calibration from them. Sans-I/O, deterministic (the
/// same rests in the same order give the same result, bit for bit), no allocation after
/// construction: rests live in a fixed array. Each add_rest() re-fits (a few hundred
/// microseconds for 64 rests), but for a near-duplicate while the gate is closed (add_rest).
class SelfCalibrator {
public:
    static constexpr std::size_t kMaxRests = 128;

    /// Throws std::invalid_argument for an out-of-range configuration (naming the field).
    SelfCalibrator(const SelfCalibrationConfig& config, const SensorCalibration& base);

    /// Stores a rest (when full, the older of the two closest attitudes goes) and re-fits. One
    /// exception: while the state is Collecting, a rest that a full store receives within 1
    /// degree of a stored attitude defers the fit (report() stays as it was) until the 8th such
    /// rest since the last fit; any other rest re-fits. True when calibration() changed.
    bool add_rest(const RestObservation& rest) noexcept;
    /// Stores rests persisted by an earlier run (oldest first), then fits once. True when
    /// calibration() changed.
    bool restore(std::span<const RestObservation> rests) noexcept;
    /// Forgets every rest; calibration() returns to the base.
    void clear() noexcept;

    [[nodiscard]] const SensorCalibration& base() const noexcept { return base_; }
    /// The refined calibration while the fit passes its gate, else the base. A refit that no
    /// longer passes keeps the refined one while it still beats the base on the rests.
    [[nodiscard]] const SensorCalibration& calibration() const noexcept {
        return report_.engaged ? refined_ : base_;
    }
    [[nodiscard]] const SelfCalibrationReport& report() const noexcept { return report_; }
    /// The stored rests, oldest first.
    [[nodiscard]] std::span<const RestObservation> rests() const noexcept {
        return {rests_.data(), count_};
    }
    [[nodiscard]] const SelfCalibrationConfig& config() const noexcept { return config_; }

private:
    using Params = Eigen::Matrix<double, 9, 1>;

    /// Stores `rest`; when the store was full, the older of the two closest attitudes (the new
    /// rest included) went. Returns the cosine between the new rest and the closest attitude
    /// stored before it when the store was full (-2 when there was room).
    double store(const RestObservation& rest) noexcept;
    bool refit() noexcept;
    void screen() noexcept;
    /// The MAP fit over the usable rests, leaving out fold `skip_fold` of `folds` (0: none).
    Params fit(std::size_t skip_fold, std::size_t folds) const noexcept;
    [[nodiscard]] double residual(const Params& p, std::size_t i) const noexcept;
    [[nodiscard]] SensorCalibration compose(const Params& p) const noexcept;

    SelfCalibrationConfig config_;
    SensorCalibration base_;
    SensorCalibration refined_;
    SelfCalibrationReport report_;
    std::array<RestObservation, kMaxRests> rests_{};
    std::array<Eigen::Vector3d, kMaxRests> corrected_{};  ///< base.apply(mean), per rest
    std::array<bool, kMaxRests> usable_{};
    std::size_t count_ = 0;
    std::size_t duplicates_since_fit_ = 0;  ///< add_rest: near-duplicates stored without a fit
};

/// What the self-calibration file keeps per sensor: the calibration the rests refine (to notice
/// that it changed), the rests (oldest first), and the refined calibration when it was applied
/// (for people; a restart re-fits from the rests).
struct SelfCalibrationRecord {
    unsigned sensor = 0;
    SensorCalibration base;
    std::vector<RestObservation> rests;
    std::optional<SensorCalibration> refined;
};

/// The self-calibration file's text: `sensor = N` opens a sensor's block, then `base_bias`,
/// `base_matrix`, `rest = x y z rms_dev samples` lines, and `bias`/`matrix`/`residual` when a
/// refined calibration is applied. Numbers with 17 significant digits (exact round trip).
[[nodiscard]] std::string format_self_calibration(std::span<const SelfCalibrationRecord> records);
/// Parses that text; throws std::runtime_error "NAME:LINE: what".
[[nodiscard]] std::vector<SelfCalibrationRecord> parse_self_calibration_text(
    std::string_view text, const std::string& name);

}  // namespace zstar::core
