#pragma once
// Zero-disparity stereo rectification (Bouguet's method) computed by
// ourselves, reproducing OpenCV 4.6's cv::stereoRectify with
// flags = CALIB_ZERO_DISPARITY, alpha = -1 and newImageSize = imageSize.
// See docs/geometry.md for the steps and where they come from.
#include "suturebox/core/result.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb::geo {

/// Checks that `K` is a pinhole camera matrix OpenCV can use: finite,
/// fx > 0, fy > 0, no skew, bottom row [0 0 1].
Status check_camera_matrix(const Eigen::Matrix3d& K) noexcept;

/// Checks that `R` is finite and a proper rotation within `tolerance`
/// (see rotation_defect).
Status check_rotation(const Eigen::Matrix3d& R, double tolerance = 1e-5) noexcept;

/// Checks everything stereo_rectify_zero_disparity relies on: both camera
/// matrices, distortion counts (0/4/5/8/12/14) and finiteness, R a rotation,
/// T finite and non-zero, a positive image size.
Status check_stereo_calibration(const StereoCalibration& calib) noexcept;

/// True when OpenCV treats the rig as vertical: after the half-rotations,
/// |T_y| >= |T_x|. A vertical rig's rectification aligns columns, not rows.
bool is_vertical_rig(const StereoCalibration& calib) noexcept;

/// R1, R2, P1, P2 and Q as cv::stereoRectify(K1, D1, K2, D2, size, R, T, ...,
/// CALIB_ZERO_DISPARITY, -1, size) returns them (agreement to ~1e-12 relative;
/// OpenCV's own float32 intermediate roundings are reproduced on purpose).
/// Fails with invalid_argument when check_stereo_calibration fails.
Result<StereoRectification> stereo_rectify_zero_disparity(const StereoCalibration& calib) noexcept;

} // namespace sb::geo
