#pragma once
// StereoThreadTracing: modules 2 and 3 for one rectified stereo pair, the
// whole "3D tracing" of a frame after detection:
//
//   probability maps -> ThreadTracer (left, right) -> ThreadReconstructor
//   (2D NURBS, matching by spline parameter, triangulation, 3D NURBS,
//   rejection checks) -> head end first.
//
// The head end (the needle's, t = 0 of the model, as result.yml wants it)
// is the end higher in the world when the camera's pose in the world is
// known (the needle is held up by the gripper and the tail lies on the
// tissue), else the end higher in the left image.
//
// Everything is allocated by create(); trace() does not touch the heap and
// is bounded by the tracer's caps and the reconstructor's capacities.
#include <memory>
#include <optional>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

namespace sb::recon {

struct StereoTracingReport {
    trace::TraceStats left;
    trace::TraceStats right;
    /// The stage that failed, "" when reconstruction ran (then `model`
    /// says whether it was accepted).
    const char* failed_stage = "";
    Error error{};
    ReconstructionReport model{};
    bool head_reversed = false; ///< the traces ran tail to head and the model was reversed
};

class StereoThreadTracing {
public:
    /// `T_world_camera`: pose of the left rectified camera in the world
    /// (world z up), when known; it decides the head end.
    static Result<std::unique_ptr<StereoThreadTracing>> create(const RectifiedStereo& stereo,
                                                               const trace::TracerParams& tracer,
                                                               const ReconstructionParams& reconstruction,
                                                               int width, int height,
                                                               const std::optional<Eigen::Matrix4d>& T_world_camera);
    ~StereoThreadTracing();

    /// Traces both maps (gray8, probability x 255) and reconstructs. Always
    /// returns a report; `model` is usable only when report.failed_stage is
    /// "" and report.model.accepted.
    StereoTracingReport trace(ImageView left_probability, ImageView right_probability, ThreadModel& model) noexcept;

    /// trace() in its two stages, for the tracker (module 4), which needs
    /// the 2D traces of every frame but a fresh 3D model only when it
    /// (re)initialises. trace_images() traces both maps (failed_stage
    /// "trace left"/"trace right", or "" with the traces in left_trace() and
    /// right_trace()); reconstruct_traces() reconstructs those traces into
    /// `model` and completes `report` exactly as trace() would.
    /// Precondition of reconstruct_traces: the last trace_images() succeeded.
    StereoTracingReport trace_images(ImageView left_probability, ImageView right_probability) noexcept;
    /// `left_probability`, `right_probability`: the maps the traces came
    /// from (the disparity profile reads their row crossings where a trace
    /// left thread out); empty: the traces alone.
    void reconstruct_traces(StereoTracingReport& report, ThreadModel& model, ImageView left_probability = {},
                            ImageView right_probability = {}) noexcept;

    /// The last trace() call's ordered 2D traces (for overlays and tests).
    std::span<const Eigen::Vector2d> left_trace() const noexcept;
    std::span<const Eigen::Vector2d> right_trace() const noexcept;

private:
    struct Workspace;
    StereoThreadTracing() = default;
    std::unique_ptr<trace::ThreadTracer> tracer_;
    std::unique_ptr<ThreadReconstructor> reconstructor_;
    std::unique_ptr<Workspace> ws_;
    std::optional<Eigen::Vector3d> up_in_camera_;
};

} // namespace sb::recon
