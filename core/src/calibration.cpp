// Sensor calibration: the thesis's six-position method (docs/algorithm.md 1 step 1), the
// least-squares ellipsoid fit (B.8), and the text that stores the result (the programs open
// the files).
#include "zstar/core/calibration.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Dense>

#include "key_value_text.hpp"

namespace zstar::core {

bool SensorCalibration::is_identity() const noexcept {
    return bias_g == Eigen::Vector3d::Zero() && matrix == Eigen::Matrix3d::Identity();
}

// --- six-position method ------------------------------------------------------------------------

namespace {

/// A pose pair whose readings along the axis differ by less than this (in g, i.e. a scale below
/// 0.1) cannot be an axis up and the same axis down.
constexpr double kMinAxisSpanG = 0.2;

}  // namespace

SensorCalibration six_position_calibration(const SixPoses& poses) {
    const std::array<const Eigen::Vector3d*, 3> up = {&poses.x_up, &poses.y_up, &poses.z_up};
    const std::array<const Eigen::Vector3d*, 3> down = {
        &poses.x_down, &poses.y_down, &poses.z_down};
    constexpr std::array<char, 3> kAxisName = {'x', 'y', 'z'};

    SensorCalibration cal;
    Eigen::Vector3d scale;
    for (Eigen::Index i = 0; i < 3; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        if (!up[ui]->allFinite() || !down[ui]->allFinite()) {
            throw std::invalid_argument(std::string("six_position_calibration: ") + kAxisName[ui] +
                                        " poses are not finite");
        }
        const double g_plus = (*up[ui])(i);
        const double g_minus = (*down[ui])(i);
        if (!(g_plus - g_minus > kMinAxisSpanG)) {
            throw std::invalid_argument(
                std::string("six_position_calibration: the ") + kAxisName[ui] + "-up and " +
                kAxisName[ui] + "-down poses do not differ along " + kAxisName[ui] +
                " (g+ = " + std::to_string(g_plus) + ", g- = " + std::to_string(g_minus) + ")");
        }
        cal.bias_g(i) = 0.5 * (g_plus + g_minus);
        scale(i) = 0.5 * (g_plus - g_minus);
    }
    // Cross-axis: with axis i vertical, the scaled reading of axis j is +-sin(theta_ji), the
    // tilt of axis j towards i. Half the up/down difference cancels what is left of the bias.
    // The sensor reads c = (I + M) a with M_ji = sin(theta_ji); to first order a = (I - M) c.
    Eigen::Matrix3d misalignment = Eigen::Matrix3d::Zero();
    for (Eigen::Index i = 0; i < 3; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        for (Eigen::Index j = 0; j < 3; ++j) {
            if (j == i) {
                continue;
            }
            const double c_up = ((*up[ui])(j)-cal.bias_g(j)) / scale(j);
            const double c_down = ((*down[ui])(j)-cal.bias_g(j)) / scale(j);
            const double s = std::clamp(0.5 * (c_up - c_down), -1.0, 1.0);
            misalignment(j, i) = std::asin(s);  // theta = asin(f_off / g)
        }
    }
    cal.matrix = (Eigen::Matrix3d::Identity() - misalignment) * scale.cwiseInverse().asDiagonal();

    // Residual over the six poses (|corrected| should be 1 g).
    double sum_sq = 0.0;
    for (std::size_t i = 0; i < 3; ++i) {
        sum_sq += std::pow(cal.apply(*up[i]).norm() - 1.0, 2);
        sum_sq += std::pow(cal.apply(*down[i]).norm() - 1.0, 2);
    }
    cal.residual_g = std::sqrt(sum_sq / 6.0);
    return cal;
}

// --- ellipsoid fit -------------------------------------------------------------------------------

namespace {

/// Parameters: bias (3), then the upper triangle of K row by row (6).
using Params = Eigen::Matrix<double, 9, 1>;
constexpr std::array<std::array<int, 2>, 6> kUpper = {
    {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}}};
/// Indices of the diagonal of K in Params (the reduced model fits only those).
constexpr std::array<int, 3> kDiagonalParams = {3, 6, 8};

Eigen::Matrix3d k_of(const Params& p) {
    Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
    for (std::size_t m = 0; m < kUpper.size(); ++m) {
        k(kUpper[m][0], kUpper[m][1]) = p(3 + static_cast<Eigen::Index>(m));
    }
    return k;
}

/// Residuals |K (r - b)| - 1 and their Jacobian over the free parameters.
void residuals(const Params& p,
               std::span<const Eigen::Vector3d> poses,
               const std::vector<int>& free,
               Eigen::VectorXd& e,
               Eigen::MatrixXd& jac) {
    const Eigen::Matrix3d k = k_of(p);
    const Eigen::Vector3d b = p.head<3>();
    const auto n = static_cast<Eigen::Index>(poses.size());
    e.resize(n);
    jac.resize(n, static_cast<Eigen::Index>(free.size()));
    for (Eigen::Index row = 0; row < n; ++row) {
        const Eigen::Vector3d u = poses[static_cast<std::size_t>(row)] - b;
        const Eigen::Vector3d v = k * u;
        const double norm = v.norm();
        e(row) = norm - 1.0;
        const Eigen::Vector3d dv = norm > 0.0 ? Eigen::Vector3d(v / norm) : Eigen::Vector3d::Zero();
        Params full;
        full.head<3>() = -(k.transpose() * dv);  // d|v|/db = -K^T v/|v|
        for (std::size_t m = 0; m < kUpper.size(); ++m) {
            full(3 + static_cast<Eigen::Index>(m)) = dv(kUpper[m][0]) * u(kUpper[m][1]);
        }
        for (std::size_t c = 0; c < free.size(); ++c) {
            jac(row, static_cast<Eigen::Index>(c)) = full(free[c]);
        }
    }
}

}  // namespace

