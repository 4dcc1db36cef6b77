#pragma once
// OpenCV's lens distortion model (radial k1..k6, tangential p1 p2, thin
// prism s1..s4, tilted sensor tau_x tau_y), in OpenCV's coefficient order,
// and the inverse OpenCV uses (a fixed number of fixed-point iterations, as
// cv::undistortPoints does), so geometry derived from it matches OpenCV.
#include <array>
#include <cstddef>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb::geo {

/// Distortion coefficients in OpenCV order:
/// k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y. Missing ones are zero.
struct Distortion {
    std::array<double, 14> k{};
};

/// True for the coefficient counts OpenCV accepts: 0, 4, 5, 8, 12 or 14.
constexpr bool valid_distortion_count(std::size_t n) noexcept {
    return n == 0 || n == 4 || n == 5 || n == 8 || n == 12 || n == 14;
}

/// Builds a Distortion from 0, 4, 5, 8, 12 or 14 coefficients; any other
/// count, or a non-finite coefficient, is invalid_argument.
Result<Distortion> make_distortion(std::span<const double> coeffs) noexcept;

/// OpenCV's tilted-sensor matrix (computeTiltProjectionMatrix):
/// ProjZ * RotY(tau_y) * RotX(tau_x), mapping distorted normalized
/// coordinates onto the tilted sensor plane.
Eigen::Matrix3d tilt_matrix(double tau_x, double tau_y) noexcept;

/// True when the tilted-sensor coefficients (tau_x, tau_y) are not both zero.
bool has_tilt(const Distortion& d) noexcept;

/// Applies the distortion to a normalized image point (x/z, y/z), as
/// cv::projectPoints does; returns the distorted normalized point.
Eigen::Vector2d distort_normalized(const Distortion& d, const Eigen::Vector2d& xy) noexcept;

/// Undistorts pixel `uv` of a camera with matrix `K` (fx, fy, cx, cy; skew is
/// ignored as OpenCV ignores it) to a normalized point, exactly as
/// cv::undistortPoints(..., R = none, P = none) does: `iterations` rounds of
/// the fixed-point iteration (OpenCV's default criteria is 5 rounds, no
/// tolerance). Use more iterations where accuracy matters more than OpenCV
/// compatibility.
Eigen::Vector2d undistort_to_normalized(const Eigen::Matrix3d& K, const Distortion& d,
                                        const Eigen::Vector2d& uv, int iterations = 5) noexcept;

} // namespace sb::geo
