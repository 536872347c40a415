// The `default` stroke method (docs/algorithm.md B.0-B.10): zero-phase FIR, boundaries refined from
// the acceleration (widen only), gravity directions from the rest next to the refined window,
// slerp across the window by motion progress, linear velocity de-drift, trapezoid integration.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <utility>

#include <Eigen/Core>

#include "zstar/core/attitude.hpp"
#include "zstar/core/error_geometry.hpp"
#include "zstar/core/fir_filter.hpp"
#include "zstar/core/integrator.hpp"
#include "zstar/core/stroke_solver.hpp"
#include "zstar/core/types.hpp"
#include "zstar/core/uncertainty.hpp"

namespace zstar::core {

namespace {

constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
/// Fewest samples that make a mean worth using (a gravity direction, a reference).
constexpr std::size_t kMinMeanSamples = 3;

/// Statistics of a slice [begin, end) of a record.
struct Slice {
    std::size_t begin = 0;
    std::size_t end = 0;
    Eigen::Vector3d mean{0, 0, 0};
    double rms_dev = 0;  ///< RMS of |x - mean|, g
    double max_dev = 0;  ///< max of |x - mean|, g
    [[nodiscard]] bool valid() const noexcept { return end > begin; }
    [[nodiscard]] std::size_t size() const noexcept { return end - begin; }
};

Slice make_slice(std::span<const Eigen::Vector3d> x, std::size_t begin, std::size_t end) noexcept {
    Slice s;
    s.begin = begin;
    s.end = std::max(begin, std::min(end, x.size()));
    if (!s.valid()) {
        return s;
    }
    Eigen::Vector3d sum{0, 0, 0};
    for (std::size_t k = s.begin; k < s.end; ++k) {
        sum += x[k];
    }
    s.mean = sum / static_cast<double>(s.size());
    double sq = 0;
    for (std::size_t k = s.begin; k < s.end; ++k) {
        const double d = (x[k] - s.mean).norm();
        sq += d * d;
        s.max_dev = std::max(s.max_dev, d);
    }
    s.rms_dev = std::sqrt(sq / static_cast<double>(s.size()));
    return s;
}

/// A reference slice of `len` samples starting in [lo, hi] (hi = last allowed begin): the
/// preferred one if it is quiet (max deviation <= quiet_g), otherwise the quietest of those
/// starting at most `max_shift` samples from it. An empty slice when the range holds none.
Slice find_reference(std::span<const Eigen::Vector3d> x,
                     std::ptrdiff_t lo,
                     std::ptrdiff_t hi,
                     std::ptrdiff_t preferred,
                     std::size_t len,
                     double quiet_g,
                     std::ptrdiff_t max_shift) noexcept {
    lo = std::max<std::ptrdiff_t>(lo, 0);
    hi = std::min(hi, static_cast<std::ptrdiff_t>(x.size()) - static_cast<std::ptrdiff_t>(len));
    if (len == 0 || hi < lo) {
        return {};
    }
    preferred = std::clamp(preferred, lo, hi);
    Slice first = make_slice(
        x, static_cast<std::size_t>(preferred), static_cast<std::size_t>(preferred) + len);
    if (first.max_dev <= quiet_g) {
        return first;
    }
    // Not quiet: the hand moved there (a previous stroke's tail, a corrective movement), or it
    // only trembles. Take the quietest slice nearby; on a tie the one nearest the preferred
    // position. Not further: a second or two back the pen rested in another attitude (before the
    // previous stroke, or before the wrist turned), and a reference from there makes the whole
    // search range look like motion, which widens the window by the full search reach.
    max_shift = std::max<std::ptrdiff_t>(max_shift, 0);
    lo = std::max(lo, preferred - max_shift);
    hi = std::min(hi, preferred + max_shift);
    Slice best = first;
    std::ptrdiff_t best_dist = 0;
    for (std::ptrdiff_t b = lo; b <= hi; ++b) {
        const Slice s =
            make_slice(x, static_cast<std::size_t>(b), static_cast<std::size_t>(b) + len);
        const std::ptrdiff_t dist = b > preferred ? b - preferred : preferred - b;
        if (s.max_dev < best.max_dev || (s.max_dev == best.max_dev && dist < best_dist)) {
            best = s;
            best_dist = dist;
        }
    }
    return best;
}

/// Motion threshold against a reference slice: max(threshold_lsb LSB, threshold_sigma sigma).
double motion_threshold(const Slice& ref,
                        const DefaultMethodConfig& config,
                        double lsb_g) noexcept {
    return std::max(config.threshold_lsb * lsb_g, config.threshold_sigma * ref.rms_dev);
}

/// First k in [from, to) that starts a run of `run` samples with |x - ref| > tau (the run may
/// extend to `limit`); kNone if there is none.
std::size_t scan_forward(std::span<const Eigen::Vector3d> x,
                         const Eigen::Vector3d& ref,
                         double tau,
                         std::size_t from,
                         std::size_t to,
                         std::size_t limit,
                         unsigned run) noexcept {
    limit = std::min(limit, x.size());
    unsigned count = 0;
    for (std::size_t k = from; k < limit; ++k) {
        if ((x[k] - ref).norm() > tau) {
            if (count == 0 && k >= to) {
                break;  // a run may end past `to`, but not start there
            }
            if (++count >= run) {
                return k + 1 - run;
            }
        } else {
            count = 0;
            if (k + 1 >= to) {
                break;
            }
        }
    }
    return kNone;
}

/// Scanning backwards from `from` - 1 down to `to`: the last sample of the latest run of `run`
/// samples with |x - ref| > tau; kNone if there is none.
std::size_t scan_backward(std::span<const Eigen::Vector3d> x,
                          const Eigen::Vector3d& ref,
                          double tau,
                          std::size_t from,
                          std::size_t to,
                          unsigned run) noexcept {
    from = std::min(from, x.size());
    unsigned count = 0;
    for (std::size_t k = from; k > to; --k) {
        if ((x[k - 1] - ref).norm() > tau) {
            if (++count >= run) {
                return k - 1 + run - 1;
            }
        } else {
            count = 0;
        }
    }
    return kNone;
}

std::size_t to_samples(double t_s, double dt_s) noexcept {
    if (!(t_s > 0) || !(dt_s > 0)) {
        return 0;
    }
    return static_cast<std::size_t>(std::lround(t_s / dt_s));
}

/// A rest window for a gravity direction, and how good it is.
struct Rest {
    Slice slice;
    bool moved = false;   ///< motion above the threshold inside the window
    bool guarded = true;  ///< the FIR guard could be kept
};

/// The rest window before sample `edge`: [edge - guard - len, edge - guard), clipped at 0, with
/// the part before the last sample moving against the reference trimmed away.
Rest rest_before(std::span<const Eigen::Vector3d> x,
                 std::size_t edge,
                 std::size_t guard,
                 std::size_t len,
                 const Slice& ref,
                 double tau) noexcept {
    Rest r;
    if (edge < guard + kMinMeanSamples) {
        guard = 0;  // too close to the record start: keep samples, lose the guard
        r.guarded = false;
    }
    const std::size_t end = edge > guard ? edge - guard : 0;
    std::size_t begin = end > len ? end - len : 0;
    if (ref.valid()) {
        // Keep the still part next to the stroke: anything earlier that moved is another motion.
        for (std::size_t k = end; k > begin; --k) {
            if ((x[k - 1] - ref.mean).norm() > tau) {
                if (end - k >= kMinMeanSamples) {
                    begin = k;
                } else {
                    r.moved = true;
                }
                break;
            }
        }
    }
    r.slice = make_slice(x, begin, end);
    return r;
}

/// The rest window after sample `edge`: [edge + guard, edge + guard + len), clipped at the end.
Rest rest_after(std::span<const Eigen::Vector3d> x,
                std::size_t edge,
                std::size_t guard,
                std::size_t len,
                const Slice& ref,
                double tau) noexcept {
    Rest r;
    const std::size_t n = x.size();
    if (edge + guard + kMinMeanSamples > n) {
        guard = 0;
        r.guarded = false;
    }
    const std::size_t begin = std::min(edge + guard, n);
    std::size_t end = std::min(begin + len, n);
    if (ref.valid()) {
        for (std::size_t k = begin; k < end; ++k) {
            if ((x[k] - ref.mean).norm() > tau) {
                if (k - begin >= kMinMeanSamples) {
                    end = k;
                } else {
                    r.moved = true;
                }
                break;
            }
        }
    }
    r.slice = make_slice(x, begin, end);
    return r;
}

bool same_design(const FirConfig& a, const FirConfig& b) noexcept {
    return a.order == b.order && a.cutoff_hz == b.cutoff_hz && a.sample_rate_hz == b.sample_rate_hz;
}

/// The centred low-pass of B.2 with the scratch's prepared filter (no allocation), or a filter
/// designed now for a scratch that was not prepared for `config`. Returns the half-length (the
/// guard band); an undesignable configuration copies the input and returns 0 (never throws).
std::size_t filter_centred(const FirConfig& config,
                           SolverScratch& scratch,
                           std::span<const Eigen::Vector3d> in,
                           std::span<Eigen::Vector3d> out) noexcept {
    try {
        if (!scratch.fir || !same_design(scratch.fir->config(), config)) {
            scratch.fir.emplace(config);
        }
    } catch (...) {
        std::copy(in.begin(), in.end(), out.begin());
        return 0;
    }
    scratch.fir->filter_centered(in, out);
    return scratch.fir->delay_samples();
}

/// One integration pass over the window [w0, w1] of the filtered record `f`: rotate with the
/// gravity direction interpolated at u[k] (stored in u_store[k].x()), remove gravity, integrate
/// twice with the velocity de-drift. Positions go to `pos` (window-relative indices).
/// Returns the velocity change v(w1) - v(w0) the de-drift removed.
/// A progress pass holds u on plateaus (before and after the motion, where the path turns
/// back): a sample with the same u as the one before reuses its rotation, the same bits as
/// computing it again (nav_from_gravity(gravity.direction_at(u)) depends on u alone).
Eigen::Vector3d integrate_pass(std::span<const Eigen::Vector3d> f,
                               std::size_t w0,
                               std::size_t w1,
                               const Eigen::Vector3d& g1,
                               const Eigen::Vector3d& g2,
                               double norm1,
                               double norm2,
                               std::span<const Eigen::Vector3d> u_store,
                               const DefaultMethodConfig& config,
                               double dt_s,
                               std::span<Eigen::Vector3d> acc_nav,
                               std::span<Eigen::Vector3d> pos) noexcept {
    const std::size_t m = w1 - w0 + 1;
    const Eigen::Vector3d up{0, 0, 1};
    const SphericalInterpolator gravity(g1, g2);
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    std::uint64_t r_of = 0;  // the bits of the u that `r` was computed for
    for (std::size_t i = 0; i < m; ++i) {
        const double u = u_store[i].x();
        const auto u_bits = std::bit_cast<std::uint64_t>(u);
        if (i == 0 || u_bits != r_of) {
            r = nav_from_gravity(gravity.direction_at(u));
            r_of = u_bits;
        }
        // The rest reads |f_rest| = 1 g only with a perfect calibration. Uncalibrated bias moves
        // it by up to ~0.1 g, and that says nothing about the horizontal axes' scale: by default
        // subtract the interpolated rest magnitude (vertical channel only); the optional trim
        // scales the whole reading instead.
        const double rest_norm = (1.0 - u) * norm1 + u * norm2;
        const Eigen::Vector3d f_nav = r * f[w0 + i];
        acc_nav[i] = config.scale_trim ? Eigen::Vector3d((f_nav / rest_norm - up) * kGravityMps2)
                                       : Eigen::Vector3d((f_nav - rest_norm * up) * kGravityMps2);
    }
    integrate(config.integrator, acc_nav.first(m), pos.first(m), dt_s);
    // Zero-velocity correction: the ramp through v(w0) and v(w1) (B.0-1: the thesis's constant
    // acceleration correction). Starting from v(w0) also removes the integrator's half-sample
    // start value, so the position starts at exactly 0.
    const Eigen::Vector3d v0 = pos[0];
    Eigen::Vector3d dv = pos[m - 1] - v0;  // not const: returned (moved)
    const double denom = m > 1 ? static_cast<double>(m - 1) : 1.0;
    for (std::size_t i = 0; i < m; ++i) {
        pos[i] -= v0 + dv * (static_cast<double>(i) / denom);
    }
    integrate(config.integrator, pos.first(m), pos.first(m), dt_s);
    return dv;
}

/// A rest mean outside this range (in g) is no gravity direction (free fall, a broken record).
constexpr double kMinRestNormG = 0.5;
constexpr double kMaxRestNormG = 2.0;

/// Phase 2 (B.1): the integration window [w0, w1], refined from the acceleration and widened
/// only, with the reference slices and motion thresholds on both sides.
struct Window {
    Slice ref_a;  ///< still reference before the press (may be invalid)
    Slice ref_b;  ///< still reference after the release (may be invalid)
    double tau_a = 0;
    double tau_b = 0;
    std::size_t w0 = 0;
    std::size_t w1 = 0;
    [[nodiscard]] std::size_t size() const noexcept { return w1 - w0 + 1; }
};

Window refine_window(std::span<const Eigen::Vector3d> f,
                     std::size_t press,
                     std::size_t release,
                     std::size_t last_pressed,
                     const DefaultMethodConfig& config,
                     double dt,
                     double lsb) {
    const std::size_t n = f.size();
    Window w;
    // Reference slices, well away from the button edges (the button is +-150 ms off).
    const std::size_t near_n = to_samples(config.ref_slice_near_s, dt);
    const std::size_t len_n =
        std::max(to_samples(config.ref_slice_far_s - config.ref_slice_near_s, dt), kMinMeanSamples);
    const double quiet_g = config.ref_quiet_lsb * lsb;
    const auto shift = static_cast<std::ptrdiff_t>(to_samples(config.ref_search_s, dt));
    const auto ip = static_cast<std::ptrdiff_t>(press);
    const auto ir = static_cast<std::ptrdiff_t>(release);
    const auto inear = static_cast<std::ptrdiff_t>(near_n);
    const auto ilen = static_cast<std::ptrdiff_t>(len_n);
    w.ref_a = find_reference(f, 0, ip - inear - ilen, ip - inear - ilen, len_n, quiet_g, shift);
    if (!w.ref_a.valid()) {
        // Short record before the press: any slice before it, however close.
        w.ref_a = find_reference(f, 0, ip - ilen, ip - ilen, len_n, quiet_g, shift);
    }
    w.ref_b = find_reference(
        f, ir + inear, static_cast<std::ptrdiff_t>(n), ir + inear, len_n, quiet_g, shift);
    if (!w.ref_b.valid()) {
        w.ref_b = find_reference(f, ir, static_cast<std::ptrdiff_t>(n), ir, len_n, quiet_g, shift);
    }
    w.tau_a = motion_threshold(w.ref_a, config, lsb);
    w.tau_b = motion_threshold(w.ref_b, config, lsb);

    // Widen only: the window covers the button window and every detected motion next to it.
    const unsigned run = std::max(config.consecutive, 1U);
    // A minimum-jerk onset grows about linearly in acceleration: from the threshold crossing,
    // trace back to where |f - f_ref| falls below trace_fraction * tau, and extrapolate that line
    // to zero (the crossing is late by the same time again for a fraction of 1/2).
    const double frac = std::clamp(config.trace_fraction, 0.0, 0.95);
    std::size_t onset = press;
    if (w.ref_a.valid()) {
        // Only motion that can belong to this stroke: from `near` before the press on (a
        // reference slice moved further out must not pull in an earlier, unrelated motion).
        const std::size_t from = std::max(w.ref_a.end, press > near_n ? press - near_n : 0);
        const std::size_t k =
            scan_forward(f, w.ref_a.mean, w.tau_a, from, last_pressed + 1, last_pressed + run, run);
        if (k != kNone) {
            std::size_t j = k;
            if (frac > 0) {
                while (j > from && (f[j - 1] - w.ref_a.mean).norm() > frac * w.tau_a) {
                    --j;
                }
            }
            const std::size_t lead =
                frac > 0 ? static_cast<std::size_t>(
                               std::lround(static_cast<double>(k - j) * frac / (1.0 - frac)))
                         : 0;
            onset = std::min(onset, j > lead ? j - lead : 0);
        }
    }
    std::size_t offset = last_pressed;
    if (w.ref_b.valid()) {
        const std::size_t to = std::min(w.ref_b.begin, release + near_n);
        const std::size_t k = scan_backward(f, w.ref_b.mean, w.tau_b, to, press, run);
        if (k != kNone) {
            std::size_t j = k;
            if (frac > 0) {
                while (j + 1 < to && (f[j + 1] - w.ref_b.mean).norm() > frac * w.tau_b) {
                    ++j;
                }
            }
            const std::size_t lag =
                frac > 0 ? static_cast<std::size_t>(
                               std::lround(static_cast<double>(j - k) * frac / (1.0 - frac)))
                         : 0;
            offset = std::max(offset, std::min(j + lag, n - 1));
        }
    }
    const std::size_t margin_n = to_samples(config.margin_s, dt);
    w.w0 = onset > margin_n ? onset - margin_n : 0;
    w.w1 = std::min(offset + margin_n, n - 1);
    return w;
}

/// Phase 3 (B.1-5): the gravity directions from the rests next to the window, minus the FIR
/// guard, and what is wrong with them.
struct Gravity {
    Slice pre;                    ///< the rest before (or what stands in for it)
    Slice post;                   ///< the rest after
    Eigen::Vector3d g1{0, 0, 1};  ///< unit gravity direction before, body frame
    Eigen::Vector3d g2{0, 0, 1};  ///< after
    double norm1 = 1;             ///< |rest mean| before, g
    double norm2 = 1;
    double centre1 = 0;         ///< sample index the mean before stands for (its weights' centroid)
    double centre2 = 0;         ///< ... and after
    std::size_t samples1 = 0;   ///< samples of equal weight the mean before is as good as
    std::size_t samples2 = 0;   ///< ... and after
    bool pre_has_rest = false;  ///< a rest of at least kMinMeanSamples was found before
    bool post_has_rest = false;
    ReasonSet reasons;
};

/// The mean of a rest slice with weights (distance from the slice's far end, in samples)^power,
/// the weights' centroid (a sample index) and their effective count (sum w)^2 / sum w^2, what
/// the error model averages the noise over. `window_after`: the window follows the slice (the
/// rest before), so the weights rise towards its end. Power 0 is the plain mean.
struct WeightedRest {
    Eigen::Vector3d mean{0, 0, 0};
    double centre = 0;
    std::size_t effective_samples = 0;
};

WeightedRest weighted_rest(std::span<const Eigen::Vector3d> f,
                           const Slice& slice,
                           bool window_after,
                           double power) noexcept {
    WeightedRest r;
    if (!slice.valid()) {
        return r;
    }
    if (!(power > 0)) {
        r.mean = slice.mean;
        r.centre = 0.5 * static_cast<double>(slice.begin + slice.end - 1);
        r.effective_samples = slice.size();
        return r;
    }
    Eigen::Vector3d sum{0, 0, 0};
    double weights = 0;
    double squares = 0;
    double moment = 0;
    for (std::size_t k = slice.begin; k < slice.end; ++k) {
        const std::size_t from_far = window_after ? k - slice.begin + 1 : slice.end - k;
        const double w = std::pow(static_cast<double>(from_far), power);
        sum += w * f[k];
        weights += w;
        squares += w * w;
        moment += w * static_cast<double>(k);
    }
    r.mean = sum / weights;
    r.centre = moment / weights;
    r.effective_samples = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::lround(weights * weights / squares)));
    return r;
}