SensorCalibration ellipsoid_fit(std::span<const Eigen::Vector3d> poses_g) {
    if (poses_g.size() < 6U) {
        throw std::invalid_argument("ellipsoid_fit: needs at least 6 poses, got " +
                                    std::to_string(poses_g.size()));
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& r : poses_g) {
        if (!r.allFinite()) {
            throw std::invalid_argument("ellipsoid_fit: a pose is not finite");
        }
        mean += r;
    }
    mean /= static_cast<double>(poses_g.size());
    // The poses must spread in all three directions, or a bias and a scale along the thin
    // direction cannot be told apart.
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& r : poses_g) {
        scatter += (r - mean) * (r - mean).transpose();
    }
    const Eigen::Vector3d spread = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(
                                       scatter / static_cast<double>(poses_g.size()))
                                       .eigenvalues();
    if (!(spread(0) > 1e-4 * spread(2)) || !(spread(2) > 0.0)) {
        throw std::invalid_argument(
            "ellipsoid_fit: the poses do not span all three axes (point each axis up and down)");
    }

    // Free parameters: the full 9 (bias + upper-triangular K) when there are at least 9 poses;
    // with 6 to 8 poses only bias + diagonal scale (6), since 6 equations cannot fix 9 unknowns
    // and the cross-axis terms stay 0.
    std::vector<int> free;
    if (poses_g.size() >= 9U) {
        for (int m = 0; m < 9; ++m) {
            free.push_back(m);
        }
    } else {
        free = {0, 1, 2, kDiagonalParams[0], kDiagonalParams[1], kDiagonalParams[2]};
    }
    const auto n_free = static_cast<Eigen::Index>(free.size());

    // Levenberg-Marquardt (Gauss-Newton with a damping fallback) from K = I, b = 0.
    Params p = Params::Zero();
    for (const int d : kDiagonalParams) {
        p(d) = 1.0;
    }
    Eigen::VectorXd e;
    Eigen::MatrixXd jac;
    residuals(p, poses_g, free, e, jac);
    double cost = e.squaredNorm();
    double lambda = 1e-3;
    constexpr int kMaxIterations = 500;
    for (int it = 0; it < kMaxIterations && cost > 0.0; ++it) {
        const Eigen::MatrixXd jtj = jac.transpose() * jac;
        const Eigen::VectorXd jte = jac.transpose() * e;
        bool improved = false;
        while (lambda < 1e12) {
            Eigen::MatrixXd a = jtj;
            a.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-12);
            const Eigen::VectorXd step = a.ldlt().solve(-jte);
            Params trial = p;
            for (Eigen::Index c = 0; c < n_free; ++c) {
                trial(free[static_cast<std::size_t>(c)]) += step(c);
            }
            Eigen::VectorXd e_trial;
            Eigen::MatrixXd jac_trial;
            residuals(trial, poses_g, free, e_trial, jac_trial);
            const double cost_trial = e_trial.squaredNorm();
            if (std::isfinite(cost_trial) && cost_trial < cost) {
                const double step_size = step.norm();
                p = trial;
                e = std::move(e_trial);
                jac = std::move(jac_trial);
                cost = cost_trial;
                lambda = std::max(lambda / 10.0, 1e-15);
                improved = step_size > 1e-15 * (1.0 + p.norm());
                break;
            }
            lambda *= 10.0;
        }
        if (!improved) {
            break;
        }
    }

    // Rank check at the solution: a flat direction means the poses cannot fix the parameters.
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(jac);
    const Eigen::VectorXd& sv = svd.singularValues();
    if (!p.allFinite() || !(sv(sv.size() - 1) > 1e-7 * sv(0))) {
        throw std::invalid_argument(
            "ellipsoid_fit: the poses do not determine bias, scale and cross-axis terms "
            "(add poses in other orientations)");
    }

    SensorCalibration cal;
    cal.bias_g = p.head<3>();
    cal.matrix = k_of(p);
    // |K u| does not change when a row of K changes sign: keep the diagonal positive.
    for (Eigen::Index i = 0; i < 3; ++i) {
        if (cal.matrix(i, i) < 0.0) {
            cal.matrix.row(i) *= -1.0;
        }
    }
    cal.residual_g = std::sqrt(cost / static_cast<double>(poses_g.size()));
    return cal;
}

