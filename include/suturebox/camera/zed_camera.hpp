#pragma once
// ZedStereoCamera: the ZED Mini as a UVC camera behind StereoCamera. Each
// raw frame (YUYV, both views side by side) from the FrameSource is checked
// (size), split and converted to RGB, and rectified with the maps built at
// start-up from the calibration (StereoRectifier), into the caller's
// buffers. Device frame-counter gaps are reported as dropped frames. All
// buffers are allocated by create(); grab() does not touch the heap and
// waits no longer than its deadline.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "suturebox/camera/frame_source.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace sb::camera {

class ZedStereoCamera final : public hal::StereoCamera {
public:
    /// `calib`: the calibration of one view's size (e.g. 1280 x 720 for the
    /// 2560 x 720 side-by-side frame). Errors name what is wrong in `why`.
    static Result<std::unique_ptr<ZedStereoCamera>> create(FrameSource& source, const StereoCalibration& calib,
                                                           std::int64_t nominal_period_ns, std::string& why);

    hal::CameraInfo info() const noexcept override { return info_; }
    Status start() override { return source_.start(); }
    void stop() noexcept override { source_.stop(); }
    hal::FrameMeta grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept override;

    std::uint64_t frames_dropped_total() const noexcept { return dropped_total_; }

private:
    ZedStereoCamera(FrameSource& source, StereoRectifier rectifier, hal::CameraInfo info);
    FrameSource& source_;
    StereoRectifier rectifier_;
    hal::CameraInfo info_;
    ImageBuffer raw_left_, raw_right_;
    bool have_sequence_ = false;
    std::uint32_t next_sequence_ = 0;
    std::uint64_t dropped_total_ = 0;
};

} // namespace sb::camera
