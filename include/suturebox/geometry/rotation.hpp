#pragma once
// Rotation vector <-> rotation matrix (Rodrigues), with OpenCV's conventions
// and edge cases, because the zero-disparity rectification must reproduce
// cv::stereoRectify to 1e-9 and it goes through these conversions twice.
#include <Eigen/Core>

namespace sb::geo {

/// Rotation matrix of the rotation vector `r` (axis * angle in radians).
/// Angles below DBL_EPSILON give the identity, as cv::Rodrigues does.
Eigen::Matrix3d rotation_matrix(const Eigen::Vector3d& r) noexcept;

/// Rotation vector of `R`, as cv::Rodrigues computes it: `R` is first replaced
/// by its closest rotation (U*V^T of its SVD), rotations whose sin(angle) is
/// below 1e-5 and whose angle is near 0 give exactly zero, and angles near pi
/// take OpenCV's dedicated branch.
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) noexcept;

/// Largest deviation of R^T R from the identity and of det(R) from +1; a
/// measure of how far `R` is from a proper rotation.
double rotation_defect(const Eigen::Matrix3d& R) noexcept;

} // namespace sb::geo