// --- file ------------------------------------------------------------------------------------

using key_value_text::fail_at;

std::string format_calibration(const SensorCalibration& calibration) {
    const Eigen::Vector3d& b = calibration.bias_g;
    const Eigen::Matrix3d& m = calibration.matrix;
    std::string out = "# zstard sensor calibration: corrected = matrix * (raw - bias), in g\n";
    key_value_text::append(out, "bias", {b.x(), b.y(), b.z()});
    key_value_text::append(
        out,
        "matrix",
        {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)});
    key_value_text::append(out, "residual", {calibration.residual_g});
    return out;
}

SensorCalibration parse_calibration_text(std::string_view text, const std::string& name) {
    SensorCalibration cal;
    bool have_bias = false;
    bool have_matrix = false;
    bool have_residual = false;
    const auto on_entry = [&](int line_no, std::string_view key, std::string_view value) {
        const auto once = [&](bool& seen) {
            if (seen) {
                fail_at(name, line_no, "duplicate key '" + std::string(key) + "'");
            }
            seen = true;
        };
        if (key == "bias") {
            once(have_bias);
            const std::vector<double> v = key_value_text::numbers(value, 3, name, line_no, key);
            cal.bias_g = Eigen::Vector3d(v[0], v[1], v[2]);
        } else if (key == "matrix") {
            once(have_matrix);
            const std::vector<double> v = key_value_text::numbers(value, 9, name, line_no, key);
            for (Eigen::Index r = 0; r < 3; ++r) {
                for (Eigen::Index c = 0; c < 3; ++c) {
                    cal.matrix(r, c) = v[static_cast<std::size_t>(3 * r + c)];
                }
            }
            if (!(std::abs(cal.matrix.determinant()) > 1e-6)) {
                fail_at(name, line_no, "'matrix' is singular");
            }
        } else if (key == "residual") {
            once(have_residual);
            const std::vector<double> v = key_value_text::numbers(value, 1, name, line_no, key);
            if (v[0] < 0.0) {
                fail_at(name, line_no, "'residual' is negative");
            }
            cal.residual_g = v[0];
        } else {
            fail_at(name, line_no, "unknown key '" + std::string(key) + "'");
        }
    };
    const int lines = key_value_text::for_each_entry(text, name, on_entry);
    if (!have_bias) {
        fail_at(name, lines, "missing 'bias'");
    }
    if (!have_matrix) {
        fail_at(name, lines, "missing 'matrix'");
    }
    return cal;
}

}  // namespace zstar::core
