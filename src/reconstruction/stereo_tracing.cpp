#include "suturebox/reconstruction/stereo_tracing.hpp"

#include <algorithm>
#include <array>

#include "suturebox/nurbs/reverse.hpp"

namespace sb::recon {

struct StereoThreadTracing::Workspace {
    // The tracer's output is a view of its own buffer, valid until its next
    // trace(): the left trace is copied before the right one is traced.
    std::array<Eigen::Vector2d, trace::kMaxTracePoints> left{};
    std::size_t left_count = 0;
    std::span<const Eigen::Vector2d> right;
    ThreadModel reversed;
};

StereoThreadTracing::~StereoThreadTracing() = default;

Result<std::unique_ptr<StereoThreadTracing>> StereoThreadTracing::create(
    const RectifiedStereo& stereo, const trace::TracerParams& tracer, const ReconstructionParams& reconstruction,
    int width, int height, const std::optional<Eigen::Matrix4d>& T_world_camera) {
    auto t = trace::ThreadTracer::create(tracer, width, height);
    if (!t) return Unexpected<Error>{t.error()};
    auto r = ThreadReconstructor::create(stereo, reconstruction);
    if (!r) return Unexpected<Error>{r.error()};
    std::unique_ptr<StereoThreadTracing> s(new StereoThreadTracing());
    s->tracer_ = std::move(*t);
    s->reconstructor_ = std::move(*r);
    s->ws_ = std::make_unique<Workspace>();
    if (T_world_camera) {
        // World z expressed in the camera frame: the third row of R_world_camera.
        const Eigen::Vector3d up = T_world_camera->block<1, 3>(2, 0).transpose();
        if (!(up.norm() > 0.5) || !up.allFinite()) return fail(Errc::invalid_argument, "T_world_camera has no usable rotation");
        s->up_in_camera_ = up.normalized();
    }
    return s;
}

std::span<const Eigen::Vector2d> StereoThreadTracing::left_trace() const noexcept {
    return {ws_->left.data(), ws_->left_count};
}
std::span<const Eigen::Vector2d> StereoThreadTracing::right_trace() const noexcept { return ws_->right; }

namespace {

template <class CurveT, class TableT>
Status reverse_in_place(CurveT& curve, TableT* table, CurveT& scratch) noexcept {
    if (Status s = nurbs::reverse(curve, scratch); !s) return s;
    curve = scratch;
    if (table) return table->build(curve);
    return {};
}

} // namespace

StereoTracingReport StereoThreadTracing::trace(ImageView left_probability, ImageView right_probability,
                                               ThreadModel& model) noexcept {
    StereoTracingReport report = trace_images(left_probability, right_probability);
    if (report.failed_stage[0] == '\0') reconstruct_traces(report, model, left_probability, right_probability);
    return report;
}

StereoTracingReport StereoThreadTracing::trace_images(ImageView left_probability, ImageView right_probability) noexcept {
    StereoTracingReport report;
    Workspace& ws = *ws_;
    ws.left_count = 0;
    ws.right = {};
    auto left = tracer_->trace(left_probability);
    if (!left) {
        report.failed_stage = "trace left";
        report.error = left.error();
        return report;
    }
    report.left = left->stats;
    ws.left_count = left->points.size();
    std::copy(left->points.begin(), left->points.end(), ws.left.begin());
    auto right = tracer_->trace(right_probability);
    if (!right) {
        report.failed_stage = "trace right";
        report.error = right.error();
        return report;
    }
    report.right = right->stats;
    ws.right = right->points;
    return report;
}

void StereoThreadTracing::reconstruct_traces(StereoTracingReport& report, ThreadModel& model, ImageView left_probability,
                                             ImageView right_probability) noexcept {
    Workspace& ws = *ws_;
    const DetectionMaps maps{left_probability, right_probability, tracer_->params().probability_threshold};
    auto rec = reconstructor_->reconstruct(left_trace(), ws.right, model, maps);
    if (!rec) {
        report.failed_stage = "reconstruct";
        report.error = rec.error();
        return;
    }
    report.model = *rec;
    if (!rec->accepted) return;
    // Head end first.
    const Eigen::Vector3d a = model.arc_length.point_at_arclength(model.curve, 0.0);
    const Eigen::Vector3d b = model.arc_length.point_at_arclength(model.curve, 1.0);
    bool reverse = false;
    if (up_in_camera_) {
        reverse = up_in_camera_->dot(b - a) > 0.0;
    } else {
        reverse = model.arc_length.total_length() > 0.0 && b.y() / std::max(b.z(), 1e-12) < a.y() / std::max(a.z(), 1e-12);
    }
    if (reverse) {
        Status s = reverse_in_place(model.curve, &model.arc_length, ws.reversed.curve);
        if (s) s = reverse_in_place(model.left, static_cast<ThreadArcLength2d*>(nullptr), ws.reversed.left);
        if (s) s = reverse_in_place(model.right, static_cast<ThreadArcLength2d*>(nullptr), ws.reversed.right);
        if (!s) {
            report.failed_stage = "orient";
            report.error = s.error();
            report.model.accepted = false;
            report.model.rejection = "the model could not be reversed";
            return;
        }
        report.head_reversed = true;
    }
}

} // namespace sb::recon
