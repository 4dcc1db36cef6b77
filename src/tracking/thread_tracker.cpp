#include "suturebox/tracking/thread_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "suturebox/geometry/segment_distance.hpp"
#include "suturebox/nurbs/fit.hpp"
#include "suturebox/tracking/fixed_parameter_fit.hpp"
#include "suturebox/tracking/nearest_pixel_map.hpp"

namespace sb::track {

namespace {

constexpr int kMaxCorrectionPoints = 1024;
constexpr int kTraceTableSamples = 513; ///< samples of a trace's 2D NURBS for the s -> point lookup

using TraceFitter = nurbs::CurveFitter2d<recon::kThreadControlPoints, trace::kMaxTracePoints>;

/// A polyline with its cumulative length: the point at a fraction s of the
/// length by binary search and linear interpolation.
template <int Capacity>
struct MeasuredPolyline {
    std::array<Eigen::Vector2d, Capacity> points{};
    std::array<double, Capacity> cumulative{};
    int count = 0;

    void measure() noexcept {
        double s = 0.0;
        for (int i = 0; i < count; ++i) {
            if (i > 0) s += (points[static_cast<std::size_t>(i)] - points[static_cast<std::size_t>(i - 1)]).norm();
            cumulative[static_cast<std::size_t>(i)] = s;
        }
    }
    double length() const noexcept { return count > 0 ? cumulative[static_cast<std::size_t>(count - 1)] : 0.0; }
    Eigen::Vector2d at_fraction(double s) const noexcept {
        const double target = std::clamp(s, 0.0, 1.0) * length();
        const auto first = cumulative.begin();
        const auto last = cumulative.begin() + count;
        auto it = std::upper_bound(first, last, target);
        if (it == first) return points[0];
        if (it == last) return points[static_cast<std::size_t>(count - 1)];
        const auto i = static_cast<std::size_t>(it - first);
        const double span = cumulative[i] - cumulative[i - 1];
        const double a = span > 0.0 ? (target - cumulative[i - 1]) / span : 0.0;
        return points[i - 1] + a * (points[i] - points[i - 1]);
    }
};

template <class... Args>
void set_reason(TrackingReport& r, const char* format, Args... args) noexcept {
    std::snprintf(r.reason.data(), r.reason.size(), format, args...);
}

} // namespace

const char* to_string(CorrectionMode m) noexcept {
    switch (m) {
    case CorrectionMode::none: return "none";
    case CorrectionMode::mask: return "mask";
    case CorrectionMode::trace: return "trace";
    case CorrectionMode::full: return "full";
    }
    return "?";
}

std::optional<CorrectionMode> correction_mode_from(const char* name) noexcept {
    for (CorrectionMode m : {CorrectionMode::none, CorrectionMode::mask, CorrectionMode::trace, CorrectionMode::full})
        if (name && std::strcmp(name, to_string(m)) == 0) return m;
    return std::nullopt;
}

const char* to_string(TrackState s) noexcept {
    switch (s) {
    case TrackState::init: return "init";
    case TrackState::tracked: return "tracked";
    case TrackState::reinit: return "reinit";
    case TrackState::lost: return "lost";
    }
    return "?";
}

Status validate(const TrackingParams& p) noexcept {
    const auto positive = [](double v) { return v > 0.0 && std::isfinite(v); };
    const auto fraction = [](double v) { return v >= 0.0 && v <= 1.0; };
    if (p.correction_points <= p.control_points || p.correction_points > kMaxCorrectionPoints)
        return fail(Errc::invalid_argument, "correction_points must exceed control_points and be at most 1024");
    if (p.control_points < 4 || p.control_points > recon::kThreadControlPoints)
        return fail(Errc::invalid_argument, "control_points must be 4..32");
    if (!(p.smoothing >= 0.0) || !std::isfinite(p.smoothing)) return fail(Errc::invalid_argument, "smoothing must be >= 0");
    if (p.iterations < 1 || p.iterations > 10) return fail(Errc::invalid_argument, "iterations must be 1..10");
    if (p.probability_threshold < 1 || p.probability_threshold > 255)
        return fail(Errc::invalid_argument, "probability_threshold must be 1..255");
    if (!positive(p.mask_gate_px)) return fail(Errc::invalid_argument, "mask_gate_px must be > 0");
    if (!positive(p.trace_gate_px)) return fail(Errc::invalid_argument, "trace_gate_px must be > 0");
    if (!(p.roi_margin_px >= 0.0) || !std::isfinite(p.roi_margin_px)) return fail(Errc::invalid_argument, "roi_margin_px must be >= 0");
    if (!positive(p.support_radius_px)) return fail(Errc::invalid_argument, "support_radius_px must be > 0");
    if (!positive(p.max_mean_mask_distance_px)) return fail(Errc::invalid_argument, "loss.max_mean_mask_distance_px must be > 0");
    if (!fraction(p.min_mask_support)) return fail(Errc::invalid_argument, "loss.min_mask_support must be in [0, 1]");
    if (!fraction(p.min_trace_agreement)) return fail(Errc::invalid_argument, "loss.min_trace_agreement must be in [0, 1]");
    if (!positive(p.trace_agreement_px)) return fail(Errc::invalid_argument, "loss.trace_agreement_px must be > 0");
    if (p.max_trace_failures < 0) return fail(Errc::invalid_argument, "loss.max_trace_failures must be >= 0");
    if (!positive(p.max_length_change) || !(p.max_length_change <= 1.0))
        return fail(Errc::invalid_argument, "loss.max_length_change must be in (0, 1]");
    if (!fraction(p.retry_min_mask_support)) return fail(Errc::invalid_argument, "retry.min_mask_support must be in [0, 1]");
    if (!fraction(p.retry_min_trace_agreement)) return fail(Errc::invalid_argument, "retry.min_trace_agreement must be in [0, 1]");
    if (!positive(p.retry_max_length_change) || !(p.retry_max_length_change <= 1.0))
        return fail(Errc::invalid_argument, "retry.max_length_change must be in (0, 1]");
    if (!positive(p.reference_width_px)) return fail(Errc::invalid_argument, "scale.reference_width_px must be > 0");
    return {};
}

struct ThreadTracker::Workspace {
    Workspace(const RectifiedStereo& s, const recon::ReconstructionParams& r) : stereo(s), reconstruction(r) {}
    RectifiedStereo stereo;
    recon::ReconstructionParams reconstruction;
    std::unique_ptr<recon::StereoThreadTracing> tracing;
    std::unique_ptr<FixedParameterFit> fit;
    std::unique_ptr<NearestPixelMap> mask[2];
    TraceFitter fitter;
    recon::ThreadCurve2d trace_curve[2];
    MeasuredPolyline<kTraceTableSamples> trace_table[2];
    bool trace_reversed[2] = {false, false};

