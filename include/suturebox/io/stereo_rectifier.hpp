#pragma once
// StereoRectifier: turns raw camera images into rectified ones (rows align)
// with maps built once at start-up in OpenCV's fixed-point format (CV_16SC2
// source pixel + CV_16UC1 1/32-pixel index), computed by
// geo::RectifyMapping: cv::initUndistortRectifyMap would do the same, but in
// OpenCV 4.6 it lives in calib3d, which product code does not link. The
// per-frame remap is our own bilinear loop over those maps, bit-identical to
// cv::remap(INTER_LINEAR, BORDER_CONSTANT 0) but single-threaded and
// allocation-free (cv::remap allocates work buffers on every call).
#include <array>

#include <opencv2/core.hpp>

#include "suturebox/core/result.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb {

class StereoRectifier {
public:
    /// Builds the maps of both cameras (allocates). Fails with
    /// invalid_argument for an invalid calibration.
    static Result<StereoRectifier> create(const StereoCalibration& calib, const StereoRectification& rect);

    /// Raw and rectified image size (rectification keeps the size).
    cv::Size image_size() const noexcept { return size_; }

    /// Rectifies `raw` of camera 0 (left) or 1 (right) into `rectified`,
    /// which must be preallocated with the image size and raw's type
    /// (8-bit, 1 to 4 channels) and must not share raw's pixels. Nothing is
    /// allocated; a mismatch is invalid_argument and leaves `rectified` as is.
    Status rectify(int camera, const cv::Mat& raw, cv::Mat& rectified) const noexcept;

    /// The maps of camera 0 or 1 (for inspection and tests): CV_16SC2
    /// integer source pixels and CV_16UC1 (ty << 5) | tx sub-pixel indices.
    const cv::Mat& map_xy(int camera) const noexcept { return xy_[camera == 0 ? 0 : 1]; }
    const cv::Mat& map_frac(int camera) const noexcept { return frac_[camera == 0 ? 0 : 1]; }

private:
    StereoRectifier() = default;
    cv::Size size_;
    std::array<cv::Mat, 2> xy_;   ///< CV_16SC2: integer source pixel
    std::array<cv::Mat, 2> frac_; ///< CV_16UC1: (ty << 5) | tx, sub-pixel in 1/32
};

} // namespace sb