Gravity gravity_from_rests(std::span<const Eigen::Vector3d> f,
                           const Window& w,
                           std::size_t guard,
                           const DefaultMethodConfig& config,
                           double dt) {
    Gravity g;
    const std::size_t rest_n = std::max(to_samples(config.rest_window_s, dt), kMinMeanSamples);
    const std::size_t min_rest_n = std::max(to_samples(config.min_rest_s, dt), kMinMeanSamples);
    Rest pre = rest_before(f, w.w0, guard, rest_n, w.ref_a, w.tau_a);
    Rest post = rest_after(f, w.w1, guard, rest_n, w.ref_b, w.tau_b);
    if (pre.slice.size() < min_rest_n || !pre.guarded) {
        g.reasons |= ConfidenceReason::ShortPreRest;
    }
    if (post.slice.size() < min_rest_n || !post.guarded) {
        g.reasons |= ConfidenceReason::ShortPostRest;
    }
    if (pre.moved || post.moved) {
        g.reasons |= ConfidenceReason::MotionInRest;
    }
    g.pre_has_rest = pre.slice.size() >= kMinMeanSamples;
    g.post_has_rest = post.slice.size() >= kMinMeanSamples;
    // No rest at all on a side: borrow the other side's, or the window's own ends.
    if (!g.pre_has_rest) {
        pre.slice = g.post_has_rest
                        ? post.slice
                        : make_slice(f, w.w0, std::min(w.w0 + kMinMeanSamples, w.w1 + 1));
    }
    if (post.slice.size() < kMinMeanSamples) {
        post.slice = pre.slice;
    }
    g.pre = pre.slice;
    g.post = post.slice;
    // The attitude wanted is the one at the window's ends, and the pen drifts and the wrist turns
    // meanwhile: weighting the samples nearer the window more brings the mean's centre closer to
    // it (0.4 of the rest away instead of 0.5 for power 0.5, at 6 % more noise). A borrowed slice
    // (no rest on that side) keeps the plain mean.
    const double power = std::max(config.rest_weight_power, 0.0);
    const WeightedRest before = weighted_rest(f, pre.slice, true, g.pre_has_rest ? power : 0.0);
    const WeightedRest after = weighted_rest(f, post.slice, false, g.post_has_rest ? power : 0.0);
    g.g1 = before.mean;
    g.g2 = after.mean;
    g.centre1 = before.centre;
    g.centre2 = after.centre;
    g.samples1 = before.effective_samples;
    g.samples2 = after.effective_samples;
    g.norm1 = g.g1.norm();
    g.norm2 = g.g2.norm();
    const auto plausible = [](double norm) {
        return norm > kMinRestNormG && norm < kMaxRestNormG;
    };
    if (!plausible(g.norm1) || !plausible(g.norm2)) {
        g.reasons |= ConfidenceReason::MotionInRest;
        g.g1 = g.g2 = Eigen::Vector3d{0, 0, 1};
        g.norm1 = g.norm2 = 1.0;
    }
    g.g1 /= g.norm1;
    g.g2 /= g.norm2;
    return g;
}