    recon::ThreadCurve3d curve; ///< the tracked model (knots of `fit`)
    recon::ThreadCurve3d curve_before; ///< the model before this frame's update (the mask term's retry starts there)
    double length = 0.0;        ///< its length through the correction points, after the last update or fresh start
    bool tracking = false;
    int trace_failures = 0;

    std::array<Eigen::Vector3d, kMaxCorrectionPoints> points{};
    std::array<Eigen::Vector3d, kMaxCorrectionPoints> targets{};
    std::array<bool, kMaxCorrectionPoints> projected{};
    MeasuredPolyline<kMaxCorrectionPoints> projection[2];
    recon::ThreadModel fresh;
    int width = 0;
    int height = 0;

    int n() const noexcept { return fit->samples(); }

    /// Projects the current model at the correction points into both
    /// images; false when no point is in front of the cameras.
    bool project_model() noexcept {
        fit->evaluate(curve, std::span<Eigen::Vector3d>(points.data(), static_cast<std::size_t>(n())));
        int in_front = 0;
        for (int c = 0; c < 2; ++c) projection[c].count = n();
        for (int i = 0; i < n(); ++i) {
            const auto px = stereo.project(points[static_cast<std::size_t>(i)]);
            projected[static_cast<std::size_t>(i)] = px.has_value();
            // A point behind the cameras keeps its neighbour's pixel so the
            // polylines stay usable; it gets no correction.
            const Eigen::Vector2d l = px ? px->left : (i > 0 ? projection[0].points[static_cast<std::size_t>(i - 1)] : Eigen::Vector2d::Zero());
            const Eigen::Vector2d r = px ? px->right : (i > 0 ? projection[1].points[static_cast<std::size_t>(i - 1)] : Eigen::Vector2d::Zero());
            projection[0].points[static_cast<std::size_t>(i)] = l;
            projection[1].points[static_cast<std::size_t>(i)] = r;
            in_front += px ? 1 : 0;
        }
        projection[0].measure();
        projection[1].measure();
        return in_front > 0;
    }

