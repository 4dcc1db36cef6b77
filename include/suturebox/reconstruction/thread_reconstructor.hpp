#pragma once
// ThreadReconstructor: two ordered 2D thread traces of a rectified stereo
// pair in, one 3D NURBS thread model out (the paper's module 3 after the 2D
// tracer):
//
//   1. fit a 2D NURBS (32 control points) to each trace and sample it at
//      uniform normalized arc length t;
//   2. match the samples by spline parameter (stereo_matching.hpp);
//   3. triangulate the matches (rectified geometry, sb::geometry);
//   4. fit a 3D NURBS (32 control points) to the triangulated points;
//   5. check it: reproject its samples into both images and measure their
//      distance to the 2D splines; reject a model whose mean reprojection
//      error or match fraction is out of bounds.
//
// All workspaces are allocated once in the constructor; reconstruct() does
// not touch the heap and runs in bounded time (every loop is bounded by the
// capacities below).
#include <memory>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/nurbs/curve.hpp"
#include "suturebox/reconstruction/stereo_matching.hpp"

namespace sb::recon {

inline constexpr int kThreadControlPoints = 32; ///< capacity of the thread models (the paper's choice)
inline constexpr int kMaxTracePoints = 4096;    ///< points of one 2D trace
inline constexpr int kMaxSplineSamples = 1024;  ///< samples of one 2D spline for matching

using ThreadCurve2d = nurbs::Curve2d<kThreadControlPoints>;
using ThreadCurve3d = nurbs::Curve3d<kThreadControlPoints>;
using ThreadArcLength2d = nurbs::ArcLengthTable<ThreadCurve2d>;
using ThreadArcLength3d = nurbs::ArcLengthTable<ThreadCurve3d>;

struct ReconstructionParams {
    StereoMatchParams match{};
    int control_points = kThreadControlPoints; ///< of the 2D and 3D fits, <= kThreadControlPoints
    double smoothing = 1e-6;                   ///< lambda of nurbs::FitOptions
    double knot_turn_weight = 8.0;             ///< nurbs::FitOptions::knot_turn_weight of the 2D and 3D fits
    int trace_samples = 200;                   ///< samples of each 2D spline, <= kMaxSplineSamples
    double max_mean_reprojection_error_px = 2.0;
    /// matches / trace_samples; with complete_along_rows, the samples the
    /// disparity profile triangulated / trace_samples
    double min_match_fraction = 0.5;
    /// Align the left samples' parameters to the right spline by rows before
    /// matching (align_stereo_samples); false: the paper's matching alone.
    bool align_parameters = true;
    /// Left samples the parameter matching leaves without a point (a stretch
    /// the two traces order differently, the ends) get their disparity from
    /// the right spline's crossings of their row, followed outwards from the
    /// matched neighbours (complete_along_rows); false: the matches alone.
    bool complete_along_rows = true;
};

struct ReconstructionReport {
    /// False when the model failed the match-fraction or reprojection check
    /// (then `rejection` says which, and the caller must not use the model).
    bool accepted = false;
    const char* rejection = "";
    int matches = 0;
    int triangulated = 0; ///< matches with positive disparity, less the disparity outliers
    int disparity_outliers = 0; ///< matches dropped because their disparity left their neighbours' 
    int filled = 0;             ///< left samples between matches triangulated with interpolated disparity
    int completed = 0;          ///< samples given a point by a row crossing (complete_along_rows)
    bool right_based = false;   ///< the profile ran along the right trace (its fit explained more of both maps)
    double match_fraction = 0.0; ///< what min_match_fraction is checked against
    TraceOrientation orientation = TraceOrientation::same;
    double mean_reprojection_error_px = 0.0; ///< over both images
    double max_reprojection_error_px = 0.0;
};

/// The model of one frame: the 3D curve (left rectified camera frame, the
/// calibration's units; t = normalized arc length through `arc_length`) and
/// the 2D splines it came from.
struct ThreadModel {
    ThreadCurve3d curve;
    ThreadArcLength3d arc_length;
    ThreadCurve2d left;
    ThreadCurve2d right;
};

/// The detection maps the traces came from, for the disparity profile:
/// where one image's trace left a stretch of the thread out (its merge
/// dropped a strand, or took another one), that image's thresholded map
/// still shows the thread where it crosses the other image's row. Empty
/// views: the traces alone.
struct DetectionMaps {
    ImageView left{};  ///< gray8, 255 = certain thread, the rectified left image's size
    ImageView right{}; ///< the same for the right image
    int threshold = 77; ///< thread where probability >= threshold (the tracer's)
};

class ThreadReconstructor {
public:
    /// Start-up: checks the parameters and allocates the workspaces.
    static Result<std::unique_ptr<ThreadReconstructor>> create(const RectifiedStereo& stereo,
                                                               const ReconstructionParams& params);
    ~ThreadReconstructor();

    /// Reconstructs from ordered traces (pixels of the rectified images, in
    /// order along the thread; the two may run in opposite directions). On
    /// success the report says how good the model is and whether it passed
    /// the rejection checks (only an accepted model may be used). Errors:
    /// invalid_argument / capacity_exceeded for bad traces, singular for
    /// degenerate geometry.
    /// `maps`, when given, add their row crossings as candidates to the
    /// disparity profile (complete_along_rows); a map that is not gray8 or
    /// a threshold outside [1, 255] is invalid_argument.
    Result<ReconstructionReport> reconstruct(std::span<const Eigen::Vector2d> left_trace,
                                             std::span<const Eigen::Vector2d> right_trace, ThreadModel& model,
                                             const DetectionMaps& maps = {}) noexcept;

    const ReconstructionParams& params() const noexcept { return params_; }

private:
    struct Workspace;
    ThreadReconstructor(const RectifiedStereo& stereo, const ReconstructionParams& params);

    RectifiedStereo stereo_;
    ReconstructionParams params_;
    std::unique_ptr<Workspace> ws_;
};

} // namespace sb::recon