/// Phase 4: samples filled in for lost frames inside the window, and saturation inside the
/// window or its rests.
struct Defects {
    std::size_t interpolated = 0;
    double lost_cubed_s3 = 0;  ///< sum over runs of filled samples of (run length in s)^3
    bool saturated = false;
};

Defects inspect(std::span<const BufferedSample> s, const Window& w, const Gravity& g, double dt) {
    Defects d;
    std::size_t run = 0;
    const auto close_run = [&] {
        const double len = static_cast<double>(run) * dt;
        d.lost_cubed_s3 += len * len * len;
        run = 0;
    };
    for (std::size_t k = w.w0; k <= w.w1; ++k) {
        d.interpolated += s[k].interpolated ? 1U : 0U;
        d.saturated = d.saturated || s[k].saturated;
        if (s[k].interpolated) {
            ++run;
        } else {
            close_run();
        }
    }
    close_run();
    for (std::size_t k = g.pre.begin; k < g.post.end && k < s.size(); ++k) {
        d.saturated = d.saturated || s[k].saturated;
    }
    return d;
}

/// Phase 5 (B.3, B.5-B.7): pass 1 interpolates the tilt linearly in time, further passes by
/// motion progress. `u_store` is working space; each pass writes the navigation-frame
/// acceleration and the positions (window-relative indices) into one of two pairs of buffers,
/// (acc_a, pos_a) or (acc_b, pos_b), and PassInfo says which holds the kept pass.
/// What the passes tell the error model.
struct PassInfo {
    Eigen::Vector3d time_interp_end{0, 0, 0};  ///< endpoint of pass 1 (tilt linear in time)
    Eigen::Vector3d drift_dv{0, 0, 0};         ///< velocity change removed by the kept pass
    std::span<Eigen::Vector3d> acc_nav;        ///< the kept pass's acceleration, m samples
    std::span<Eigen::Vector3d> pos;            ///< the kept pass's positions, m samples
};