    /// Fits the 2D NURBS of one image's trace and tabulates it by length.
    bool tabulate_trace(int c, std::span<const Eigen::Vector2d> trace, int control_points) noexcept {
        trace_table[c].count = 0;
        nurbs::FitOptions options;
        options.num_control_points = control_points;
        options.smoothing = reconstruction.smoothing;
        options.knot_turn_weight = reconstruction.knot_turn_weight;
        if (!fitter.fit(trace, options, trace_curve[c])) return false;
        const recon::ThreadCurve2d& s = trace_curve[c];
        for (int k = 0; k < kTraceTableSamples; ++k) {
            const double u = s.u_min() + (s.u_max() - s.u_min()) * k / (kTraceTableSamples - 1);
            trace_table[c].points[static_cast<std::size_t>(k)] = s.point(u);
        }
        trace_table[c].count = kTraceTableSamples;
        trace_table[c].measure();
        return trace_table[c].length() > 0.0;
    }

    /// Runs the trace's parameter the way the projected model runs: the
    /// direction whose points lie nearer the model's at the same fractions.
    void orient_trace(int c) noexcept {
        double same = 0.0, reversed = 0.0;
        constexpr int kProbes = 21;
        for (int k = 0; k < kProbes; ++k) {
            const double s = static_cast<double>(k) / (kProbes - 1);
            const Eigen::Vector2d m = projection[c].at_fraction(s);
            same += (trace_table[c].at_fraction(s) - m).norm();
            reversed += (trace_table[c].at_fraction(1.0 - s) - m).norm();
        }
        trace_reversed[c] = reversed < same;
    }

    Eigen::Vector2d trace_at(int c, double s) const noexcept {
        return trace_table[c].at_fraction(trace_reversed[c] ? 1.0 - s : s);
    }

    /// The component of `v` across the projected model at point i of image c.
    Eigen::Vector2d across(int c, int i, const Eigen::Vector2d& v) const noexcept {
        const auto& pts = projection[c].points;
        const int a = std::max(i - 1, 0);
        const int b = std::min(i + 1, n() - 1);
        const Eigen::Vector2d tangent = pts[static_cast<std::size_t>(b)] - pts[static_cast<std::size_t>(a)];
        const double len = tangent.norm();
        if (!(len > 1e-9)) return v;
        const Eigen::Vector2d normal(-tangent.y() / len, tangent.x() / len);
        return normal.dot(v) * normal;
    }

    /// The 3D shift along the model at point i that best explains the
    /// image offsets `dl`, `dr` along the projected thread (least squares
    /// over both images).
    Eigen::Vector3d along(int i, const Eigen::Vector2d& dl, const Eigen::Vector2d& dr) const noexcept {
        const auto a = static_cast<std::size_t>(std::max(i - 1, 0));
        const auto b = static_cast<std::size_t>(std::min(i + 1, n() - 1));
        const Eigen::Vector2d tl = projection[0].points[b] - projection[0].points[a];
        const Eigen::Vector2d tr = projection[1].points[b] - projection[1].points[a];
        const double norm = tl.squaredNorm() + tr.squaredNorm();
        if (!(norm > 1e-12)) return Eigen::Vector3d::Zero();
        return (dl.dot(tl) + dr.dot(tr)) / norm * (points[b] - points[a]);
    }

    bool triangulate(const Eigen::Vector2d& l, const Eigen::Vector2d& r, Eigen::Vector3d& out) const noexcept {
        const auto t = stereo.triangulate(RectifiedMatch{l.x(), 0.5 * (l.y() + r.y()), r.x()});
        if (!t) return false;
        out = t->point;
        return true;
    }

