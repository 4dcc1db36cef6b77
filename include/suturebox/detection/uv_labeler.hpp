#pragma once
// Labels from UltraViolet (LUV, the paper's Methods): the thread is painted
// with a UV-fluorescent dye, each frame is captured once under visible and
// once under UV light, and the UV image becomes the training label of the
// visible one. This is the tool that turns a UV image into a label mask.
//
// Two modes, chosen in the label config:
// - `blob`: the paper's rule. A weighted sum of the UV image's channels
//   (the paint's glow colour) above a threshold, then connected components
//   smaller than an area removed. Right where the thread is several pixels
//   wide, as in most lab recordings.
// - `centre_line`: the blob rule thinned to the glow's ridge. Where the
//   thread is about one pixel wide (the simulated rig: 0.4 mm at 300 mm,
//   fx 700) the UV image's blur spreads its glow over three pixels, and a
//   plain threshold marks either too many of them or misses the dim
//   stretches. A pixel is kept when it is also the maximum of the smoothed
//   glow across the thread: along the normal given by the Hessian's most
//   negative eigenvalue (Steger's ridge rule), sampled at +-offset px.
//
// Labels are noisy on purpose, as real ones are: paint gaps, weak patches
// and glare in the UV image go into the label; the network's training must
// cope. Offline tool: allocates per image.
#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

#include <opencv2/core.hpp>

namespace sb::detect {

struct UvLabelConfig {
    enum class Mode { blob, centre_line };
    Mode mode = Mode::centre_line;
    /// Glow feature = wr*R + wg*G + wb*B of the UV image (RGB order).
    double weight_r = 0.0;
    double weight_g = 1.0;
    double weight_b = 0.0;
    /// Gaussian smoothing of the feature before thresholding (0: none).
    double smoothing_sigma_px = 0.7;
    /// A pixel is glow when its smoothed feature exceeds this (0..255 scale).
    double threshold = 30.0;
    /// centre_line: distance of the two samples across the ridge, px.
    double ridge_offset_px = 0.7;
    /// Connected glow components (8-connected) smaller than this are removed.
    int min_component_px = 4;

    Status validate() const noexcept;
};

class UvLabeler {
public:
    static Result<UvLabeler> create(int width, int height, const UvLabelConfig& config);

    const UvLabelConfig& config() const noexcept { return config_; }
    /// `uv`: rgb8 or gray8 (the sequence's format; gray uses its one channel
    /// for every weight) of the labeler's size; `label`: gray8, 255 thread.
    Status label(const ImageView& uv, const ImageView& label);

private:
    UvLabeler() = default;
    int width_ = 0;
    int height_ = 0;
    UvLabelConfig config_;
    cv::Mat feature_, smooth_, dxx_, dyy_, dxy_, glow_, components_, stats_, centroids_;
};

} // namespace sb::detect