PassInfo integrate_window(std::span<const Eigen::Vector3d> f,
                          const Window& w,
                          const Gravity& g,
                          const DefaultMethodConfig& config,
                          double dt,
                          std::span<Eigen::Vector3d> u_store,
                          std::span<Eigen::Vector3d> acc_a,
                          std::span<Eigen::Vector3d> pos_a,
                          std::span<Eigen::Vector3d> acc_b,
                          std::span<Eigen::Vector3d> pos_b) {
    const std::size_t m = w.size();
    PassInfo info;
    const auto pass = [&](std::span<Eigen::Vector3d> acc_nav, std::span<Eigen::Vector3d> pos) {
        return integrate_pass(
            f, w.w0, w.w1, g.g1, g.g2, g.norm1, g.norm2, u_store, config, dt, acc_nav, pos);
    };
    for (std::size_t i = 0; i < m; ++i) {
        u_store[i].x() = m > 1 ? static_cast<double>(i) / static_cast<double>(m - 1) : 0.0;
    }
    // (acc_nav, pos): the kept pass; (acc_next, pos_next): where the next one is tried.
    std::span<Eigen::Vector3d> acc_nav = acc_a.first(m);
    std::span<Eigen::Vector3d> pos = pos_a.first(m);
    std::span<Eigen::Vector3d> acc_next = acc_b.first(m);
    std::span<Eigen::Vector3d> pos_next = pos_b.first(m);
    info.drift_dv = pass(acc_nav, pos);
    info.time_interp_end = pos[m - 1];
    // Each progress pass is a fixed-point step u <- progress(p(u)). It converges fast when the
    // path is mostly real motion; when gravity leak dominates (a weak stroke with rotation) it
    // can run away. A pass after the first progress pass is kept only if it moved the endpoint
    // less than `pass_contraction` times the move of the pass before; otherwise the previous
    // pass stays (it is still in its buffers) and the iteration stops.
    const unsigned passes = config.progress_interpolation ? std::max(config.passes, 1U) : 1U;
    Eigen::Vector3d end_prev = pos[m - 1];
    double last_move = std::numeric_limits<double>::infinity();
    for (unsigned k = 1; k < passes; ++k) {
        const Eigen::Vector2d chord = pos[m - 1].head<2>();
        const double c2 = chord.squaredNorm();
        if (!(std::sqrt(c2) >= config.progress_min_chord_m)) {
            break;  // too short a chord for a progress direction: keep the last u
        }
        double run_max = 0;
        for (std::size_t i = 0; i < m; ++i) {
            u_store[i].y() = u_store[i].x();  // the kept pass's profile, should this one fail
            const double p = std::clamp(pos[i].head<2>().dot(chord) / c2, 0.0, 1.0);
            run_max = std::max(run_max, p);
            u_store[i].x() = run_max;
        }
        u_store[m - 1].x() = 1.0;
        const Eigen::Vector3d dv = pass(acc_next, pos_next);
        const double move = (pos_next[m - 1] - end_prev).norm();
        if (k >= 2 && !(move <= config.pass_contraction * last_move)) {
            for (std::size_t i = 0; i < m; ++i) {
                u_store[i].x() = u_store[i].y();
            }
            break;
        }
        std::swap(acc_nav, acc_next);
        std::swap(pos, pos_next);
        info.drift_dv = dv;
        last_move = move;
        end_prev = pos[m - 1];
    }
    // Tilt timing: with the profile u off by e(t) = u_true - u, the rest-to-rest gravity change
    // leaks h e(t) into the navigation-frame acceleration, h = g R (g2 - g1) (horizontal), and so
    // h * integral(e dt) into the velocity change that the de-drift removes. The motion itself
    // adds nothing to it (it starts and ends at rest), so its part along h measures
    // integral(e dt); shifting the profile earlier by s seconds adds s to integral(u dt). The
    // shifted pass is kept if it leaves less velocity to remove.
    const double tilt = std::acos(std::clamp(g.g1.dot(g.g2), -1.0, 1.0));
    if (config.timing_max_shift > 0 && config.timing_steps > 0 && m > 2 &&
        tilt >= config.timing_min_tilt_deg * std::numbers::pi / 180.0) {
        const Eigen::Vector3d mid = SphericalInterpolator(g.g1, g.g2).at(0.5);
        const Eigen::Vector2d h = (nav_from_gravity(mid) * (g.g2 - g.g1)).head<2>() * kGravityMps2;
        // Only a residual mostly along h is a timing error: what is across it (noise, a cut
        // boundary, a filled gap) is as large along it, and says the rest is no leak either.
        const Eigen::Vector2d dv_h = info.drift_dv.head<2>();
        const double along = dv_h.dot(h) / h.norm();
        const double across = std::sqrt(std::max(0.0, dv_h.squaredNorm() - along * along));
        if (across <= config.timing_max_across * std::abs(along)) {
            const double window_s = static_cast<double>(m - 1) * dt;
            for (std::size_t i = 0; i < m; ++i) {
                u_store[i].y() = u_store[i].x();  // the profile before: shifted as a whole below
            }
            // A step or two of Newton on the residual: the leak is only linear in the shift while
            // the tilt is small and the profile near the true one. A shift beyond timing_max_shift
            // of the window is no timing error (a filled gap, a cut boundary): the pass before
            // stands.
            // u <- the profile before, shifted earlier by shift_s (held at 0 and 1 outside).
            const auto shift_profile = [&](double shift_s) {
                const double shift = shift_s / dt;  // in samples
                for (std::size_t i = 0; i < m; ++i) {
                    const double at = static_cast<double>(i) + shift;
                    double u = 0;
                    if (at >= static_cast<double>(m - 1)) {
                        u = 1.0;
                    } else if (at > 0) {
                        const auto k = static_cast<std::size_t>(at);
                        const double frac = at - static_cast<double>(k);
                        u = (1 - frac) * u_store[k].y() + frac * u_store[k + 1].y();
                    }
                    u_store[i].x() = u;
                }
                u_store[m - 1].x() = 1.0;
            };
            double total_shift_s = 0;
            double kept_shift_s = 0;
            for (unsigned step = 0; step < config.timing_steps; ++step) {
                const double step_s = info.drift_dv.head<2>().dot(h) / h.squaredNorm();
                total_shift_s += step_s;
                // (less than half a sample changes nothing worth a pass)
                if (!(std::abs(step_s) >= 0.5 * dt) ||
                    !(std::abs(total_shift_s) <= config.timing_max_shift * window_s)) {
                    break;
                }
                shift_profile(total_shift_s);
                const Eigen::Vector3d dv = pass(acc_next, pos_next);
                if (!(dv.head<2>().norm() < info.drift_dv.head<2>().norm())) {
                    shift_profile(kept_shift_s);  // u_store holds the kept pass's profile
                    break;
                }
                kept_shift_s = total_shift_s;
                std::swap(acc_nav, acc_next);
                std::swap(pos, pos_next);
                info.drift_dv = dv;
            }
        }
    }
    info.acc_nav = acc_nav;
    info.pos = pos;
    return info;
}

