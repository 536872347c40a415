// Self-calibration from rests: the robust first pass, the ridge-regularised fit of a bias and a
// symmetric scale/cross-axis correction of the base calibration, its gate (rests, spread,
// held-out gain), and the text of the self-calibration file.
#include "zstar/core/self_calibrator.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "key_value_text.hpp"

namespace zstar::core {
namespace {

using Matrix9d = Eigen::Matrix<double, 9, 9>;

/// Gauss-Newton iterations of one fit (it converges in 3-5 from the base).
constexpr int kMaxIterations = 20;
/// Huber weight: residuals beyond this many rest sigmas count linearly, not squared.
constexpr double kHuberSigmas = 2.0;
/// A parameter direction is "determined" when the rests carry this many times the prior's
/// information on it (its posterior sigma at most 0.3 of the prior's).
constexpr double kDeterminedRatio = 10.0;
/// Folds of the cross-validation (fewer with fewer rests).
constexpr std::size_t kFolds = 8;
/// A passing fit replaces the applied one only if it moves some rest's corrected reading by
/// more than this (g): no churn at the noise level.
constexpr double kMinChangeG = 0.0005;
/// The smallest spread of |a| the outlier test assumes (g): MADs of a few rests can be ~0.
constexpr double kMinMadG = 0.003;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

double median_of(std::span<double> values) noexcept {
    if (values.empty()) {
        return 0;
    }
    const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), mid, values.end());
    double m = *mid;
    if (values.size() % 2 == 0) {
        m = 0.5 * (m + *std::max_element(values.begin(), mid));
    }
    return m;
}

/// Parameters: bias correction d (3, g, in the base-corrected frame), then the symmetric
/// correction E: xx, yy, zz, xy, xz, yz. corrected = (I + E) (base(raw) - d).
Eigen::Matrix3d gain_of(const Eigen::Matrix<double, 9, 1>& p) noexcept {
    Eigen::Matrix3d e;
    e << p(3), p(6), p(7), p(6), p(4), p(8), p(7), p(8), p(5);
    return Eigen::Matrix3d::Identity() + e;
}

}  // namespace

std::string_view to_string(SelfCalibrationState state) noexcept {
    switch (state) {
        case SelfCalibrationState::Collecting:
            return "collecting";
        case SelfCalibrationState::Refused:
            return "refused";
        case SelfCalibrationState::Ready:
            return "ready";
    }
    return "collecting";
}

std::string_view to_string(SelfCalibrationMode mode) noexcept {
    switch (mode) {
        case SelfCalibrationMode::Off:
            return "off";
        case SelfCalibrationMode::Report:
            return "report";
        case SelfCalibrationMode::Apply:
            return "apply";
    }
    return "off";
}

SelfCalibrator::SelfCalibrator(const SelfCalibrationConfig& config, const SensorCalibration& base)
    : config_(config)
    , base_(base)
    , refined_(base) {
    const auto positive = [](double v) {
        return std::isfinite(v) && v > 0;
    };
    if (config_.capacity < 3 || config_.capacity > kMaxRests) {
        throw std::invalid_argument("self-calibration: capacity must be 3.." +
                                    std::to_string(kMaxRests));
    }
    if (config_.min_rests < 3 || config_.min_rests > config_.capacity) {
        throw std::invalid_argument("self-calibration: min_rests must be 3..capacity");
    }
    if (!positive(config_.rest_sigma_g) || !positive(config_.prior_bias_g) ||
        !positive(config_.prior_scale) || !positive(config_.prior_cross) ||
        !positive(config_.max_rest_dev_g) || !positive(config_.max_norm_error) ||
        !positive(config_.outlier_mads)) {
        throw std::invalid_argument("self-calibration: sigmas and bounds must be positive");
    }
    if (!(config_.min_spread_deg >= 0 && config_.min_spread_deg <= 180) ||
        !(config_.min_gain >= 0 && config_.min_gain < 1) || !(config_.min_error_g >= 0)) {
        throw std::invalid_argument(
            "self-calibration: min_spread_deg in [0, 180], min_gain in [0, 1), min_error_g >= 0");
    }
    if (!base_.bias_g.allFinite() || !base_.matrix.allFinite() ||
        !(std::abs(base_.matrix.determinant()) > 1e-9)) {
        throw std::invalid_argument("self-calibration: the base calibration is not invertible");
    }
}

