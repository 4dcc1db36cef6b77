#pragma once
// The figures of `suturebox eval reconstruction` (docs/reconstruction.md,
// "Evaluation"): how well a 3D thread model (a result frame's sampled curve)
// explains a frame's ground truth, and their sums per tier of the paper's
// Table II.
//
//  - reprojection error: every curve point projected into the left and the
//    right rectified image, its Euclidean distance to the nearest
//    ground-truth mask pixel (> 127; pixel centres at integer coordinates),
//    exact also for points projected outside the image;
//  - ground-truth coverage: the ground-truth mask pixels within a radius
//    (2 px) of the projected polyline through the curve points (exact
//    point-to-segment distance);
//  - 3D centre-line error against gt_curve: model points to the gt polyline,
//    and gt points to the model polyline (a model that misses part of the
//    thread shows in the latter);
//  - length error: |arc length of the model polyline - arc length of gt_curve|.
//
// Offline evaluation code: it allocates freely. OpenCV (imgproc) is used in
// the .cpp only, for the distance transform.
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"

namespace sb::eval {

/// Radius of the ground-truth coverage metric (issue 5: "within 2 px").
inline constexpr double kCoverageRadiusPx = 2.0;

/// Distance from p to the segment [a, b] (a point when a == b).
double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) noexcept;
double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept;

/// Distance from p to the polyline through the rows of `line` (one row: the
/// distance to that point; no rows: +inf).
double polyline_distance(const Eigen::Vector3d& p, const Eigen::MatrixX3d& line) noexcept;

/// Arc length of the polyline through the rows of `line` (0 for fewer than 2 rows).
double polyline_length(const Eigen::MatrixX3d& line) noexcept;

/// The thread pixels of a ground-truth mask (gray8, pixel > 127), indexed
/// for exact nearest-pixel and coverage queries.
class MaskIndex {
public:
    MaskIndex() = default;
    /// `mask` must be gray8 (anything else gives an empty index).
    explicit MaskIndex(const ImageView& mask);

    int width() const noexcept { return width_; }
    int height() const noexcept { return height_; }
    /// Number of thread pixels.
    std::size_t pixel_count() const noexcept { return pixels_.size(); }
    bool empty() const noexcept { return pixels_.empty(); }
    bool is_thread(int x, int y) const noexcept {
        return x >= 0 && y >= 0 && x < width_ && y < height_ && thread_[index(x, y)] != 0;
    }

    /// Exact Euclidean distance from `p` (pixel coordinates, pixel centres at
    /// integers; inside or outside the image) to the nearest thread pixel;
    /// +inf when the mask has none or p is not finite. The distance transform
    /// at the nearest in-image pixel bounds the search; the bound is then
    /// searched exhaustively, so the figure never depends on the transform's
    /// approximations.
    double distance(const Eigen::Vector2d& p) const;

    /// Number of thread pixels within `radius` (<=, exact point-to-segment
    /// distance) of the polyline through `points`. `valid` (empty: all valid)
    /// marks the points that exist (a point behind a camera does not): a
    /// segment needs both ends valid, and a valid point between two invalid
    /// ones counts as a point.
    std::size_t covered_pixels(std::span<const Eigen::Vector2d> points, std::span<const std::uint8_t> valid,
                               double radius) const;

private:
    std::size_t index(int x, int y) const noexcept {
        return static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(x);
    }
    int width_ = 0;
    int height_ = 0;
    std::vector<std::uint8_t> thread_;  ///< 1 where the mask is thread
    std::vector<float> to_thread_;      ///< distance transform: pixel to nearest thread pixel
    std::vector<Eigen::Vector2i> pixels_;
};

/// A result curve projected into the two rectified images. valid[k] is 0
/// where point k lies behind the cameras (its pixels are then zero).
struct ProjectedCurve {
    std::vector<Eigen::Vector2d> left;
    std::vector<Eigen::Vector2d> right;
    std::vector<std::uint8_t> valid;
    std::size_t behind_camera = 0;
};

ProjectedCurve project_curve(const RectifiedStereo& stereo, const Eigen::MatrixX3d& curve);

/// What one frame gives. Images without a (non-empty) mask and frames
/// without gt_curve leave their figures out (has_* false) and are counted.
struct FrameScore {
    // reprojection, over the images that have a mask with thread pixels
    int images_scored = 0;          ///< 0, 1 or 2
    int images_without_mask = 0;    ///< no gt_mask_* for that image
    int images_with_empty_mask = 0; ///< a mask without any thread pixel
    std::size_t reprojection_points = 0;
    double reprojection_sum_px = 0.0;
    double reprojection_max_px = 0.0;
    std::size_t points_behind_camera = 0; ///< curve points not projected (counted once per frame)
    // coverage
    std::size_t gt_pixels = 0;
    std::size_t gt_pixels_covered = 0;
    // 3D, in the units of the curves (the caller converts)
    bool has_gt_curve = false;
    std::size_t model_points = 0;
    double model_to_gt_sum = 0.0;
    double model_to_gt_max = 0.0;
    std::size_t gt_points = 0;
    double gt_to_model_sum = 0.0;
    double gt_to_model_max = 0.0;
    double model_length = 0.0;
    double gt_length = 0.0;