/// Phase 6: what the error model needs, measured on this stroke (uncertainty.hpp). `raw` is the
/// unfiltered record (for the rest noise), `f` the filtered one.
ErrorInputs error_inputs_of(const StrokeResult& result,
                            std::span<const Eigen::Vector3d> raw,
                            const Window& w,
                            const Gravity& g,
                            const Defects& d,
                            double dt,
                            double lsb) {
    ErrorInputs in;
    const double lsb_mps2 = lsb * kGravityMps2;
    in.dt_s = dt;
    in.window_s = static_cast<double>(w.size() - 1) * dt;
    in.lsb_mps2 = lsb_mps2;
    // Per-axis noise of the raw readings over both rests (what the samples scatter by).
    const Slice pre = make_slice(raw, g.pre.begin, g.pre.end);
    const Slice post = make_slice(raw, g.post.begin, g.post.end);
    const double var3 = (pre.rms_dev * pre.rms_dev + post.rms_dev * post.rms_dev) / 2.0;
    in.rest_noise_mps2 = std::sqrt(var3 / 3.0) * kGravityMps2;
    in.pre_rest_samples = g.pre_has_rest ? g.samples1 : 0;
    in.post_rest_samples = g.post_has_rest ? g.samples2 : 0;
    in.tilt_change_rad = std::acos(std::clamp(g.g1.dot(g.g2), -1.0, 1.0));
    in.rest_norm_error = (std::abs(g.norm1 - 1.0) + std::abs(g.norm2 - 1.0)) / 2.0;
    in.threshold_mps2 = std::max(w.tau_a, w.tau_b) * kGravityMps2;
    in.peak_accel_mps2 = result.peak_accel_lsb * lsb_mps2;
    in.lost_samples = d.interpolated;
    in.lost_cubed_s3 = d.lost_cubed_s3;
    in.distance_m = result.distance_m;
    in.motion_in_rest = result.reasons.has(ConfidenceReason::MotionInRest);
    in.short_rest =
        result.reasons.has_any(ConfidenceReason::ShortPreRest | ConfidenceReason::ShortPostRest);
    in.saturated = d.saturated;
    in.time_limit = result.reasons.has(ConfidenceReason::TimeLimit);
    in.too_short = result.reasons.has(ConfidenceReason::TooShort);
    return in;
}