void SelfCalibrator::clear() noexcept {
    count_ = 0;
    duplicates_since_fit_ = 0;
    report_ = SelfCalibrationReport{};
    refined_ = base_;
}

double SelfCalibrator::store(const RestObservation& rest) noexcept {
    if (count_ < config_.capacity) {
        rests_[count_++] = rest;
        return -2.0;
    }
    // Full: of the two closest attitudes (the new rest included) the older goes, so that the
    // store keeps the spread of attitudes and, among near-duplicates, the newest reading.
    // (The unit directions once each, not once per pair: this runs at every rest.)
    std::array<Eigen::Vector3d, kMaxRests + 1> directions;
    for (std::size_t k = 0; k <= count_; ++k) {
        const Eigen::Vector3d& m = k < count_ ? rests_[k].mean_g : rest.mean_g;
        const double n = m.norm();
        directions[k] = n > 0 ? Eigen::Vector3d(m / n) : Eigen::Vector3d::Zero();
    }
    std::size_t drop = 0;
    double best = -2.0;
    double nearest = -2.0;  // the new rest's closest stored attitude
    for (std::size_t i = 0; i < count_; ++i) {
        const Eigen::Vector3d& di = directions[i];
        for (std::size_t j = i + 1; j <= count_; ++j) {
            const double cosine = di.dot(directions[j]);
            if (cosine > best) {
                best = cosine;
                drop = i;
            }
        }
        nearest = std::max(nearest, di.dot(directions[count_]));
    }
    std::copy(rests_.begin() + static_cast<std::ptrdiff_t>(drop + 1),
              rests_.begin() + static_cast<std::ptrdiff_t>(count_),
              rests_.begin() + static_cast<std::ptrdiff_t>(drop));
    rests_[count_ - 1] = rest;
    return nearest;
}

bool SelfCalibrator::add_rest(const RestObservation& rest) noexcept {
    // A full store given a rest within a degree of one it holds (a near-duplicate attitude),
    // while still collecting (too few rests or too little spread): the gate cannot open on
    // that, so the fit (a few microseconds, at every rest of a long session) waits for a new
    // attitude, or for the 8th such rest, which keeps the report fresh. Which rest the store
    // dropped does not matter: a rest more than a degree from every stored one may widen the
    // spread and is fitted at once, even when the store made room by thinning an older pair.
    const double cos_1deg = 0.99984769515639127;
    const double nearest = store(rest);
    if (nearest > cos_1deg && report_.state == SelfCalibrationState::Collecting &&
        ++duplicates_since_fit_ < 8) {
        return false;
    }
    duplicates_since_fit_ = 0;
    return refit();
}

bool SelfCalibrator::restore(std::span<const RestObservation> rests) noexcept {
    for (const RestObservation& r : rests) {
        static_cast<void>(store(r));
    }
    duplicates_since_fit_ = 0;
    return refit();
}

double SelfCalibrator::residual(const Params& p, std::size_t i) const noexcept {
    const Eigen::Vector3d y = gain_of(p) * (corrected_[i] - p.head<3>());
    return y.norm() - 1.0;
}

SensorCalibration SelfCalibrator::compose(const Params& p) const noexcept {
    // (I + E) (M0 (r - b0) - d) = (I + E) M0 (r - (b0 + M0^-1 d)).
    SensorCalibration c;
    c.matrix = gain_of(p) * base_.matrix;
    c.bias_g = base_.bias_g + base_.matrix.inverse() * p.head<3>();
    return c;
}