    double reprojection_mean_px() const noexcept {
        return reprojection_points ? reprojection_sum_px / static_cast<double>(reprojection_points)
                                   : std::numeric_limits<double>::quiet_NaN();
    }
    double coverage() const noexcept {
        return gt_pixels ? static_cast<double>(gt_pixels_covered) / static_cast<double>(gt_pixels)
                         : std::numeric_limits<double>::quiet_NaN();
    }
};

/// The ground truth of one frame. A null mask pointer: the image has no mask.
struct FrameTruth {
    const MaskIndex* mask_left = nullptr;
    const MaskIndex* mask_right = nullptr;
    const Eigen::MatrixX3d* gt_curve = nullptr; ///< null or 0 rows: none
};

/// Scores a model curve (Mx3, left rectified camera frame, same units as
/// gt_curve and the stereo rig) against one frame's ground truth.
FrameScore score_frame(const RectifiedStereo& stereo, const Eigen::MatrixX3d& curve, const FrameTruth& truth,
                       double coverage_radius_px = kCoverageRadiusPx);

/// Sums of one group of Table II (a tier, or overall). 3D figures are added
/// already converted to one length unit by the caller.
struct GroupScore {
    int frames = 0;   ///< frames of the sequences in this group
    int scored = 0;   ///< frames with a model (result ok)
    int rejected = 0; ///< result ok = 0, or no result for the frame
    int images_scored = 0;
    int images_without_mask = 0;
    int images_with_empty_mask = 0;
    int frames_without_gt_curve = 0;
    std::size_t reprojection_points = 0;
    double reprojection_sum_px = 0.0;
    double reprojection_max_px = 0.0;
    std::size_t points_behind_camera = 0;
    std::size_t gt_pixels = 0;
    std::size_t gt_pixels_covered = 0;
    int curve_frames = 0; ///< scored frames with gt_curve
    std::size_t model_points = 0;
    double model_to_gt_sum = 0.0;
    double model_to_gt_max = 0.0;
    std::size_t gt_points = 0;
    double gt_to_model_sum = 0.0;
    double gt_to_model_max = 0.0;
    double length_abs_sum = 0.0;
    double length_abs_max = 0.0;
    int length_rel_frames = 0; ///< curve_frames whose gt_curve has a length > 0
    double length_rel_sum = 0.0;
    double length_rel_max = 0.0;

    /// Adds a scored frame whose 3D figures are multiplied by `scale` (to the report's unit).
    void add(const FrameScore& s, double scale);
    void add_rejected() noexcept {
        ++frames;
        ++rejected;
    }

    // The figures; NaN where the group has no data for them.
    double rejected_fraction() const noexcept;
    double reprojection_mean_px() const noexcept;
    double reprojection_max() const noexcept;
    double coverage() const noexcept;
    double model_to_gt_mean() const noexcept;
    double model_to_gt_max_value() const noexcept;
    double gt_to_model_mean() const noexcept;
    double gt_to_model_max_value() const noexcept;
    double length_abs_mean() const noexcept;
    double length_abs_max_value() const noexcept;
    double length_rel_mean() const noexcept;
    double length_rel_max_value() const noexcept;
};

/// The groups of Table II: [0] overall, [1..4] tiers 1-4.
struct TierTable {
    static constexpr std::array<const char*, 5> kGroupNames = {"overall", "tier1", "tier2", "tier3", "tier4"};
    std::array<GroupScore, 5> groups{};

    /// A frame of tier `tier` (0 or outside 1..4: overall only).
    void add(int tier, const FrameScore& s, double scale);
    void add_rejected(int tier);
};

/// The colour of parameter t in [0, 1] on the overlays, as in the paper's
/// figures: blue (t = 0, head end) through green (0.5) to red (t = 1);
/// returned as {r, g, b}.
std::array<std::uint8_t, 3> parameter_colour(double t) noexcept;

/// Draws an overlay into `rgb` (rgb8, the rectified image already copied
/// in): the mask's thread pixels tinted faintly (when `mask` is non-null),
/// then the polyline through the valid `points`, 2 px, anti-aliased,
/// coloured along its parameter with parameter_colour().
void draw_overlay(const ImageView& rgb, const MaskIndex* mask, std::span<const Eigen::Vector2d> points,
                  std::span<const std::uint8_t> valid);

} // namespace sb::eval