    /// One correction of every point and one least-squares update; returns
    /// the mean |3D correction| (0 when no point was corrected).
    double correct_and_update(CorrectionMode mode, bool traced, double mask_gate, double trace_gate) noexcept {
        const bool use_mask = mode == CorrectionMode::mask || mode == CorrectionMode::full;
        const bool use_trace = traced && (mode == CorrectionMode::trace || mode == CorrectionMode::full);
        double total = 0.0;
        int corrected = 0;
        for (int i = 0; i < n(); ++i) {
            const auto ui = static_cast<std::size_t>(i);
            const Eigen::Vector3d& P = points[ui];
            targets[ui] = P;
            if (!projected[ui]) continue;
            const Eigen::Vector2d& pl = projection[0].points[ui];
            const Eigen::Vector2d& pr = projection[1].points[ui];
            Eigen::Vector3d sum = Eigen::Vector3d::Zero();
            int terms = 0;
            Eigen::Vector3d X;
            if (use_mask) {
                const NearestPixel nl = mask[0]->nearest(pl.x(), pl.y());
                const NearestPixel nr = mask[1]->nearest(pr.x(), pr.y());
                // Only the component across the projected thread: along it the
                // nearest pixel says nothing (the mask is the same all along),
                // and the two images' along-thread offsets differ, which would
                // turn into a false disparity.
                if (nl.found && nr.found && nl.distance_px <= mask_gate && nr.distance_px <= mask_gate &&
                    triangulate(pl + across(0, i, nl.pixel - pl), pr + across(1, i, nr.pixel - pr), X)) {
                    sum += X - P;
                    ++terms;
                }
            }
            if (use_trace) {
                const double sl = projection[0].length() > 0.0 ? projection[0].cumulative[ui] / projection[0].length() : 0.0;
                const double sr = projection[1].length() > 0.0 ? projection[1].cumulative[ui] / projection[1].length() : 0.0;
                const Eigen::Vector2d tl = trace_at(0, sl);
                const Eigen::Vector2d tr = trace_at(1, sr);
                // Across the thread, each image's offset is triangulated (as
                // the mask term's); along it, the two images' offsets are one
                // shift along the 3D thread, so that traces that end at
                // slightly different places in the two images do not turn
                // into a false disparity.
                if ((tl - pl).norm() <= trace_gate && (tr - pr).norm() <= trace_gate &&
                    triangulate(pl + across(0, i, tl - pl), pr + across(1, i, tr - pr), X)) {
                    sum += X - P + along(i, tl - pl, tr - pr);
                    ++terms;
                }
            }
            if (terms == 0) continue;
            const Eigen::Vector3d c = sum / terms;
            targets[ui] = P + c;
            total += c.norm();
            ++corrected;
        }
        (void)fit->update(std::span<const Eigen::Vector3d>(targets.data(), static_cast<std::size_t>(n())), curve);
        return corrected > 0 ? total / corrected : 0.0;
    }

    /// Re-spreads the model's points to uniform 3D arc length and refits,
    /// so that t stays the normalized arc length.
    void respread() noexcept {
        fit->evaluate(curve, std::span<Eigen::Vector3d>(points.data(), static_cast<std::size_t>(n())));
        std::array<double, kMaxCorrectionPoints>& cum = scratch_length;
        double s = 0.0;
        for (int i = 0; i < n(); ++i) {
            if (i > 0) s += (points[static_cast<std::size_t>(i)] - points[static_cast<std::size_t>(i - 1)]).norm();
            cum[static_cast<std::size_t>(i)] = s;
        }
        length = s;
        if (!(s > 0.0)) return;
        int seg = 1;
        for (int j = 0; j < n(); ++j) {
            const double target = s * j / (n() - 1);
            while (seg < n() - 1 && cum[static_cast<std::size_t>(seg)] < target) ++seg;
            const double a0 = cum[static_cast<std::size_t>(seg - 1)];
            const double a1 = cum[static_cast<std::size_t>(seg)];
            const double a = a1 > a0 ? std::clamp((target - a0) / (a1 - a0), 0.0, 1.0) : 0.0;
            targets[static_cast<std::size_t>(j)] =
                points[static_cast<std::size_t>(seg - 1)] + a * (points[static_cast<std::size_t>(seg)] - points[static_cast<std::size_t>(seg - 1)]);
        }
        (void)fit->update(std::span<const Eigen::Vector3d>(targets.data(), static_cast<std::size_t>(n())), curve);
    }
    std::array<double, kMaxCorrectionPoints> scratch_length{};

