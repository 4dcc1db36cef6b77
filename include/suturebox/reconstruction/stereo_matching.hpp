#pragma once
// Stereo matching of two 2D thread splines by spline parameter (the paper's
// module 3, "3D Surgical Thread Tracing").
//
// Both image traces are fitted by 2D NURBS whose parameter t in [0,1] is the
// normalized arc length, then sampled. For each left sample i (parameter t_i,
// pixel (u_i, v_i)) we pick the right sample j minimising |t_j - t_i| subject to
//   a) |v_i - v_j| <= alpha            rows agree in a rectified pair
//   b) u_j <= u_i                      the right point lies further left (disparity >= 0;
//                                      in general s * ((u_i - cx_l) - (u_j - cx_r)) >= 0, with
//                                      s the sign of the baseline, see StereoMatchParams)
//   c) t_j > t_{j(i-1)}                matches advance along the right spline
//   d) |t_j - t_i| <= beta             parameters stay close.
// Left samples with no admissible right sample stay unmatched.
//
// The two traces may run in opposite directions (each tracer picks its own
// start). `match_stereo_splines` decides the orientation once per frame: it
// matches both ways and keeps the one with more matches (ties: smaller mean
// row error), so every match of a frame uses the same orientation.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

#include "suturebox/core/result.hpp"

namespace sb::recon {

/// A point of a sampled 2D spline: its normalized-arc-length parameter and
/// its rectified pixel position (u right, v down).
struct SplineSample2d {
    double t = 0.0;
    Eigen::Vector2d px = Eigen::Vector2d::Zero();
};

struct StereoMatchParams {
    double alpha_px = 5.0; ///< row tolerance (condition a), in pixels
    double beta = 0.05;    ///< parameter tolerance (condition d)
    /// Condition b for any rectified pair: cx_left - cx_right of the two
    /// rectified cameras (0 for a zero-disparity rectification) ...
    double principal_offset_px = 0.0;
    /// ... and +1 when the right camera sits at +x of the left one (the usual
    /// rig: disparity u_l - u_r > 0), -1 for a pair mounted the other way.
    double baseline_sign = 1.0;
    /// align_stereo_samples pairs samples only this far apart in parameter:
    /// a bridged gap or a longer end shifts t by a few hundredths to a
    /// tenth or two; a larger shift is another stretch of thread.
    double max_alignment_shift = 0.2;
    /// ... and only with disparities within this fraction of the median
    /// disparity of a first pairing (a thread spans a limited depth range).
    double disparity_band = 0.25;
};

struct StereoMatch {
    int left = 0;  ///< index into the left samples
    int right = 0; ///< index into the right samples (in the chosen orientation's indexing, see below)
};

/// Orientation of the right trace relative to the left.
enum class TraceOrientation { same, reversed };

struct StereoMatchSummary {
    int count = 0;                                   ///< matches written
    TraceOrientation orientation = TraceOrientation::same;
    double mean_row_error_px = 0.0;                  ///< mean |v_L - v_R| over the matches
};

/// Matches with the right samples taken as given (right[k].t increasing).
/// Writes at most `capacity` matches into `out`; returns how many.
/// Samples must be sorted by t. Bounded: O(n_left + n_right + n_left *
/// window) with the window set by beta. No allocation.
int match_by_spline_parameter(const SplineSample2d* left, int n_left, const SplineSample2d* right, int n_right,
                              const StereoMatchParams& params, StereoMatch* out, int capacity) noexcept;

/// Decides the orientation, then matches. In the reversed orientation the
/// right trace is read backwards with t' = 1 - t; `StereoMatch::right` still
/// indexes the caller's `right` array. Fails with invalid_argument for
/// unsorted samples or a non-positive alpha/beta.
Result<StereoMatchSummary> match_stereo_splines(const SplineSample2d* left, int n_left, const SplineSample2d* right,
                                                int n_right, const StereoMatchParams& params, StereoMatch* out,
                                                int capacity) noexcept;

/// Result of align_stereo_samples.
struct StereoAlignment {
    int pairs = 0;                                    ///< samples paired by the alignment
    TraceOrientation orientation = TraceOrientation::same;
    /// The disparity band of the second pass (pixels, the rig's sign):
    /// matches outside it are false correspondences.
    double disparity_lo = 0.0;
    double disparity_hi = 0.0;
};

/// Parameter alignment before the paper's matching (our addition, see
/// docs/reconstruction.md). Normalized arc length is the same physical point
/// in both views only when both traces cover the same stretch of thread the
/// same way; a gap bridged differently or an end traced a little further in
/// one image shifts every t, and beyond beta the paper's rule matches
/// nothing. This finds the monotone pairing of left and right samples that
/// pairs the most samples satisfying conditions a and b and parameters
/// within max_alignment_shift of each other, then again within the
/// disparity band around the first pairing's median, scoring pairs whose
/// disparity strays more than 10% from it lower (ties: the smaller
/// parameter differences), in both orientations, keeps the better, and
/// writes the left samples with t replaced by the parameter of their
/// right partner (interpolated between paired samples, shifted beyond the
/// first and last) to `aligned`, which match_stereo_splines then takes as
/// its left samples. Bounded: O(n_left * n_right) with scratch `back`
/// (n_left * n_right bytes) and `score` (2 * (n_right + 1) values); no
/// allocation. Errors as match_stereo_splines, and capacity_exceeded for
/// short scratch.
Result<StereoAlignment> align_stereo_samples(const SplineSample2d* left, int n_left, const SplineSample2d* right,
                                             int n_right, const StereoMatchParams& params, std::uint8_t* back,
                                             std::size_t back_size, double* score, std::size_t score_size,
                                             SplineSample2d* aligned) noexcept;

} // namespace sb::recon