/// The error model's `posture` input (uncertainty.hpp) for the kept profile: the rests' means
/// stand at their slices' centres.
double posture_of(std::span<const Eigen::Vector3d> u_store,
                  const Window& w,
                  const Gravity& g,
                  double dt) {
    if (!g.pre.valid() || !g.post.valid()) {
        return 0.0;
    }
    const double lead_s = std::max(0.0, static_cast<double>(w.w0) - g.centre1) * dt;
    const double span_s = std::max(g.centre2 - g.centre1, static_cast<double>(w.size() - 1)) * dt;
    return posture_sensitivity(
        w.size(), dt, lead_s, span_s, [&](std::size_t i) { return u_store[i].x(); });
}

/// The parts of the error inputs that come from the integration (navigation-frame acceleration
/// and the passes).
void add_integration_inputs(ErrorInputs& in,
                            std::span<const Eigen::Vector3d> acc_nav,
                            const PassInfo& info,
                            const Eigen::Vector3d& disp) {
    const std::size_t m = acc_nav.size();
    double variation = 0;
    for (std::size_t i = 1; i < m; ++i) {
        variation += (acc_nav[i].head<2>() - acc_nav[i - 1].head<2>()).norm();
    }
    in.mean_jerk_mps3 = in.window_s > 0 ? variation / in.window_s : 0.0;
    const std::size_t k = std::min<std::size_t>(3, m);
    double edge = 0;
    for (std::size_t i = 0; i < k; ++i) {
        edge += acc_nav[i].head<2>().norm() + acc_nav[m - 1 - i].head<2>().norm();
    }
    in.edge_accel_mps2 = k > 0 ? edge / static_cast<double>(2 * k) : 0.0;
    in.drift_velocity_mps = info.drift_dv.head<2>().norm();
    in.interp_change_m = (info.time_interp_end.head<2>() - disp.head<2>()).norm();
}