void SelfCalibrator::screen() noexcept {
    std::array<double, kMaxRests> norms{};
    std::size_t n = 0;
    for (std::size_t i = 0; i < count_; ++i) {
        const RestObservation& r = rests_[i];
        corrected_[i] = base_.apply(r.mean_g);
        const double norm = corrected_[i].norm();
        usable_[i] = r.mean_g.allFinite() && std::isfinite(r.rms_dev_g) &&
                     r.rms_dev_g <= config_.max_rest_dev_g &&
                     std::abs(norm - 1.0) <= config_.max_norm_error;
        if (usable_[i]) {
            norms[n++] = norm;
        }
    }
    // |a| far from the median of the rests: a reading that was no rest (or a bad sample).
    const double med = median_of(std::span<double>(norms.data(), n));
    for (std::size_t k = 0; k < n; ++k) {
        norms[k] = std::abs(norms[k] - med);
    }
    const double mad = 1.4826 * median_of(std::span<double>(norms.data(), n));
    const double limit = config_.outlier_mads * std::max({mad, kMinMadG, config_.rest_sigma_g});
    for (std::size_t i = 0; i < count_; ++i) {
        if (usable_[i] && std::abs(corrected_[i].norm() - med) > limit) {
            usable_[i] = false;
        }
    }
}

SelfCalibrator::Params SelfCalibrator::fit(std::size_t skip_fold,
                                           std::size_t folds) const noexcept {
    Params prior_info;
    const double b = 1.0 / (config_.prior_bias_g * config_.prior_bias_g);
    const double s = 1.0 / (config_.prior_scale * config_.prior_scale);
    const double c = 1.0 / (config_.prior_cross * config_.prior_cross);
    prior_info << b, b, b, s, s, s, c, c, c;
    const double inv_var = 1.0 / (config_.rest_sigma_g * config_.rest_sigma_g);
    Params p = Params::Zero();
    for (int it = 0; it < kMaxIterations; ++it) {
        Matrix9d h = prior_info.asDiagonal();
        Params g = prior_info.cwiseProduct(p);
        const Eigen::Matrix3d a = gain_of(p);
        const Eigen::Vector3d d = p.head<3>();
        std::size_t rank = 0;
        for (std::size_t i = 0; i < count_; ++i) {
            if (!usable_[i]) {
                continue;
            }
            const bool held_out = folds > 0 && rank % folds == skip_fold;
            ++rank;
            if (held_out) {
                continue;
            }
            const Eigen::Vector3d v = corrected_[i] - d;
            const Eigen::Vector3d y = a * v;
            const double n = y.norm();
            if (!(n > 1e-9)) {
                continue;
            }
            const double rho = n - 1.0;
            const Eigen::Vector3d u = y / n;
            Params j;
            j.head<3>() = -(a.transpose() * u);
            j(3) = u(0) * v(0);
            j(4) = u(1) * v(1);
            j(5) = u(2) * v(2);
            j(6) = u(0) * v(1) + u(1) * v(0);
            j(7) = u(0) * v(2) + u(2) * v(0);
            j(8) = u(1) * v(2) + u(2) * v(1);
            const double k = kHuberSigmas * config_.rest_sigma_g;
            const double w = std::abs(rho) <= k ? 1.0 : k / std::abs(rho);
            h.noalias() += (w * inv_var) * (j * j.transpose());
            g.noalias() += (w * inv_var * rho) * j;
        }
        const Params step = h.ldlt().solve(-g);
        if (!step.allFinite()) {
            break;
        }
        p += step;
        if (step.cwiseAbs().maxCoeff() < 1e-12) {
            break;
        }
    }
    return p;
}

