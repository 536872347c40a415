// Sensor calibration beyond the receiver's K: bias, scale and cross-axis terms from static poses
// (the thesis's six-position method, and a least-squares ellipsoid fit), stored as a text file.
#pragma once

#include <array>
#include <span>
#include <string>
#include <string_view>

#include <Eigen/Core>

namespace zstar::core {

/// corrected = matrix * (raw - bias), raw and corrected in g (raw from the receiver's K).
struct SensorCalibration {
    Eigen::Vector3d bias_g{0, 0, 0};
    Eigen::Matrix3d matrix = Eigen::Matrix3d::Identity();  ///< scale and misalignment
    double residual_g = 0;  ///< RMS of |corrected| - 1 over the poses it was fitted on

    [[nodiscard]] Eigen::Vector3d apply(const Eigen::Vector3d& raw_g) const noexcept {
        return matrix * (raw_g - bias_g);
    }
    [[nodiscard]] bool is_identity() const noexcept;
};

/// Mean readings (in g) of the six thesis poses, each axis pointing up then down.
struct SixPoses {
    Eigen::Vector3d x_up, x_down, y_up, y_down, z_up, z_down;
};

/// Thesis step 1: per axis bias b = (g+ + g-)/2 and scale S = (g+ - g-)/2; cross-axis angles
/// from the off-axis readings while an axis is vertical, theta = asin(f_off / g), folded into the
/// matrix as a first-order misalignment correction. Throws std::invalid_argument if a pose pair
/// does not differ along its axis.
SensorCalibration six_position_calibration(const SixPoses& poses);

/// Least-squares fit of |K (r - b)| = 1 over 6..N static poses (K upper triangular: scale and
/// misalignment, b bias), Gauss-Newton from the identity. Throws std::invalid_argument with
/// fewer than 6 poses or when the poses do not span all three axes.
SensorCalibration ellipsoid_fit(std::span<const Eigen::Vector3d> poses_g);

/// The calibration file's text, one `key = value` per line, `#` comments:
///   bias = bx by bz        (g)
///   matrix = m00 m01 m02 m10 m11 m12 m20 m21 m22
///   residual = r
/// Numbers are written with 17 significant digits, so parse(format(c)) gives c exactly. core
/// does no file I/O: zstard and zstarctl read and write the files (zstar/text_file.hpp).
[[nodiscard]] std::string format_calibration(const SensorCalibration& calibration);
/// Parses that text; throws std::runtime_error "NAME:LINE: what" (`name` is the file's path).
[[nodiscard]] SensorCalibration parse_calibration_text(std::string_view text,
                                                       const std::string& name);

}  // namespace zstar::core