StrokeResult measure(const StrokeInput& input,
                     const DefaultMethodConfig& config,
                     SolverScratch& scratch) {
    StrokeResult result;
    result.sensor = input.sensor;
    result.stroke = input.stroke;
    const std::span<const BufferedSample> s = input.samples;
    const std::size_t n = s.size();
    const double dt = input.dt_s > 0 && std::isfinite(input.dt_s) ? input.dt_s : 1.0 / 120.0;
    const double lsb = input.lsb_g > 0 && std::isfinite(input.lsb_g) ? input.lsb_g : 1.0 / 63.0;
    if (input.by_time_limit) {
        result.reasons |= ConfidenceReason::TimeLimit;
    }
    if (n == 0) {
        result.reasons |= ConfidenceReason::TooShort | ConfidenceReason::ShortPreRest |
                          ConfidenceReason::ShortPostRest;
        result.uncertainty_m = kNoMeasurementUncertaintyM;
        return result;
    }

    // Phase 1: the button window [press, last_pressed], inclusive, inside the record; the raw
    // record (non-finite readings replaced, so nothing downstream can turn NaN), zero-phase
    // filtered (B.2).
    const std::size_t press = std::min(input.press, n - 1);
    const std::size_t release = std::clamp(input.release, press, n);
    const std::size_t last_pressed = release > press ? release - 1 : press;
    result.press_t = s[press].t_s;
    result.release_t = s[std::min(release, n - 1)].t_s;
    if (release <= press + 1) {
        result.reasons |= ConfidenceReason::TooShort;
    }
    scratch.a.resize(n);
    scratch.b.resize(n);
    scratch.c.resize(n);
    scratch.d.resize(n);
    scratch.e.resize(n);
    scratch.f.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
        scratch.a[k] = s[k].accel_g.allFinite() ? s[k].accel_g : Eigen::Vector3d{0, 0, 1};
    }
    const std::size_t guard = filter_centred(config.fir, scratch, scratch.a, scratch.b);
    const std::span<const Eigen::Vector3d> f = scratch.b;

    const Window w = refine_window(f, press, release, last_pressed, config, dt, lsb);
    const std::size_t m = w.size();
    result.t_start = s[w.w0].t_s;
    result.t_end = s[w.w1].t_s;

    const Gravity g = gravity_from_rests(f, w, guard, config, dt);
    result.reasons |= g.reasons;

    const Defects d = inspect(s, w, g, dt);
    if (d.interpolated > 0) {
        result.reasons |= ConfidenceReason::LostFrames;
    }
    if (d.saturated) {
        result.reasons |= ConfidenceReason::Saturation;
    }

    // The raw record is not needed any more: its storage holds the progress parameter.
    ErrorInputs err = error_inputs_of(result, scratch.a, w, g, d, dt, lsb);
    const std::span<Eigen::Vector3d> u_store{scratch.a.data(), m};
    const PassInfo info =
        integrate_window(f, w, g, config, dt, u_store, scratch.c, scratch.d, scratch.e, scratch.f);
    const std::span<const Eigen::Vector3d> acc_nav = info.acc_nav;
    const std::span<const Eigen::Vector3d> pos = info.pos;
    err.posture_m_per_radps = posture_of(u_store, w, g, dt);

    const Eigen::Vector3d& disp = pos[m - 1];
    if (disp.allFinite()) {
        result.displacement_m = disp;
        result.distance_m = disp.head<2>().norm();
    }
    double peak = 0;
    for (std::size_t i = 0; i < m; ++i) {
        peak = std::max(peak, acc_nav[i].head<2>().norm());
    }
    result.peak_accel_lsb = std::isfinite(peak) ? peak / (kGravityMps2 * lsb) : 0.0;
    if (result.peak_accel_lsb < config.low_signal_lsb) {
        result.reasons |= ConfidenceReason::LowSignal;
    }
    err.distance_m = result.distance_m;
    err.peak_accel_mps2 = result.peak_accel_lsb * lsb * kGravityMps2;
    add_integration_inputs(err, acc_nav.first(m), info, result.displacement_m);
    result.error_inputs = err;
    result.uncertainty_m = error_terms(err, config.error_model).total();
    result.confidence = confidence_from_uncertainty(result.uncertainty_m);
    if (!disp.allFinite()) {
        // The integration blew up: distance 0 is no measurement (the thesis method does the same).
        result.uncertainty_m = kNoMeasurementUncertaintyM;
        result.confidence = 0.0;
    }

    if (input.want_path) {
        result.path.resize(m);
        for (std::size_t i = 0; i < m; ++i) {
            result.path[i].t_s = s[w.w0 + i].t_s;
            result.path[i].position_m = pos[i].allFinite() ? pos[i] : Eigen::Vector3d{0, 0, 0};
        }
    }
    return result;
}

}  // namespace

StrokeResult solve_default(const StrokeInput& input,
                           const DefaultMethodConfig& config,
                           SolverScratch& scratch) {
    return with_covariance(measure(input, config, scratch), config.error_model.cross_track);
}

}  // namespace zstar::core
