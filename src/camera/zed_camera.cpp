#include "suturebox/camera/zed_camera.hpp"

#include "suturebox/camera/yuyv.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"

namespace sb::camera {

ZedStereoCamera::ZedStereoCamera(FrameSource& source, StereoRectifier rectifier, hal::CameraInfo info)
    : source_(source), rectifier_(std::move(rectifier)), info_(info), raw_left_(info.width, info.height, PixelFormat::rgb8),
      raw_right_(info.width, info.height, PixelFormat::rgb8) {}

Result<std::unique_ptr<ZedStereoCamera>> ZedStereoCamera::create(FrameSource& source, const StereoCalibration& calib,
                                                                 std::int64_t nominal_period_ns, std::string& why) {
    if (calib.width <= 0 || calib.height <= 0 || calib.width % 2 != 0) {
        why = "the calibration's image size must be positive with an even width";
        return fail(Errc::invalid_argument, "bad calibration size");
    }
    auto rect = geo::stereo_rectify_zero_disparity(calib);
    if (!rect) {
        why = std::string("the calibration cannot be rectified: ") + rect.error().reason;
        return Unexpected<Error>{rect.error()};
    }
    auto rectifier = StereoRectifier::create(calib, *rect);
    if (!rectifier) {
        why = std::string("the rectification maps cannot be built: ") + rectifier.error().reason;
        return Unexpected<Error>{rectifier.error()};
    }
    hal::CameraInfo info{calib.width, calib.height, PixelFormat::rgb8, nominal_period_ns};
    return std::unique_ptr<ZedStereoCamera>(new ZedStereoCamera(source, std::move(*rectifier), info));
}

hal::FrameMeta ZedStereoCamera::grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept {
    hal::FrameMeta meta;
    for (const ImageView* v : {&left, &right})
        if (v->empty() || v->width != info_.width || v->height != info_.height || v->format != PixelFormat::rgb8) {
            meta.status = hal::FrameStatus::corrupt;
            return meta;
        }
    RawFrame raw;
    switch (source_.next(deadline, raw)) {
    case SourceStatus::timeout: meta.status = hal::FrameStatus::timeout; return meta;
    case SourceStatus::device_fault: meta.status = hal::FrameStatus::device_fault; return meta;
    case SourceStatus::frame: break;
    }
    meta.capture_time = raw.capture_time;
    meta.frame_number = raw.sequence;
    if (have_sequence_ && raw.sequence != next_sequence_) {
        meta.frames_dropped = raw.sequence - next_sequence_;
        dropped_total_ += meta.frames_dropped;
    }
    have_sequence_ = true;
    next_sequence_ = raw.sequence + 1;
    const Status converted = split_yuyv_side_by_side(raw.data, raw.bytes, 2 * info_.width, info_.height, raw_left_.view(),
                                                     raw_right_.view());
    source_.release();
    if (!converted) {
        meta.status = hal::FrameStatus::corrupt;
        return meta;
    }
    // Mat headers over existing pixels: no allocation.
    const cv::Mat raw_l(info_.height, info_.width, CV_8UC3, raw_left_.data(), raw_left_.stride());
    const cv::Mat raw_r(info_.height, info_.width, CV_8UC3, raw_right_.data(), raw_right_.stride());
    cv::Mat out_l(left.height, left.width, CV_8UC3, left.data, left.stride);
    cv::Mat out_r(right.height, right.width, CV_8UC3, right.data, right.stride);
    if (!rectifier_.rectify(0, raw_l, out_l) || !rectifier_.rectify(1, raw_r, out_r)) {
        meta.status = hal::FrameStatus::corrupt;
        return meta;
    }
    // A gap in the device's counter is information (frames_dropped): the
    // frames before this one were lost or skipped for the newest, and this
    // one is good. Marked unusable, every grab of a consumer slower than the
    // camera was thrown away, and six in a row latched the camera fault.
    meta.status = hal::FrameStatus::ok;
    return meta;
}

} // namespace sb::camera