    // observe() -> update():
    TrackingReport pending{};
    bool observation_lost = false; ///< the model could not be projected, or a map was unusable
    bool traces_tabulated = false; ///< both traces were tabulated
    /// Copies of the last observed maps, for a fresh reconstruction in
    /// update() (the caller's maps need not outlive observe()); an empty
    /// view where a map was not gray8 of the tracker's size.
    std::array<ImageBuffer, 2> map_copy;
    std::array<ImageView, 2> map_view{};

    /// The tracked model from a fresh reconstruction (head end first).
    bool start_from(const recon::ThreadModel& model) noexcept {
        for (int i = 0; i < n(); ++i)
            targets[static_cast<std::size_t>(i)] = model.arc_length.point_at_arclength(model.curve, fit->parameter(i));
        if (!fit->update(std::span<const Eigen::Vector3d>(targets.data(), static_cast<std::size_t>(n())), curve)) return false;
        fit->evaluate(curve, std::span<Eigen::Vector3d>(points.data(), static_cast<std::size_t>(n())));
        length = 0.0;
        for (int i = 1; i < n(); ++i)
            length += (points[static_cast<std::size_t>(i)] - points[static_cast<std::size_t>(i - 1)]).norm();
        tracking = true;
        trace_failures = 0;
        return true;
    }
};

ThreadTracker::~ThreadTracker() = default;

Result<std::unique_ptr<ThreadTracker>> ThreadTracker::create(const RectifiedStereo& stereo, const trace::TracerParams& tracer,
                                                             const recon::ReconstructionParams& reconstruction,
                                                             const TrackingParams& tracking, int width, int height,
                                                             const std::optional<Eigen::Matrix4d>& T_world_camera) {
    if (Status s = validate(tracking); !s) return Unexpected<Error>{s.error()};
    auto tracing = recon::StereoThreadTracing::create(stereo, tracer, reconstruction, width, height, T_world_camera);
    if (!tracing) return Unexpected<Error>{tracing.error()};
    auto fit = FixedParameterFit::create(tracking.control_points, tracking.correction_points, tracking.smoothing);
    if (!fit) return Unexpected<Error>{fit.error()};
    if (width <= 0 || height <= 0) return fail(Errc::invalid_argument, "tracking: image size must be positive");
    std::unique_ptr<ThreadTracker> t(new ThreadTracker());
    t->params_ = tracking;
    // Pixel quantities follow the image, as the tracer's do.
    const double scale = width / tracking.reference_width_px;
    for (double* px : {&t->params_.mask_gate_px, &t->params_.trace_gate_px, &t->params_.roi_margin_px,
                       &t->params_.support_radius_px, &t->params_.max_mean_mask_distance_px, &t->params_.trace_agreement_px})
        *px *= scale;
    t->params_.reference_width_px = width;
    t->ws_ = std::make_unique<Workspace>(stereo, reconstruction);
    Workspace& ws = *t->ws_;
    ws.tracing = std::move(*tracing);
    ws.fit = std::move(*fit);
    for (auto& m : ws.mask) {
        auto made = NearestPixelMap::create(width, height);
        if (!made) return Unexpected<Error>{made.error()};
        m = std::move(*made);
    }
    ws.width = width;
    ws.height = height;
    for (ImageBuffer& copy : ws.map_copy) copy = ImageBuffer(width, height, PixelFormat::gray8);
    return t;
}

bool ThreadTracker::tracking() const noexcept { return ws_->tracking; }

void ThreadTracker::reset() noexcept {
    ws_->tracking = false;
    ws_->trace_failures = 0;
}

std::span<const Eigen::Vector2d> ThreadTracker::left_trace() const noexcept { return ws_->tracing->left_trace(); }
std::span<const Eigen::Vector2d> ThreadTracker::right_trace() const noexcept { return ws_->tracing->right_trace(); }

int ThreadTracker::predicted(std::span<float> left_xy, std::span<float> right_xy) const noexcept {
    Workspace& ws = *ws_;
    if (!ws.tracking || !ws.project_model()) return 0;
    const int count = std::min<int>(ws.n(), static_cast<int>(std::min(left_xy.size(), right_xy.size()) / 2));
    for (int i = 0; i < count; ++i)
        for (int c = 0; c < 2; ++c) {
            std::span<float> xy = c == 0 ? left_xy : right_xy;
            const Eigen::Vector2d& p = ws.projection[c].points[static_cast<std::size_t>(i)];
            xy[static_cast<std::size_t>(2 * i)] = static_cast<float>(p.x());
            xy[static_cast<std::size_t>(2 * i + 1)] = static_cast<float>(p.y());
        }
    return count;
}

TrackingReport ThreadTracker::step(ImageView left_probability, ImageView right_probability, recon::ThreadModel& model) noexcept {
    observe(left_probability, right_probability);
    return update(model);
}

void ThreadTracker::observe(ImageView left_probability, ImageView right_probability) noexcept {
    Workspace& ws = *ws_;
    const TrackingParams& p = params_;
    TrackingReport& report = ws.pending;
    report = TrackingReport{};
    ws.observation_lost = false;
    ws.traces_tabulated = false;
    if (p.mode == CorrectionMode::none) ws.tracking = false;
    report.tracing = ws.tracing->trace_images(left_probability, right_probability);
    for (int c = 0; c < 2; ++c) {
        const ImageView& map = c == 0 ? left_probability : right_probability;
        ws.map_view[static_cast<std::size_t>(c)] = {};
        if (map.format != PixelFormat::gray8 || map.width != ws.width || map.height != ws.height || map.data == nullptr)
            continue;
        const ImageView copy = ws.map_copy[static_cast<std::size_t>(c)].view();
        for (int y = 0; y < ws.height; ++y) std::memcpy(copy.row(y), map.row(y), static_cast<std::size_t>(ws.width));
        ws.map_view[static_cast<std::size_t>(c)] = copy;
    }
    report.traced = report.tracing.failed_stage[0] == '\0';
    if (!ws.tracking) return;
    ws.trace_failures = report.traced ? 0 : ws.trace_failures + 1;
    report.trace_failures = ws.trace_failures;
    bool lost = !ws.project_model();
    if (lost) set_reason(report, "the model is behind the cameras");
    // The distance transforms: once per image, over the projection's box.
    for (int c = 0; c < 2 && !lost; ++c) {
        const MeasuredPolyline<kMaxCorrectionPoints>& pr = ws.projection[c];
        double x0 = pr.points[0].x(), x1 = x0, y0 = pr.points[0].y(), y1 = y0;
        for (int i = 1; i < pr.count; ++i) {
            x0 = std::min(x0, pr.points[static_cast<std::size_t>(i)].x());
            x1 = std::max(x1, pr.points[static_cast<std::size_t>(i)].x());
            y0 = std::min(y0, pr.points[static_cast<std::size_t>(i)].y());
            y1 = std::max(y1, pr.points[static_cast<std::size_t>(i)].y());
        }
        const double m = p.roi_margin_px;
        const auto clampi = [](double v, int hi) { return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(hi))); };
        const PixelRect box{clampi(std::floor(x0 - m), ws.width), clampi(std::floor(y0 - m), ws.height),
                           clampi(std::ceil(x1 + m) + 1, ws.width), clampi(std::ceil(y1 + m) + 1, ws.height)};
        if (!ws.mask[c]->compute(c == 0 ? left_probability : right_probability, p.probability_threshold, box)) {
            set_reason(report, "the detection map is unusable");
            lost = true;
        }
    }
    bool traced = report.traced;
    if (traced && !lost) {
        traced = ws.tabulate_trace(0, ws.tracing->left_trace(), p.control_points) &&
                 ws.tabulate_trace(1, ws.tracing->right_trace(), p.control_points);
        if (traced) {
            ws.orient_trace(0);
            ws.orient_trace(1);
        }
    }
    ws.observation_lost = lost;
    ws.traces_tabulated = traced;
}