bool SelfCalibrator::refit() noexcept {
    const bool was_applied = report_.engaged;
    const SensorCalibration old = calibration();
    screen();
    SelfCalibrationReport r;
    r.engaged = report_.engaged;
    r.fits = report_.fits;

    std::size_t n = 0;
    for (std::size_t i = 0; i < count_; ++i) {
        n += usable_[i] ? 1U : 0U;
    }
    // Spread: the rest directions in a tangent plane at their mean; the narrower principal
    // width (2 sqrt(3) sigma: the full range of a uniform spread).
    if (n >= 2) {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i]) {
                mean += corrected_[i].normalized();
            }
        }
        mean.normalize();
        Eigen::Index axis = 0;
        mean.cwiseAbs().minCoeff(&axis);
        const Eigen::Vector3d t1 = mean.cross(Eigen::Vector3d::Unit(axis)).normalized();
        const Eigen::Vector3d t2 = mean.cross(t1);
        Eigen::Vector2d sum = Eigen::Vector2d::Zero();
        Eigen::Matrix2d sum_sq = Eigen::Matrix2d::Zero();
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i]) {
                const Eigen::Vector3d u = corrected_[i].normalized();
                const Eigen::Vector2d q(std::atan2(u.dot(t1), u.dot(mean)),
                                        std::atan2(u.dot(t2), u.dot(mean)));
                sum += q;
                sum_sq += q * q.transpose();
            }
        }
        const double nd = static_cast<double>(n);
        const Eigen::Matrix2d cov = sum_sq / nd - (sum / nd) * (sum / nd).transpose();
        const double half_trace = 0.5 * cov.trace();
        const double lambda_min =
            half_trace - std::sqrt(std::max(0.0, half_trace * half_trace - cov.determinant()));
        r.spread_deg = 2.0 * std::sqrt(3.0 * std::max(0.0, lambda_min)) * kRadToDeg;
    }
    const Params zero = Params::Zero();
    const auto rms = [&](const auto& residual_of) {
        double sq = 0;
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i]) {
                const double e = residual_of(i);
                sq += e * e;
            }
        }
        return n > 0 ? std::sqrt(sq / static_cast<double>(n)) : 0.0;
    };
    r.before_g = rms([&](std::size_t i) { return residual(zero, i); });

    bool passes = false;
    if (n >= config_.min_rests && r.spread_deg >= config_.min_spread_deg) {
        ++r.fits;
        Params p = fit(0, 0);
        // The fit's own outliers: residuals far beyond the robust spread of the others.
        std::array<double, kMaxRests> abs_res{};
        std::size_t m = 0;
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i]) {
                abs_res[m++] = std::abs(residual(p, i));
            }
        }
        const double scale = std::max(config_.rest_sigma_g,
                                      1.4826 * median_of(std::span<double>(abs_res.data(), m)));
        bool dropped = false;
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i] && std::abs(residual(p, i)) > config_.outlier_mads * scale) {
                usable_[i] = false;
                dropped = true;
                --n;
            }
        }
        if (dropped) {
            r.before_g = rms([&](std::size_t i) { return residual(zero, i); });
            p = fit(0, 0);
        }
        r.after_g = rms([&](std::size_t i) { return residual(p, i); });
        // Held out: each rest predicted by the fit without its fold.
        const std::size_t folds = std::min(kFolds, n);
        std::array<Params, kFolds> fold_fit{};
        for (std::size_t f = 0; f < folds; ++f) {
            fold_fit[f] = fit(f, folds);
        }
        double sq = 0;
        std::size_t rank = 0;
        for (std::size_t i = 0; i < count_; ++i) {
            if (usable_[i]) {
                const double e = residual(fold_fit[rank % folds], i);
                sq += e * e;
                ++rank;
            }
        }
        r.heldout_g = n > 0 ? std::sqrt(sq / static_cast<double>(n)) : 0.0;
        r.confidence =
            r.before_g > 0
                ? std::clamp(
                      1.0 - (r.heldout_g * r.heldout_g) / (r.before_g * r.before_g), 0.0, 1.0)
                : 0.0;
        // Which directions the rests determine: the data's information against the prior's,
        // in prior-whitened coordinates.
        {
            Params prior_sigma;
            prior_sigma << config_.prior_bias_g, config_.prior_bias_g, config_.prior_bias_g,
                config_.prior_scale, config_.prior_scale, config_.prior_scale, config_.prior_cross,
                config_.prior_cross, config_.prior_cross;
            Matrix9d info = Matrix9d::Zero();
            const Eigen::Matrix3d a = gain_of(p);
            for (std::size_t i = 0; i < count_; ++i) {
                if (!usable_[i]) {
                    continue;
                }
                const Eigen::Vector3d v = corrected_[i] - p.head<3>();
                const Eigen::Vector3d u = (a * v).normalized();
                Params j;
                j.head<3>() = -(a.transpose() * u);
                j(3) = u(0) * v(0);
                j(4) = u(1) * v(1);
                j(5) = u(2) * v(2);
                j(6) = u(0) * v(1) + u(1) * v(0);
                j(7) = u(0) * v(2) + u(2) * v(0);
                j(8) = u(1) * v(2) + u(2) * v(1);
                const Params jw = j.cwiseProduct(prior_sigma) / config_.rest_sigma_g;
                info.noalias() += jw * jw.transpose();
            }
            const Eigen::SelfAdjointEigenSolver<Matrix9d> eig(info, Eigen::EigenvaluesOnly);
            for (Eigen::Index k = 0; k < 9; ++k) {
                r.determined += eig.eigenvalues()(k) >= kDeterminedRatio ? 1U : 0U;
            }
        }
        passes = r.before_g >= config_.min_error_g &&
                 r.heldout_g <= (1.0 - config_.min_gain) * r.before_g && p.allFinite();
        const SensorCalibration candidate = compose(p);
        r.state = passes ? SelfCalibrationState::Ready : SelfCalibrationState::Refused;
        if (passes) {
            double change = 0;
            for (std::size_t i = 0; i < count_; ++i) {
                if (usable_[i]) {
                    change = std::max(
                        change,
                        (candidate.apply(rests_[i].mean_g) - refined_.apply(rests_[i].mean_g))
                            .cwiseAbs()
                            .maxCoeff());
                }
            }
            if (!r.engaged || change > kMinChangeG) {
                refined_ = candidate;
                refined_.residual_g = r.after_g;
            }
            r.engaged = true;
        }
        const Eigen::Matrix3d rel = gain_of(p);
        r.bias_change_g = candidate.bias_g - base_.bias_g;
        r.scale_change = rel.diagonal() - Eigen::Vector3d::Ones();
        r.cross_max = std::max({std::abs(p(6)), std::abs(p(7)), std::abs(p(8))});
    }
    if (!passes && r.engaged) {
        // No passing fit now: the applied calibration stays while it still beats the base on
        // the rests by the required share, else the base returns.
        const double kept =
            rms([&](std::size_t i) { return refined_.apply(rests_[i].mean_g).norm() - 1.0; });
        if (!(kept <= (1.0 - config_.min_gain) * r.before_g)) {
            r.engaged = false;
        } else if (r.state == SelfCalibrationState::Collecting) {
            // No fit ran: report the calibration that stays.
            r.after_g = kept;
            r.bias_change_g = refined_.bias_g - base_.bias_g;
            const Eigen::Matrix3d rel = refined_.matrix * base_.matrix.inverse();
            r.scale_change = rel.diagonal() - Eigen::Vector3d::Ones();
            r.cross_max = std::max({std::abs(rel(0, 1)), std::abs(rel(0, 2)), std::abs(rel(1, 2))});
        }
    }
    r.rests = n;
    r.rejected = count_ - n;
    report_ = r;
    if (was_applied != report_.engaged) {
        return true;
    }
    const SensorCalibration& now = calibration();
    return now.bias_g != old.bias_g || now.matrix != old.matrix;
}

