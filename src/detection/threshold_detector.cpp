// The HSV baseline behind ThreadDetector; see threshold_detector.hpp.
#include "suturebox/detection/threshold_detector.hpp"

#include <cstring>

namespace sb::detect {

Result<ThresholdDetector> ThresholdDetector::create(int width, int height, const HsvRange& range) {
    auto hsv = HsvThresholdDetector::create(width, height, range);
    if (!hsv) return Unexpected(hsv.error());
    return ThresholdDetector(std::move(*hsv), width, height);
}

Status ThresholdDetector::detect_full(const ImageView& rgb, const DetectionView& out) noexcept {
    const auto gray_ok = [&](const ImageView& v) {
        return !v.empty() && v.format == PixelFormat::gray8 && v.width == width_ && v.height == height_;
    };
    if (!gray_ok(out.probability) || !gray_ok(out.observed))
        return fail(Errc::invalid_argument, "ThresholdDetector: probability and observed must be gray8 of the detector's size");
    try {
        // HsvThresholdDetector checks `rgb` and writes 255/0 into the mask.
        if (auto s = hsv_.detect(rgb, out.probability); !s) return s;
    } catch (const cv::Exception&) {
        return fail(Errc::device_fault, "ThresholdDetector: OpenCV failed in the colour conversion");
    }
    for (int y = 0; y < height_; ++y) std::memset(out.observed.row(y), 255, static_cast<std::size_t>(width_));
    return {};
}

Status ThresholdDetector::detect_along(const ImageView& rgb, const PixelPolyline& /*predicted*/,
                                       const DetectionView& out) noexcept {
    return detect_full(rgb, out);
}

} // namespace sb::detect
