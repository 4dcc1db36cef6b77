#pragma once
// The stereo calibration of a rig, as data (see
// ../shared/spec/recording-format.md, calib.yml). OpenCV-free so the geometry
// library cross-compiles; src/io reads and writes it with cv::FileStorage.
#include <Eigen/Core>
#include <vector>

#include "suturebox/core/units.hpp"

namespace sb {

/// Raw (unrectified) two-camera calibration, OpenCV conventions:
/// x_right = R * x_left + T, T in `units`.
struct StereoCalibration {
    Eigen::Matrix3d K1 = Eigen::Matrix3d::Identity();
    Eigen::Matrix3d K2 = Eigen::Matrix3d::Identity();
    std::vector<double> D1; ///< 0, 4, 5, 8, 12 or 14 coefficients (OpenCV order)
    std::vector<double> D2;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d T = Eigen::Vector3d::Zero();
    int width = 0;  ///< image width in pixels
    int height = 0; ///< image height in pixels
    LengthUnit units = LengthUnit::m;
};

/// Zero-disparity rectification, as cv::stereoRectify(..., CALIB_ZERO_DISPARITY, alpha=-1)
/// returns it: rotations R1, R2 of the two cameras into the common rectified
/// frame, projection matrices P1, P2 (3x4) of the rectified cameras, and the
/// disparity-to-depth matrix Q.
struct StereoRectification {
    Eigen::Matrix3d R1 = Eigen::Matrix3d::Identity();
    Eigen::Matrix3d R2 = Eigen::Matrix3d::Identity();
    Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();
    Eigen::Matrix<double, 3, 4> P2 = Eigen::Matrix<double, 3, 4>::Zero();
    Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
};

} // namespace sb