// --- the self-calibration file --------------------------------------------------------------

namespace {

using key_value_text::append;
using key_value_text::fail_at;

/// Exactly N finite numbers separated by blanks.
template <std::size_t N>
std::array<double, N> numbers(std::string_view text,
                              const std::string& name,
                              int line,
                              std::string_view key) {
    const std::vector<double> v = key_value_text::numbers(text, N, name, line, key);
    std::array<double, N> out{};
    std::copy(v.begin(), v.end(), out.begin());
    return out;
}

Eigen::Matrix3d matrix_of(const std::array<double, 9>& v) {
    Eigen::Matrix3d m;
    m << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
    return m;
}

void append_matrix(std::string& out, std::string_view key, const Eigen::Matrix3d& m) {
    append(out,
           key,
           {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)});
}

}  // namespace

std::string format_self_calibration(std::span<const SelfCalibrationRecord> records) {
    std::string out =
        "# zstard self-calibration (core/METHODS.md): rest means in raw g, oldest first, and\n"
        "# the calibration refined from them. Written by zstard; the guided calibration file\n"
        "# is never written. Delete this file to start afresh.\n";
    for (const SelfCalibrationRecord& r : records) {
        out += "sensor = " + std::to_string(r.sensor) + "\n";
        append(out, "base_bias", {r.base.bias_g.x(), r.base.bias_g.y(), r.base.bias_g.z()});
        append_matrix(out, "base_matrix", r.base.matrix);
        for (const RestObservation& rest : r.rests) {
            append(
                out, "rest", {rest.mean_g.x(), rest.mean_g.y(), rest.mean_g.z(), rest.rms_dev_g});
            out.pop_back();
            out += " " + std::to_string(rest.samples) + "\n";
        }
        if (r.refined) {
            const SensorCalibration& c = *r.refined;
            append(out, "bias", {c.bias_g.x(), c.bias_g.y(), c.bias_g.z()});
            append_matrix(out, "matrix", c.matrix);
            append(out, "residual", {c.residual_g});
        }
    }
    return out;
}

