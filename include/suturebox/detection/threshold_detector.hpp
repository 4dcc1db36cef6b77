#pragma once
// The paper's HSV colour-threshold baseline behind the ThreadDetector
// interface, so the tracer, the tracker and the evaluation can run it in
// place of the network.
//
// Probability is 255 (inside the HSV box) or 0, and every pixel is observed,
// in detect_along too: the threshold costs one colour conversion and a
// comparison per pixel (a few ms for 1280x720), cheap enough to run on the
// whole image in every cycle, and a full answer is strictly more useful to
// the tracer than a band along the prediction. The predicted polyline is
// therefore ignored.
#include "suturebox/detection/detector.hpp"
#include "suturebox/detection/hsv_threshold.hpp"

namespace sb::detect {

class ThresholdDetector final : public ThreadDetector {
public:
    /// Allocates the HSV buffer for `width` x `height` images.
    static Result<ThresholdDetector> create(int width, int height, const HsvRange& range);

    const char* name() const noexcept override { return "hsv-threshold"; }
    int width() const noexcept override { return width_; }
    int height() const noexcept override { return height_; }
    const HsvRange& range() const noexcept { return hsv_.range(); }

    Status detect_full(const ImageView& rgb, const DetectionView& out) noexcept override;
    /// Same as detect_full (see above): `predicted` is not used.
    Status detect_along(const ImageView& rgb, const PixelPolyline& predicted, const DetectionView& out) noexcept override;

private:
    explicit ThresholdDetector(HsvThresholdDetector hsv, int width, int height)
        : hsv_(std::move(hsv)), width_(width), height_(height) {}
    HsvThresholdDetector hsv_;
    int width_ = 0;
    int height_ = 0;
};

} // namespace sb::detect
