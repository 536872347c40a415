// Attitude from gravity: up-positive tilt angles, the yaw-0 body-to-navigation rotation and the
// interpolation of the "up" direction on the sphere (docs/algorithm.md B.0-6, B.5).
#include "zstar/core/attitude.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace zstar::core {

namespace {

/// Below this |sin(angle)| two directions count as parallel or antiparallel.
constexpr double kParallelSin = 1e-9;

/// A unit vector perpendicular to the unit vector `u` (any one; used for antiparallel inputs).
Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& u) noexcept {
    // Cross with the basis axis least aligned with u: the product is never close to zero.
    Eigen::Index axis = 0;
    u.cwiseAbs().minCoeff(&axis);
    const Eigen::Vector3d p = u.cross(Eigen::Vector3d::Unit(axis));
    return p.normalized();
}

/// sin(x): for |x| <= 0.5 (the tilt between two rests is a few degrees) by its Taylor series to
/// x^13, whose remainder (< x^15 / 15!) is under 2.5e-17 of x there, about 3 times cheaper than
/// std::sin; beyond, std::sin. The stroke solver evaluates it twice per sample and pass.
double small_sin(double x) noexcept {
    if (!(std::abs(x) <= 0.5)) {
        return std::sin(x);
    }
    const double x2 = x * x;
    constexpr double kC3 = -1.0 / 6.0;
    constexpr double kC5 = 1.0 / 120.0;
    constexpr double kC7 = -1.0 / 5040.0;
    constexpr double kC9 = 1.0 / 362880.0;
    constexpr double kC11 = -1.0 / 39916800.0;
    constexpr double kC13 = 1.0 / 6227020800.0;
    return x * (1.0 + x2 * (kC3 + x2 * (kC5 + x2 * (kC7 + x2 * (kC9 + x2 * (kC11 + x2 * kC13))))));
}

}  // namespace

Tilt tilt_from_gravity(const Eigen::Vector3d& f) noexcept {
    // f = |f| [-sin(theta), sin(phi) cos(theta), cos(phi) cos(theta)] at rest (f_B = R^T g z).
    Tilt tilt;
    tilt.roll_rad = std::atan2(f.y(), f.z());
    tilt.pitch_rad = std::atan2(-f.x(), std::hypot(f.y(), f.z()));
    return tilt;
}

Eigen::Matrix3d nav_from_body(const Tilt& tilt) noexcept {
    const double cr = std::cos(tilt.roll_rad);
    const double sr = std::sin(tilt.roll_rad);
    const double cp = std::cos(tilt.pitch_rad);
    const double sp = std::sin(tilt.pitch_rad);
    // Ry(pitch) * Rx(roll), written out.
    Eigen::Matrix3d r;
    r << cp, sp * sr, sp * cr,  //
        0.0, cr, -sr,           //
        -sp, cp * sr, cp * cr;
    return r;
}

SphericalInterpolator::SphericalInterpolator(const Eigen::Vector3d& g1,
                                             const Eigen::Vector3d& g2) noexcept {
    const double n1 = g1.norm();
    const double n2 = g2.norm();
    const bool ok1 = std::isfinite(n1) && n1 > 0.0;
    const bool ok2 = std::isfinite(n2) && n2 > 0.0;
    if (!ok1 && !ok2) {
        return;  // Fixed at +z
    }
    if (!ok1 || !ok2) {
        a_ = ok1 ? Eigen::Vector3d(g1 / n1) : Eigen::Vector3d(g2 / n2);
        return;  // Fixed at the one valid direction
    }
    a_ = g1 / n1;
    b_ = g2 / n2;
    const double cos_omega = a_.dot(b_);
    sin_omega_ = a_.cross(b_).norm();
    if (sin_omega_ > kParallelSin) {
        // atan2 keeps the angle accurate near 0 and pi, where acos loses digits.
        omega_ = std::atan2(sin_omega_, cos_omega);
        mode_ = Mode::Slerp;
    } else if (cos_omega > 0.0) {
        mode_ = Mode::Linear;  // parallel: both are the same direction anyway
    } else {
        // Antiparallel: every great circle joins them; turn about an arbitrary perpendicular axis.
        perpendicular_ = any_perpendicular(a_);
        mode_ = Mode::Antiparallel;
    }
}

Eigen::Vector3d SphericalInterpolator::at(double u) const noexcept {
    switch (mode_) {
        case Mode::Fixed:
            return a_;
        case Mode::Slerp:
            return direction_at(u).normalized();
        case Mode::Linear: {
            const Eigen::Vector3d v = (1.0 - u) * a_ + u * b_;
            const double nv = v.norm();
            return nv > 0.0 ? Eigen::Vector3d(v / nv) : a_;
        }
        case Mode::Antiparallel: {
            const double angle = std::clamp(u, 0.0, 1.0) * std::numbers::pi;
            const Eigen::Vector3d v = std::cos(angle) * a_ + std::sin(angle) * perpendicular_;
            return v.normalized();
        }
    }
    return a_;
}

Eigen::Vector3d SphericalInterpolator::direction_at(double u) const noexcept {
    if (mode_ == Mode::Slerp) {
        // The slerp without its common factor 1 / sin(omega); sin((1 - u) omega) and
        // sin(u omega) are never both 0 for 0 < omega < pi.
        return small_sin((1.0 - u) * omega_) * a_ + small_sin(u * omega_) * b_;
    }
    return at(u);
}

Eigen::Vector3d slerp_direction(const Eigen::Vector3d& g1,
                                const Eigen::Vector3d& g2,
                                double u) noexcept {
    return SphericalInterpolator(g1, g2).at(u);
}

Eigen::Matrix3d nav_from_gravity(const Eigen::Vector3d& up) noexcept {
    // R = Ry(theta) Rx(phi) with phi = atan2(u_y, u_z), theta = atan2(-u_x, hypot(u_y, u_z)) for
    // the unit u = up / |up|: cos/sin of both angles are ratios of the components, so no
    // trigonometric call is needed. Those of phi do not depend on |up| at all; the stroke solver
    // calls this once per sample and pass, so two square roots and two divisions, not more.
    const double yz2 = up.y() * up.y() + up.z() * up.z();
    const double norm = std::sqrt(yz2 + up.x() * up.x());
    if (!(norm > 0) || !std::isfinite(norm)) {
        return Eigen::Matrix3d::Identity();
    }
    const double inv_norm = 1.0 / norm;
    const double yz = std::sqrt(yz2);
    // Pen exactly upright along x: roll is undefined; atan2(0, 0) = 0 gives cos 1, sin 0.
    const double inv_yz = yz > 0 ? 1.0 / yz : 0.0;
    const double cphi = yz > 0 ? up.z() * inv_yz : 1.0;
    const double sphi = up.y() * inv_yz;
    const double ctheta = yz * inv_norm;
    const double stheta = -up.x() * inv_norm;
    Eigen::Matrix3d r;
    r << ctheta, stheta * sphi, stheta * cphi,  //
        0.0, cphi, -sphi,                       //
        -stheta, ctheta * sphi, ctheta * cphi;
    return r;
}

}  // namespace zstar::core