TrackingReport ThreadTracker::update(recon::ThreadModel& model) noexcept {
    Workspace& ws = *ws_;
    const TrackingParams& p = params_;
    TrackingReport report = ws.pending;

    // A fresh 3D tracing of this frame's traces: the first model, or the
    // fallback when tracking is lost.
    const auto fresh_model = [&](TrackState success_state) {
        ws.tracking = false;
        ws.tracing->reconstruct_traces(report.tracing, ws.fresh, ws.map_view[0], ws.map_view[1]);
        if (report.tracing.failed_stage[0] != '\0' || !report.tracing.model.accepted) {
            const char* why = report.tracing.failed_stage[0] != '\0' ? report.tracing.error.reason : report.tracing.model.rejection;
            const std::size_t used = std::strlen(report.reason.data());
            std::snprintf(report.reason.data() + used, report.reason.size() - used, "%sfresh 3D tracing failed: %s",
                          used ? "; " : "", why);
            report.state = TrackState::lost;
            return;
        }
        if (!ws.start_from(ws.fresh)) {
            set_reason(report, "the fresh model could not be resampled");
            report.state = TrackState::lost;
            return;
        }
        report.state = success_state;
    };

    if (!ws.tracking) {
        if (!report.traced) {
            set_reason(report, "%s failed: %s", report.tracing.failed_stage, report.tracing.error.reason);
            report.state = TrackState::lost;
            return report;
        }
        fresh_model(TrackState::init);
    } else {
        // The corrections and the update in one mode, then the model's
        // quality against this frame, against the given bars; true when the
        // model holds.
        const double length_before = ws.length;
        const auto update_and_check = [&](CorrectionMode mode, bool traced, double min_support, double min_agreement,
                                          double max_length_change) {
            for (int it = 0; it < p.iterations; ++it) {
                if (it > 0) ws.project_model();
                report.mean_correction = ws.correct_and_update(mode, traced, p.mask_gate_px, p.trace_gate_px);
            }
            ws.respread();
            if (!ws.project_model()) {
                set_reason(report, "the model is behind the cameras");
                return false;
            }
            double distance = 0.0;
            int supported = 0;
            for (int i = 0; i < ws.n(); ++i) {
                const auto ui = static_cast<std::size_t>(i);
                double d[2];
                for (int c = 0; c < 2; ++c) {
                    const Eigen::Vector2d& q = ws.projection[c].points[ui];
                    const NearestPixel np = ws.mask[c]->nearest(q.x(), q.y());
                    d[c] = np.found && ws.projected[ui] ? std::min(np.distance_px, p.mask_gate_px) : p.mask_gate_px;
                }
                distance += d[0] + d[1];
                supported += d[0] <= p.support_radius_px && d[1] <= p.support_radius_px ? 1 : 0;
            }
            report.mean_mask_distance_px = distance / (2.0 * ws.n());
            report.mask_support = static_cast<double>(supported) / ws.n();
            report.trace_agreement = 0.0;
            if (ws.traces_tabulated) {
                int agreeing = 0;
                for (int c = 0; c < 2; ++c)
                    for (int k = 0; k < ws.n(); ++k) {
                        const Eigen::Vector2d q = ws.trace_table[c].at_fraction(static_cast<double>(k) / (ws.n() - 1));
                        // Search outwards from the segment at the same fraction:
                        // where the model agrees, the first few segments decide.
                        const MeasuredPolyline<kMaxCorrectionPoints>& pr = ws.projection[c];
                        const int segments = pr.count - 1;
                        const int start = std::clamp(k * segments / ws.n(), 0, segments - 1);
                        double best = 1e300;
                        for (int step = 0; step <= segments && best > p.trace_agreement_px; ++step) {
                            for (int side = 0; side < (step == 0 ? 1 : 2); ++side) {
                                const int i = side == 0 ? start + step : start - step;
                                if (i < 0 || i >= segments) continue;
                                best = std::min(best, geo::segment_distance(q, pr.points[static_cast<std::size_t>(i)],
                                                                       pr.points[static_cast<std::size_t>(i + 1)]));
                            }
                        }
                        agreeing += best <= p.trace_agreement_px ? 1 : 0;
                    }
                report.trace_agreement = static_cast<double>(agreeing) / (2.0 * ws.n());
            }
            if (report.mean_mask_distance_px > p.max_mean_mask_distance_px) {
                set_reason(report, "mean mask distance %.2f px > %.2f", report.mean_mask_distance_px, p.max_mean_mask_distance_px);
                return false;
            }
            if (report.mask_support < min_support) {
                set_reason(report, "mask support %.2f < %.2f", report.mask_support, min_support);
                return false;
            }
            if (ws.traces_tabulated && report.trace_agreement < min_agreement) {
                set_reason(report, "trace agreement %.2f < %.2f", report.trace_agreement, min_agreement);
                return false;
            }
            if (ws.trace_failures > p.max_trace_failures) {
                set_reason(report, "the tracer failed %d frames running", ws.trace_failures);
                return false;
            }
            if (!(std::abs(ws.length - length_before) <= max_length_change * length_before)) {
                set_reason(report, "the model's length changed from %.1f to %.1f", length_before, ws.length);
                return false;
            }
            return true;
        };

        bool lost = ws.observation_lost;
        if (!lost) {
            ws.curve_before = ws.curve;
            lost = !update_and_check(p.mode, ws.traces_tabulated, p.min_mask_support, p.min_trace_agreement,
                                     p.max_length_change);
            // Where strands lie closer than the trace gate (a loop, a hairpin,
            // a tail doubled back to the wound), the trace's point at the
            // model's arc fraction can sit on another strand, and on a
            // different one in each image: a false disparity that folds the
            // model. The mask term alone pulls each point only across its own
            // strand. So when the full update fails its checks, the mask term
            // from the same start gets its chance before the model is thrown
            // away for a fresh 3D tracing, but it must explain the frame
            // better than the full update has to (retry.* bars): where the
            // trace shows thread the model misses (the thread grew into view)
            // or the model has drifted from a strand at a crossing, the fresh
            // tracing is right. Bounded: at most twice one update's iterations.
            if (lost && p.mode == CorrectionMode::full && p.retry_with_mask_term && ws.traces_tabulated) {
                const std::array<char, 128> full_failure = report.reason;
                ws.curve = ws.curve_before;
                ws.length = length_before;
                ws.project_model();
                if (update_and_check(CorrectionMode::mask, false, p.retry_min_mask_support, p.retry_min_trace_agreement,
                                     p.retry_max_length_change)) {
                    lost = false;
                    report.held_by_mask = true;
                    std::snprintf(report.reason.data(), report.reason.size(), "full update: %.80s; the mask term held",
                                  full_failure.data());
                } else {
                    const std::array<char, 128> mask_failure = report.reason;
                    std::snprintf(report.reason.data(), report.reason.size(), "%.56s; mask term: %.56s",
                                  full_failure.data(), mask_failure.data());
                }
            }
        }
        if (!lost) {
            report.state = TrackState::tracked;
        } else if (report.traced) {
            fresh_model(TrackState::reinit);
        } else {
            ws.tracking = false;
            const std::size_t used = std::strlen(report.reason.data());
            std::snprintf(report.reason.data() + used, report.reason.size() - used, "; %s failed: %s",
                          report.tracing.failed_stage, report.tracing.error.reason);
            report.state = TrackState::lost;
        }
    }
    if (!report.has_model()) return report;
    model.curve = ws.curve;
    if (!model.arc_length.build(model.curve)) {
        ws.tracking = false;
        set_reason(report, "the model has no length");
        report.state = TrackState::lost;
        return report;
    }
    if (report.state == TrackState::tracked) {
        model.left = ws.trace_curve[0];
        model.right = ws.trace_curve[1];
    } else {
        model.left = ws.fresh.left;
        model.right = ws.fresh.right;
    }
    return report;
}

} // namespace sb::track
