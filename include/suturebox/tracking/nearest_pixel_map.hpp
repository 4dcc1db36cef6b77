#pragma once
// NearestPixelMap: the exact Euclidean distance transform of a thresholded
// probability map, with nearest-pixel labels, over a rectangle of interest.
// The tracker (module 4) computes it once per image per frame and then asks
// it, for each of its 200 projected spline points, where the closest
// detected thread pixel is (the mask correction vector c_mask).
//
// Method: the separable two-pass transform of Felzenszwalb and Huttenlocher
// ("Distance Transforms of Sampled Functions", 2012): a pass down every
// column finds the nearest mask row, then a pass along every row takes the
// lower envelope of the parabolas (x - q)^2 + dy(q)^2, which keeps the site
// q that wins, so the nearest pixel comes out with its distance.
//
// Bounded by construction: the cost is proportional to the rectangle's area
// (at most the image), whatever the mask holds. All storage is allocated by
// create(); compute() and nearest() do not touch the heap.
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::track {

struct NearestPixel {
    bool found = false;           ///< false: outside the rectangle, or no mask pixel in it
    Eigen::Vector2d pixel{0, 0};  ///< centre of the nearest mask pixel (x, y)
    double distance_px = 0.0;     ///< from the queried pixel's centre
};

class NearestPixelMap {
public:
    /// Start-up: storage for images up to max_width x max_height.
    static Result<std::unique_ptr<NearestPixelMap>> create(int max_width, int max_height);

    /// Transforms the pixels of `map` (gray8) inside `roi` (clipped to the
    /// image): mask = value >= threshold. Returns the number of mask pixels
    /// in the rectangle. Errors: invalid_argument (not gray8, larger than
    /// the create() size, threshold outside 1..255).
    Result<int> compute(ImageView map, int threshold, PixelRect roi) noexcept;

    /// The nearest mask pixel to the pixel containing (x, y), from the last
    /// compute(); nearest pixels are searched inside the rectangle only.
    NearestPixel nearest(double x, double y) const noexcept;

    /// Squared distance (px^2) to the nearest mask pixel of the pixel (x, y)
    /// of the rectangle, or a negative number where none is known.
    double squared_distance_at(int x, int y) const noexcept;

    const PixelRect& roi() const noexcept { return roi_; }
    int mask_pixels() const noexcept { return mask_pixels_; }

private:
    NearestPixelMap(int max_width, int max_height);
    int max_width_;
    int max_height_;
    PixelRect roi_{};
    int mask_pixels_ = 0;
    // Per pixel of the rectangle (row-major, the rectangle's width):
    std::vector<std::int32_t> column_row_;   ///< pass 1: nearest mask row in the column, -1 for none
    std::vector<std::int32_t> nearest_;      ///< pass 2: nearest mask pixel as y * roi width + x (rectangle coordinates), -1
    std::vector<float> squared_distance_;    ///< pass 2: its squared distance, -1 for none
    // Per row (lower envelope of one row's parabolas):
    std::vector<double> row_f_;
    std::vector<std::int32_t> envelope_site_;
    std::vector<double> envelope_start_;
};

} // namespace sb::track
