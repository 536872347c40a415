// Attitude from gravity at rest: tilt angles (up-positive body frame: the axis pointing up reads
// +1 g), rotations to the navigation frame (x, y horizontal, z up, yaw 0), interpolation of the
// gravity direction on the sphere.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace zstar::core {

struct Tilt {
    double roll_rad = 0;   ///< phi = atan2(f_y, f_z)
    double pitch_rad = 0;  ///< theta = atan2(-f_x, sqrt(f_y^2 + f_z^2))
};

/// Roll and pitch from a specific-force vector at rest (any scale).
Tilt tilt_from_gravity(const Eigen::Vector3d& f) noexcept;

/// Body-to-navigation rotation with yaw 0: R = Ry(pitch) Rx(roll). At rest R f = |f| z.
Eigen::Matrix3d nav_from_body(const Tilt& tilt) noexcept;

/// The same rotation as nav_from_body(tilt_from_gravity(up)), built from the direction itself
/// without trigonometry (the per-sample path of the default method). `up` need not be unit.
Eigen::Matrix3d nav_from_gravity(const Eigen::Vector3d& up) noexcept;

/// Unit "up" direction interpolated on the sphere between g1 and g2 (slerp), u in [0, 1].
/// Falls back to normalised linear interpolation when the two are (nearly) parallel.
Eigen::Vector3d slerp_direction(const Eigen::Vector3d& g1,
                                const Eigen::Vector3d& g2,
                                double u) noexcept;

/// slerp_direction with the angle between the two directions worked out once: the per-sample
/// form for a whole stroke. at(u) == slerp_direction(g1, g2, u) up to rounding.
class SphericalInterpolator {
public:
    SphericalInterpolator(const Eigen::Vector3d& g1, const Eigen::Vector3d& g2) noexcept;
    [[nodiscard]] Eigen::Vector3d at(double u) const noexcept;
    /// The same direction, not normalised (never zero), for nav_from_gravity, which normalises
    /// anyway: the per-sample path saves a square root and three divisions.
    [[nodiscard]] Eigen::Vector3d direction_at(double u) const noexcept;

private:
    enum class Mode { Fixed, Slerp, Linear, Antiparallel };
    Mode mode_ = Mode::Fixed;
    Eigen::Vector3d a_{0, 0, 1};
    Eigen::Vector3d b_{0, 0, 1};
    Eigen::Vector3d perpendicular_{1, 0, 0};
    double omega_ = 0;
    double sin_omega_ = 1;
};

}  // namespace zstar::core
