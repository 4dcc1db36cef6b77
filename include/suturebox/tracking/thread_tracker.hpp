#pragma once
// ThreadTracker: module 4, the 3D thread model kept from frame to frame
// (the paper's "3D tracking", after Jackson and Cavusoglu).
//
// Every frame, for N = 200 fixed spline parameters t_i, in each image:
//   c_mask:  from the projected model point to the nearest detected thread
//            pixel (NearestPixelMap, computed once per image per frame);
//   c_trace: from the projected model point to the point of the current 2D
//            trace at the same place along the thread (the trace's 2D NURBS
//            at the projected model's normalized 2D arc length at t_i).
// The corrected left/right pixels of each term are triangulated into a 3D
// correction; `full` averages the two terms, `mask` and `trace` use one.
// The control points are then updated by least squares with the operator
// prepared once (FixedParameterFit), a fixed number of times per frame, and
// the model is re-spread to uniform arc length so that t stays the
// normalized arc length (the trace term lets the model grow and shrink with
// the visible thread while it is pulled through the tissue).
//
// Loss: after the update the model is checked against the frame (mean
// distance of its projection to the mask, fraction of its points on the
// mask, fraction of the trace it explains; consecutive tracer failures).
// A lost model falls back to a fresh 3D tracing (module 3) of the same
// frame, and the reason is kept in the report.
//
// Everything is allocated by create(); step() does not touch the heap and
// its cost is bounded by the image size, the tracer's caps and the fixed
// numbers of points and iterations.
#include <array>
#include <memory>
#include <optional>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/reconstruction/stereo_tracing.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

namespace sb::track {

enum class CorrectionMode {
    none,  ///< no tracking: a fresh 3D tracing every frame (the ablation's baseline)
    mask,  ///< c_mask only
    trace, ///< c_trace only
    full,  ///< the mean of both
};
const char* to_string(CorrectionMode m) noexcept;
/// "none", "mask", "trace", "full"; nullopt otherwise.
std::optional<CorrectionMode> correction_mode_from(const char* name) noexcept;

/// The defaults are those of firmware_like/config/tracking.yml.
struct TrackingParams {
    CorrectionMode mode = CorrectionMode::full;
    int correction_points = 200;     ///< N, fixed parameters t_i = i/(N-1)
    int control_points = 32;         ///< of the tracked model
    double smoothing = 1e-5;         ///< lambda of FixedParameterFit
    int iterations = 5;              ///< corrections + update per frame
    /// Mode full: when the update fails its checks, retry it from the same
    /// start with the mask term alone before a fresh 3D tracing; the retry
    /// must pass these stricter bars.
    bool retry_with_mask_term = true;
    double retry_min_mask_support = 0.97;
    double retry_min_trace_agreement = 0.9;
    double retry_max_length_change = 0.05;
    int probability_threshold = 77;  ///< mask = probability >= this (the tracer's threshold)
    double mask_gate_px = 15.0;      ///< longer c_mask are ignored (another strand, a false positive)
    double trace_gate_px = 40.0;     ///< longer c_trace are ignored
    double roi_margin_px = 40.0;     ///< the distance transform covers the projection's box plus this
    double support_radius_px = 3.0;  ///< a model point is "on the mask" within this in both images
    // -- loss ---------------------------------------------------------------
    double max_mean_mask_distance_px = 3.0; ///< mean over both images, distances capped at mask_gate_px
    double min_mask_support = 0.9;          ///< fraction of model points on the mask
    double min_trace_agreement = 0.7;       ///< fraction of trace samples within trace_agreement_px of the model
    double trace_agreement_px = 4.0;
    int max_trace_failures = 3;             ///< consecutive frames the tracer may fail while the mask holds the model
    /// A thread does not stretch: an update that changes the model's length
    /// by more than this fraction of the last model's is lost. (A model that
    /// folds along the cameras' rays still projects onto both masks, where
    /// the thread runs along the epipolar lines; its length gives it away.)
    double max_length_change = 0.15;
    /// The pixel quantities above are given at this image width and scale
    /// with the image (create() scales them), as the tracer's do.
    double reference_width_px = 1280.0;
};

/// Checks a parameter set (create() calls it); the reason names the field.
Status validate(const TrackingParams& p) noexcept;

enum class TrackState {
    init,    ///< the first model of the run (or after a lost frame), from a fresh 3D tracing
    tracked, ///< updated from the previous frame's model
    reinit,  ///< tracking was lost this frame; a fresh 3D tracing replaced the model
    lost,    ///< no model this frame (the fresh 3D tracing failed too)
};
const char* to_string(TrackState s) noexcept;

struct TrackingReport {
    TrackState state = TrackState::lost;
    /// Why the state is reinit or lost, or why the full update gave way to
    /// the mask term's (held_by_mask); "" otherwise.
    std::array<char, 128> reason{};
    const char* reason_text() const noexcept { return reason.data(); }
    bool has_model() const noexcept { return state != TrackState::lost; }
    /// The frame's tracing (traces, and the fresh reconstruction when one ran).
    recon::StereoTracingReport tracing{};
    bool traced = false;          ///< both 2D traces were available
    int trace_failures = 0;       ///< consecutive frames without traces
    // Quality of the model after this frame's update (tracked frames):
    double mean_mask_distance_px = 0.0;
    double mask_support = 0.0;
    double trace_agreement = 0.0;
    double mean_correction = 0.0; ///< mean |3D correction| of the last iteration, calibration units
    /// The full update failed its checks and the mask term alone, from the
    /// same start, held the model (mode full only).
    bool held_by_mask = false;
};

class ThreadTracker {
public:
    static Result<std::unique_ptr<ThreadTracker>> create(const RectifiedStereo& stereo, const trace::TracerParams& tracer,
                                                         const recon::ReconstructionParams& reconstruction,
                                                         const TrackingParams& tracking, int width, int height,
                                                         const std::optional<Eigen::Matrix4d>& T_world_camera);
    ~ThreadTracker();

    /// One frame: both probability maps (gray8, probability x 255). On a
    /// report with has_model(), `model` holds the frame's 3D thread (head
    /// end first; t = normalized arc length through model.arc_length).
    TrackingReport step(ImageView left_probability, ImageView right_probability, recon::ThreadModel& model) noexcept;

    /// step() in its two stages, so that the loop (and the bench) can see
    /// them apart: observe() traces both maps and, while tracking, computes
    /// the distance transforms around the model and tabulates the traces;
    /// update() computes the correction vectors, updates the model by least
    /// squares, checks it and falls back to a fresh 3D tracing when it is
    /// lost. update() uses the last observe(); calling it again on the same
    /// observation repeats the update from the model it left.
    void observe(ImageView left_probability, ImageView right_probability) noexcept;
    TrackingReport update(recon::ThreadModel& model) noexcept;

    /// True when the next step() updates a model (else it traces afresh).
    bool tracking() const noexcept;
    /// Forget the model: the next step() initialises.
    void reset() noexcept;

    /// The current model projected into both images at the correction
    /// points (x0, y0, x1, y1, ...), for the detector's tracking tiles;
    /// returns the number of points (0 when not tracking).
    int predicted(std::span<float> left_xy, std::span<float> right_xy) const noexcept;

    const TrackingParams& params() const noexcept { return params_; }
    std::span<const Eigen::Vector2d> left_trace() const noexcept;
    std::span<const Eigen::Vector2d> right_trace() const noexcept;

    struct Workspace; ///< defined in the .cpp

private:
    ThreadTracker() = default;
    TrackingParams params_;
    std::unique_ptr<Workspace> ws_;
};

} // namespace sb::track