std::vector<SelfCalibrationRecord> parse_self_calibration_text(std::string_view text,
                                                               const std::string& name) {
    std::vector<SelfCalibrationRecord> records;
    SelfCalibrationRecord* current = nullptr;
    bool have_base_bias = false;
    bool have_base_matrix = false;
    unsigned refined_keys = 0;  // bit 0 bias, 1 matrix, 2 residual
    const auto finish = [&](int line) {
        if (current == nullptr) {
            return;
        }
        if (!have_base_bias || !have_base_matrix) {
            fail_at(name,
                    line,
                    "sensor " + std::to_string(current->sensor) +
                        ": missing 'base_bias' or 'base_matrix'");
        }
        if (refined_keys != 0 && (refined_keys & 3U) != 3U) {
            fail_at(
                name,
                line,
                "sensor " + std::to_string(current->sensor) + ": 'bias' and 'matrix' go together");
        }
    };
    const auto on_entry = [&](int line_no, std::string_view key, std::string_view value) {
        if (key == "sensor") {
            finish(line_no);
            unsigned sensor = 0;
            const auto [ptr, ec] =
                std::from_chars(value.data(), value.data() + value.size(), sensor);
            if (ec != std::errc{} || ptr != value.data() + value.size() || sensor > 15) {
                fail_at(name, line_no, "'sensor' must be 0..15");
            }
            for (const auto& r : records) {
                if (r.sensor == sensor) {
                    fail_at(name, line_no, "sensor " + std::to_string(sensor) + " appears twice");
                }
            }
            records.emplace_back();
            current = &records.back();
            current->sensor = sensor;
            have_base_bias = have_base_matrix = false;
            refined_keys = 0;
            return;
        }
        if (current == nullptr) {
            fail_at(name, line_no, "'" + std::string(key) + "' before any 'sensor ='");
        }
        if (key == "base_bias") {
            const auto v = numbers<3>(value, name, line_no, key);
            current->base.bias_g = Eigen::Vector3d(v[0], v[1], v[2]);
            have_base_bias = true;
        } else if (key == "base_matrix") {
            current->base.matrix = matrix_of(numbers<9>(value, name, line_no, key));
            have_base_matrix = true;
        } else if (key == "rest") {
            const auto v = numbers<5>(value, name, line_no, key);
            if (current->rests.size() >= SelfCalibrator::kMaxRests) {
                fail_at(name,
                        line_no,
                        "more than " + std::to_string(SelfCalibrator::kMaxRests) + " rests");
            }
            if (v[3] < 0 || v[4] < 1 || v[4] > 4.0e9 || v[4] != std::floor(v[4])) {
                fail_at(name, line_no, "'rest': bad deviation or sample count");
            }
            current->rests.push_back(RestObservation{
                Eigen::Vector3d(v[0], v[1], v[2]), v[3], static_cast<std::uint32_t>(v[4])});
        } else if (key == "bias" || key == "matrix" || key == "residual") {
            if (!current->refined) {
                current->refined = SensorCalibration{};
            }
            if (key == "bias") {
                const auto v = numbers<3>(value, name, line_no, key);
                current->refined->bias_g = Eigen::Vector3d(v[0], v[1], v[2]);
                refined_keys |= 1U;
            } else if (key == "matrix") {
                current->refined->matrix = matrix_of(numbers<9>(value, name, line_no, key));
                refined_keys |= 2U;
            } else {
                current->refined->residual_g = numbers<1>(value, name, line_no, key)[0];
                refined_keys |= 4U;
            }
        } else {
            fail_at(name, line_no, "unknown key '" + std::string(key) + "'");
        }
    };
    finish(key_value_text::for_each_entry(text, name, on_entry));
    return records;
}

}  // namespace zstar::core
