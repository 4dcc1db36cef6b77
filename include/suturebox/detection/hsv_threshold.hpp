#pragma once
// The paper's baseline detector: a plain colour threshold in HSV space that
// marks every pixel whose hue, saturation and value fall in a box. It is the
// reference our learned detector must beat (Table I), and the yardstick of
// the simulator's hardness check (issue 3): if a tuned colour threshold
// finds the thread, the scenes are too easy.
//
// HSV follows OpenCV's 8-bit convention: H in [0, 180) (degrees / 2), S and
// V in [0, 255].
#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/detection/mask_metrics.hpp"

namespace sb::detect {

/// An HSV box. The hue range wraps when h_min > h_max (e.g. 170..10 is red).
struct HsvRange {
    int h_min = 0;
    int h_max = 40;
    int s_min = 0;
    int s_max = 90;
    int v_min = 150;
    int v_max = 255;

    /// Checks the bounds (H in [0,179], S/V in [0,255], s_min <= s_max, v_min <= v_max).
    Status validate() const noexcept;
    bool contains(int h, int s, int v) const noexcept {
        const bool hue = h_min <= h_max ? (h >= h_min && h <= h_max) : (h >= h_min || h <= h_max);
        return hue && s >= s_min && s <= s_max && v >= v_min && v <= v_max;
    }
};

/// Thresholds RGB images of one size into gray8 masks (255 thread, 0 not).
/// Buffers are allocated by create(); detect() reuses them.
class HsvThresholdDetector {
public:
    static Result<HsvThresholdDetector> create(int width, int height, const HsvRange& range);

    const HsvRange& range() const noexcept { return range_; }
    /// `rgb`: rgb8 of the detector's size; `mask`: gray8 of the same size.
    Status detect(const ImageView& rgb, const ImageView& mask);

private:
    HsvThresholdDetector() = default;
    int width_ = 0;
    int height_ = 0;
    HsvRange range_;
    cv::Mat hsv_;
};

/// Finds the HSV box that maximises the IoU over a set of labelled images:
/// the best any colour threshold of this form can do (an oracle tuning, so
/// "the baseline scores at most X" holds for every choice of thresholds).
///
/// Each image adds its pixels to two HSV histograms (thread / not thread)
/// at a quantisation of 4 hue and 4 S/V levels per bin; the search then
/// scores every box with s_min = 0 and v_max = 255 (the shape of a
/// "bright, unsaturated, this hue" threshold for a light thread) from 3D
/// prefix sums. Hue ranges may wrap.
class HsvThresholdTuner {
public:
    static constexpr int kHueBins = 45;  // 180 / 4
    static constexpr int kLevelBins = 64; // 256 / 4

    HsvThresholdTuner();
    /// Adds one RGB image and its gray8 ground-truth mask (> 127 = thread).
    Status add(const ImageView& rgb, const ImageView& truth);

    struct Best {
        HsvRange range;
        MaskCounts counts; ///< over every image added, at the bin resolution
    };
    /// The best box so far; error when nothing was added.
    Result<Best> best() const;

private:
    std::vector<std::int64_t> thread_;     ///< [h][s][v] counts
    std::vector<std::int64_t> background_;
    std::int64_t thread_total_ = 0;
    cv::Mat hsv_;
};

} // namespace sb::detect
