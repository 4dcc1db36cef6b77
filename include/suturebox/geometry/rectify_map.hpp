#pragma once
// The pixel mapping behind rectification maps: for each pixel of a
// rectified image, the raw (distorted) pixel it samples. This is what
// cv::initUndistortRectifyMap evaluates; in OpenCV 4.6 that function lives
// in calib3d, which product code may not link, so sb_io builds its maps from
// this instead (same formula, same along-row accumulation).
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/geometry/distortion.hpp"

namespace sb::geo {

class RectifyMapping {
public:
    /// Camera matrix K and distortion D of the raw camera, rectifying rotation
    /// R and rectified projection P (its left 3x3 is used). Fails with
    /// invalid_argument for a bad K or D or a singular P*R.
    static Result<RectifyMapping> create(const Eigen::Matrix3d& K, std::span<const double> D, const Eigen::Matrix3d& R,
                                         const Eigen::Matrix<double, 3, 4>& P) noexcept;

    /// Raw pixel seen at rectified pixel (u, v).
    Eigen::Vector2d raw_pixel(double u, double v) const noexcept;

    /// Raw pixels of rectified row `row`, columns 0 .. out.size()-1. The ray
    /// is accumulated along the row as OpenCV does, so quantized maps agree
    /// with cv::initUndistortRectifyMap's.
    void raw_pixels_of_row(int row, std::span<Eigen::Vector2d> out) const noexcept;

private:
    RectifyMapping() = default;
    Eigen::Vector2d distort_to_pixel(double x, double y) const noexcept;
    Eigen::Matrix3d K_ = Eigen::Matrix3d::Identity();
    Distortion d_;
    Eigen::Matrix3d tilt_ = Eigen::Matrix3d::Identity();
    bool tilted_ = false;
    Eigen::Matrix3d inv_PR_ = Eigen::Matrix3d::Identity(); ///< rectified pixel -> raw normalized ray
};

} // namespace sb::geo
