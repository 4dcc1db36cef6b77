#include "suturebox/reconstruction/thread_reconstructor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "suturebox/nurbs/closest_point.hpp"
#include "suturebox/nurbs/fit.hpp"

namespace sb::recon {

namespace {
using TraceFitter = nurbs::CurveFitter2d<kThreadControlPoints, kMaxTracePoints>;

// The disparity profile (disparity_profile below).
constexpr int kProfileCandidates = 6;    // row crossings kept per left sample
constexpr int kProfileWindow = 40;       // samples with candidates a transition may skip
constexpr double kProfileSigmaPx = 1.0;  // disparity change per sample, 1 sigma
constexpr double kProfileJumpPx = 2.0;   // continuity: |dd| <= jump + jump_slope * gap ...
constexpr double kProfileJumpSlopePx = 0.5;
constexpr double kProfileBreakCost = 12.0; // ... beyond it a break: the left trace switched strands
constexpr double kProfileSkipCost = 1.0;        // a steep sample with candidates left out
constexpr double kProfileSkipEmptyCost = 0.3;   // a steep sample without any
constexpr double kProfileMatchBonus = 0.5;      // a candidate within 1 px of the parameter match
constexpr double kProfileMatchAgreePx = 1.0;
constexpr double kProfileMapCost = 0.25;        // a candidate from the other image's map only (not on its trace)
constexpr double kProfileMapSeparationPx = 1.5; // a map crossing this near a trace crossing is that one
constexpr int kProfileMapMaxRunPx = 12;         // a longer run of thread pixels along the row is no crossing
constexpr double kMapSearchRadiusPx = 3.0;      // the reprojection check's search of the maps
constexpr double kBaseSwitchGain = 1.1;         // the right trace is the base when its model explains 10% more of the maps
constexpr double kSupportPx = 2.0;              // a projected model sample this near a map's thread is explained
constexpr double kObservedPx = 2.0;             // a spline sample this near its own map's thread was seen there
constexpr int kRepeatGapSamples = 5;            // ... unless an earlier sample (this many back or more) was as near it

struct ProfileNode {
    double disparity = 0.0; // l.x - r.x
    double cost = 0.0;
    int back_sample = -1;
    int back_candidate = -1;
};

} // namespace

struct ThreadReconstructor::Workspace {
    TraceFitter fitter2d;
    nurbs::CurveFitter3d<kThreadControlPoints, kMaxSplineSamples> fitter3d;
    ThreadArcLength2d left_arc;
    ThreadArcLength2d right_arc;
    nurbs::Projector<ThreadCurve2d> left_projector;
    nurbs::Projector<ThreadCurve2d> right_projector;
    std::array<SplineSample2d, kMaxSplineSamples> left_samples{};
    std::array<SplineSample2d, kMaxSplineSamples> right_samples{};
    std::array<SplineSample2d, kMaxSplineSamples> aligned_left{};
    std::vector<std::uint8_t> align_back;  // trace_samples^2, sized at create()
    std::vector<double> align_score;       // 2 (trace_samples + 1)
    std::array<StereoMatch, kMaxSplineSamples> matches{};
    std::array<double, kMaxSplineSamples> raw_offsets{};
    std::array<double, kMaxSplineSamples> right_offsets{};
    std::array<Eigen::Vector3d, kMaxSplineSamples> points{};
    std::array<double, kMaxSplineSamples> disparities{};
    std::array<int, kMaxSplineSamples> point_left{};         // left sample of each point
    std::array<int, kMaxSplineSamples> point_right{};        // right sample of each match's point
    std::array<double, kMaxSplineSamples> sample_prior_right{};     // per right sample: the match's disparity
    std::array<double, kMaxSplineSamples> sample_disparity_right{}; // per right sample: the profile's
    std::array<Eigen::Vector3d, kMaxSplineSamples> points_alt{};     // the right-based profile's points
    ThreadCurve3d alt_curve{};                                      // scratch fit for choosing the base
    std::array<std::array<Eigen::Vector2d, kMaxSplineSamples>, 2> projected{}; // its projections (left, right)
    ThreadArcLength3d alt_arc{};
    std::array<Eigen::Vector3d, kMaxSplineSamples> filled{}; // points with the holes filled
    std::array<double, kMaxSplineSamples> sample_prior{};     // per left sample: the match's disparity (NaN: none)
    std::array<double, kMaxSplineSamples> sample_disparity{}; // per left sample: the profile's (NaN: none)
    std::array<ProfileNode, kMaxSplineSamples * kProfileCandidates> profile{};
    std::array<int, kMaxSplineSamples> profile_counts{};
    std::array<double, kMaxSplineSamples + 1> skip_prefix{};
    std::array<std::uint8_t, kMaxSplineSamples> left_seen{};  // mark_seen of the left samples
    std::array<std::uint8_t, kMaxSplineSamples> right_seen{}; // and of the right ones
};

ThreadReconstructor::ThreadReconstructor(const RectifiedStereo& stereo, const ReconstructionParams& params)
    : stereo_(stereo), params_(params), ws_(std::make_unique<Workspace>()) {
    const auto m = static_cast<std::size_t>(params.trace_samples);
    ws_->align_back.assign(m * m, 0);
    ws_->align_score.assign(2 * (m + 1), 0.0);
    // Condition b of the matching follows the rig's actual geometry.
    params_.match.principal_offset_px = stereo.cx_left() - stereo.cx_right();
    params_.match.baseline_sign = stereo.baseline() > 0.0 ? 1.0 : -1.0;
}

ThreadReconstructor::~ThreadReconstructor() = default;

Result<std::unique_ptr<ThreadReconstructor>> ThreadReconstructor::create(const RectifiedStereo& stereo,
                                                                         const ReconstructionParams& params) {
    if (params.control_points < 4 || params.control_points > kThreadControlPoints)
        return fail(Errc::invalid_argument, "control_points must be in [4, 32]");
    if (params.trace_samples <= params.control_points || params.trace_samples > kMaxSplineSamples)
        return fail(Errc::invalid_argument, "trace_samples must exceed control_points and be at most 1024");
    if (!(params.smoothing >= 0.0) || !std::isfinite(params.smoothing))
        return fail(Errc::invalid_argument, "smoothing must be finite and >= 0");
    if (!(params.knot_turn_weight >= 0.0) || !std::isfinite(params.knot_turn_weight))
        return fail(Errc::invalid_argument, "knot_turn_weight must be finite and >= 0");
    if (!(params.match.alpha_px > 0.0) || !(params.match.beta > 0.0))
        return fail(Errc::invalid_argument, "match alpha and beta must be positive");
    if (!(params.max_mean_reprojection_error_px > 0.0) || !std::isfinite(params.max_mean_reprojection_error_px))
        return fail(Errc::invalid_argument, "reprojection bound must be positive and finite");
    if (!(params.min_match_fraction >= 0.0 && params.min_match_fraction <= 1.0))
        return fail(Errc::invalid_argument, "min_match_fraction must be in [0, 1]");
    if (!(params.match.max_alignment_shift >= 0.0 && params.match.max_alignment_shift <= 1.0))
        return fail(Errc::invalid_argument, "max_alignment_shift must be in [0, 1]");
    if (!(params.match.disparity_band > 0.0) || !std::isfinite(params.match.disparity_band))
        return fail(Errc::invalid_argument, "disparity_band must be positive and finite");
    return std::unique_ptr<ThreadReconstructor>(new ThreadReconstructor(stereo, params));
}

namespace {

/// Fits `trace` and samples the fit at uniform normalized arc length.
Status fit_and_sample(TraceFitter& fitter, std::span<const Eigen::Vector2d> trace, const nurbs::FitOptions& options,
                      ThreadCurve2d& curve, ThreadArcLength2d& arc, std::span<SplineSample2d> samples) noexcept {
    // The fitter refuses traces beyond kMaxTracePoints (capacity_exceeded).
    if (Status s = fitter.fit(trace, options, curve); !s) return s;
    if (Status s = arc.build(curve); !s) return s;
    const std::size_t m = samples.size();
    for (std::size_t i = 0; i < m; ++i) {
        const double t = i + 1 == m ? 1.0 : static_cast<double>(i) / static_cast<double>(m - 1);
        samples[i].t = t;
        samples[i].px = arc.point_at_arclength(curve, t);
    }
    return {};
}

/// Sub-sample epipolar refinement of one match (our addition to the paper's
/// matching, see docs/architecture.md): the parameter match (i, j) pairs
/// points at the same normalized arc length, but perspective foreshortens the
/// thread differently in the two views, so equal t is not quite the same
/// physical point, and the disparity error becomes a depth error. Where the
/// right spline crosses the left point's row steeply near j (within the beta
/// window), the crossing is the true epipolar correspondence: find it on the
/// sampled spline, then polish it with secant steps on the spline itself.
/// Returns the right spline's t there, or NaN where the thread runs along the
/// rows (pixel noise would move the crossing far along the thread).
/// Bounded: 2 * window samples and 3 evaluations.
constexpr double kMinRowCrossingSlope = 0.2; // |dv| / |ds| of ~11 degrees
constexpr double kCrossingSlackPx = 1.0;     // fit noise allowed on top of the expected move

/// Whether the sampled spline's segment a-b crosses `row` steeply enough for
/// the crossing to be a defined point (along the rows it is not).
bool crosses_row_steeply(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double row) noexcept {
    const Eigen::Vector2d seg = b - a;
    return std::abs(seg.y()) >= kMinRowCrossingSlope * seg.norm() && (a.y() <= row) != (b.y() <= row);
}

double refine_on_row(const ThreadCurve2d& curve, const ThreadArcLength2d& arc, std::span<const SplineSample2d> samples,
                     int j, double row, int window) noexcept {
    const int m = static_cast<int>(samples.size());
    const auto v = [&](int k) { return samples[static_cast<std::size_t>(k)].px.y() - row; };
    int best = -1;
    for (int d = 0; d <= window && best < 0; ++d) {
        for (const int k : {j - d, j + d - 1}) { // segments [k, k+1] nearest to j first
            if (k < 0 || k + 1 >= m) continue;
            if (crosses_row_steeply(samples[static_cast<std::size_t>(k)].px, samples[static_cast<std::size_t>(k + 1)].px, row)) {
                best = k;
                break;
            }
        }
    }
    if (best < 0) return std::numeric_limits<double>::quiet_NaN();
    double t0 = samples[static_cast<std::size_t>(best)].t, f0 = v(best);
    double t1 = samples[static_cast<std::size_t>(best + 1)].t, f1 = v(best + 1);
    double t = t0;
    for (int it = 0; it < 3 && f1 != f0; ++it) {
        t = std::clamp(t1 - f1 * (t1 - t0) / (f1 - f0), std::min(t0, t1), std::max(t0, t1));
        const double f = arc.point_at_arclength(curve, t).y() - row;
        if ((f <= 0.0) == (f0 <= 0.0)) { // keep the sign change bracketed
            t0 = t;
            f0 = f;
        } else {
            t1 = t;
            f1 = f;
        }
    }
    // A crossing much further along the thread than the rows at j disagree
    // by is a crossing of another wiggle, not this point's epipolar partner:
    // moving |dv| rows at slope |dv|/|ds| takes |dv| / slope pixels.
    const Eigen::Vector2d seg = samples[static_cast<std::size_t>(best + 1)].px - samples[static_cast<std::size_t>(best)].px;
    const double slope = std::abs(seg.y()) / seg.norm();
    const double expected_px = std::abs(v(j)) / slope;
    const double moved_px = std::abs(t - samples[static_cast<std::size_t>(j)].t) * arc.total_length();
    if (moved_px > 2.0 * expected_px + kCrossingSlackPx) return std::numeric_limits<double>::quiet_NaN();
    return t;
}

/// A crossing found on the wrong stretch of the thread (where it runs almost
/// along the rows, a crossing within the beta window can be many pixels
/// away) shows as an offset that disagrees with its neighbours'. Offsets
/// further than `tolerance` from the median of the refined offsets within
/// +-kMedianHalfWindow matches are dropped (set to NaN). Reads `raw`,
/// writes `kept`; bounded by the fixed window.
constexpr int kMedianHalfWindow = 6;
constexpr double kOffsetTolerancePx = 2.0;
// Disparity outliers: further from the running median of their neighbours
// than the larger of these (3 px; 8% of the thread's median disparity).
constexpr double kDisparityTolerancePx = 3.0;
constexpr double kDisparityToleranceFraction = 0.08;
// Holes in the matches up to this fraction of the trace are filled with
// interpolated disparity.
constexpr double kMaxFillFraction = 0.25;

void drop_outlier_offsets(std::span<const double> raw, std::span<double> kept, double tolerance) noexcept {
    const int n = static_cast<int>(raw.size());
    std::array<double, 2 * kMedianHalfWindow + 1> window{};
    for (int k = 0; k < n; ++k) {
        kept[static_cast<std::size_t>(k)] = raw[static_cast<std::size_t>(k)];
        if (std::isnan(raw[static_cast<std::size_t>(k)])) continue;
        std::size_t count = 0;
        for (int q = std::max(0, k - kMedianHalfWindow); q <= std::min(n - 1, k + kMedianHalfWindow); ++q)
            if (!std::isnan(raw[static_cast<std::size_t>(q)])) window[count++] = raw[static_cast<std::size_t>(q)];
        auto mid = window.begin() + static_cast<std::ptrdiff_t>(count / 2);
        std::nth_element(window.begin(), mid, window.begin() + static_cast<std::ptrdiff_t>(count));
        if (std::abs(raw[static_cast<std::size_t>(k)] - *mid) > tolerance)
            kept[static_cast<std::size_t>(k)] = std::numeric_limits<double>::quiet_NaN();
    }
}

/// Where no row crossing refined a match, its parameter offset from the plain
/// parameter match is interpolated from the refined neighbours (the
/// foreshortening difference between the views varies smoothly along the
/// thread); with no refined match at all, the parameter matches stand.
/// `offset[k]` is NaN for unrefined matches on entry, finite on exit.
void fill_offsets(std::span<double> offset) noexcept {
    const int n = static_cast<int>(offset.size());
    int prev = -1;
    for (int k = 0; k <= n; ++k) {
        if (k < n && std::isnan(offset[static_cast<std::size_t>(k)])) continue;
        // offsets (prev, k) are unknown: interpolate between prev and k
        for (int q = prev + 1; q < k; ++q) {
            double value = 0.0;
            if (prev >= 0 && k < n) {
                const double a = static_cast<double>(q - prev) / (k - prev);
                value = (1.0 - a) * offset[static_cast<std::size_t>(prev)] + a * offset[static_cast<std::size_t>(k)];
            } else if (prev >= 0) {
                value = offset[static_cast<std::size_t>(prev)];
            } else if (k < n) {
                value = offset[static_cast<std::size_t>(k)];
            }
            offset[static_cast<std::size_t>(q)] = value;
        }
        prev = k;
    }
}

/// Adds the other image's map crossings of row `base.y()` within the
/// disparity band to `cand` (up to kProfileCandidates in all): each run of
/// thread pixels along the row, at its probability-weighted centre, unless
/// a trace crossing is already there. `base_is_left`: the base sample is in
/// the left image and the map is the right one's (else the reverse).
void add_map_candidates(ImageView img, int threshold, bool base_is_left, const Eigen::Vector2d& base, double prior,
                        double band_lo, double band_hi, const StereoMatchParams& match, ProfileNode* cand,
                        int& n) noexcept {
    const long y = std::lround(base.y());
    if (y < 0 || y >= img.height) return;
    // signed_d = sign * (d - offset) in [lo, hi], d = x_left - x_right.
    const double d_a = match.principal_offset_px + match.baseline_sign * band_lo;
    const double d_b = match.principal_offset_px + match.baseline_sign * std::min(band_hi, 4.0 * img.width);
    const double d_min = std::min(d_a, d_b), d_max = std::max(d_a, d_b);
    // The other image's x of disparity d: base.x - d (base left) or base.x + d.
    const double x_lo = std::max(0.0, std::ceil(base_is_left ? base.x() - d_max : base.x() + d_min));
    const double x_hi = std::min(img.width - 1.0, std::floor(base_is_left ? base.x() - d_min : base.x() + d_max));
    if (x_hi < x_lo) return;
    const std::uint8_t* row = img.row(static_cast<int>(y));
    const auto thr = static_cast<std::uint8_t>(threshold);
    const int n_trace = n;
    for (int x = static_cast<int>(x_lo); x <= static_cast<int>(x_hi) && n < kProfileCandidates;) {
        if (row[x] < thr) {
            ++x;
            continue;
        }
        double sum_w = 0.0, sum_wx = 0.0;
        const int start = x;
        for (; x <= static_cast<int>(x_hi) && row[x] >= thr; ++x) {
            sum_w += row[x];
            sum_wx += static_cast<double>(row[x]) * x;
        }
        if (x - start > kProfileMapMaxRunPx) continue;
        const double xc = sum_wx / sum_w;
        const double d = base_is_left ? base.x() - xc : xc - base.x();
        bool known = false;
        for (int c = 0; c < n_trace && !known; ++c) known = std::abs(cand[c].disparity - d) <= kProfileMapSeparationPx;
        if (known) continue;
        const double unary = !std::isnan(prior) && std::abs(d - prior) <= kProfileMatchAgreePx ? -kProfileMatchBonus : kProfileMapCost;
        cand[n++] = ProfileNode{d, unary, -1, -1};
    }
}

/// Calls `visit(squared distance)` for each thread pixel (centre) of the
/// map within `radius` of `p` (a finite point, a map not empty), row by row,
/// until it returns true; returns whether one did.
template <class Visit>
bool visit_thread_pixels(ImageView img, int threshold, const Eigen::Vector2d& p, double radius, Visit visit) noexcept {
    const auto thr = static_cast<std::uint8_t>(threshold);
    const int x0 = static_cast<int>(std::max(0.0, std::ceil(p.x() - radius)));
    const int x1 = static_cast<int>(std::min(img.width - 1.0, std::floor(p.x() + radius)));
    const int y0 = static_cast<int>(std::max(0.0, std::ceil(p.y() - radius)));
    const int y1 = static_cast<int>(std::min(img.height - 1.0, std::floor(p.y() + radius)));
    for (int y = y0; y <= y1; ++y) {
        const std::uint8_t* row = img.row(y);
        for (int x = x0; x <= x1; ++x)
            if (row[x] >= thr && visit((Eigen::Vector2d(x, y) - p).squaredNorm())) return true;
    }
    return false;
}

/// Distance from `p` to the nearest thread pixel (centre) of the map within
/// kMapSearchRadiusPx; infinity if none.
double map_distance(ImageView img, int threshold, const Eigen::Vector2d& p) noexcept {
    double best2 = std::numeric_limits<double>::infinity();
    if (img.empty() || !p.allFinite()) return best2;
    visit_thread_pixels(img, threshold, p, kMapSearchRadiusPx, [&best2](double d2) {
        best2 = std::min(best2, d2);
        return false;
    });
    return std::sqrt(best2);
}

/// Whether the map has a thread pixel (centre) within kObservedPx of `p`,
/// or there is no map: map_distance(...) <= kObservedPx, stopping at the
/// first such pixel (the profile asks for every row crossing).
bool seen_in(ImageView img, int threshold, const Eigen::Vector2d& p) noexcept {
    if (img.empty()) return true;
    if (!p.allFinite()) return false;
    return visit_thread_pixels(img, threshold, p, kObservedPx, [](double d2) { return d2 <= kObservedPx * kObservedPx; });
}

/// Per spline sample: seen_in its own image's map (1) or on a bridge over no
/// thread (0).
void mark_seen(std::span<const SplineSample2d> samples, ImageView map, int threshold, std::span<std::uint8_t> seen) noexcept {
    for (std::size_t i = 0; i < samples.size(); ++i) seen[i] = seen_in(map, threshold, samples[i].px) ? 1 : 0;
}

/// The disparity profile along one trace, the base (our addition,
/// docs/reconstruction.md). Where the two traces order a stretch of the
/// thread differently (a loop traced in another order, a crossing or a gap
/// bridged the other way), the monotone parameter matching pairs it with the
/// wrong strand or not at all; where the thread runs along the rows, equal
/// parameters slide along it and give no depth. Rectified geometry needs no
/// order: wherever the left thread crosses rows steeply, its partner is one
/// of the places where the right spline crosses the same row. Of those
/// candidates a dynamic programme over the left samples picks, per sample,
/// the one that keeps disparity continuous along the thread (depth is),
/// preferring the parameter matches' own disparities, skipping samples
/// whose candidates all break continuity (occluded in the right view), and
/// breaking the chain only where a long stretch on both sides pays for it
/// (the left trace went on along another strand at a crossing: depth does
/// jump there).
/// Samples along the rows get the disparity interpolated between their
/// steep neighbours. Bounded: m x kProfileWindow x kProfileCandidates^2.
/// Described for the left trace as the base; with `base_is_left` false the
/// roles swap (the left spline's crossings of each right row), and the
/// disparity stays x_left - x_right. `other_map`, when not empty, adds its
/// row crossings (add_map_candidates).
/// Fills `disparity[i]` (NaN where none) for the m base samples; `prior[i]`
/// is the parameter match's disparity (NaN: none). Returns the number of
/// samples given a disparity by a row crossing (the rest are interpolated).
/// The maps say where each image saw thread: a point of either spline
/// further than kObservedPx from its own map's thread lies on a bridge the
/// tracer drew across a gap (an occluder, a stretch the detector missed),
/// not on the thread, and its row crossings are no correspondences: a base
/// sample there (`base_seen`, mark_seen) takes no candidate (its disparity
/// is interpolated like a sample along the rows), and the other spline's
/// crossing there (seen_in `other_own_map`, the other image's map) is none
/// (tiers-300008 frame 1, gt masks: the left trace bridged 98 px under the
/// tool, and the bridge's crossings with the right thread's other strands
/// made the depth wander 30 mm).
int disparity_profile(std::span<const SplineSample2d> base, std::span<const SplineSample2d> other, bool base_is_left,
                      std::span<const double> prior, double band_lo, double band_hi, const StereoMatchParams& match,
                      ImageView other_map, int map_threshold, std::span<const std::uint8_t> base_seen,
                      ImageView other_own_map, int max_fill, std::span<ProfileNode> nodes,
                      std::span<int> counts, std::span<double> skip_prefix, std::span<double> disparity) noexcept {
    const int m = static_cast<int>(base.size());
    // Candidates: the other spline's steep crossings of each steep base row.
    for (int i = 0; i < m; ++i) {
        int& n = counts[static_cast<std::size_t>(i)];
        n = 0;
        const Eigen::Vector2d tangent = base[static_cast<std::size_t>(std::min(m - 1, i + 1))].px -
                                        base[static_cast<std::size_t>(std::max(0, i - 1))].px;
        const bool steep = std::abs(tangent.y()) >= kMinRowCrossingSlope * tangent.norm();
        skip_prefix[static_cast<std::size_t>(i + 1)] = skip_prefix[static_cast<std::size_t>(i)];
        if (!steep) continue;
        const Eigen::Vector2d& l = base[static_cast<std::size_t>(i)].px;
        if (base_seen[static_cast<std::size_t>(i)] == 0) {
            skip_prefix[static_cast<std::size_t>(i + 1)] += kProfileSkipEmptyCost;
            continue;
        }
        const double p = prior[static_cast<std::size_t>(i)];
        ProfileNode* cand = &nodes[static_cast<std::size_t>(i) * kProfileCandidates];
        for (std::size_t k = 0; k + 1 < other.size(); ++k) {
            const Eigen::Vector2d& a = other[k].px;
            const Eigen::Vector2d& b = other[k + 1].px;
            if (!crosses_row_steeply(a, b, l.y())) continue;
            const Eigen::Vector2d seg = b - a;
            const double x_other = a.x() + (l.y() - a.y()) / seg.y() * seg.x();
            const double d = base_is_left ? l.x() - x_other : x_other - l.x();
            const double signed_d = match.baseline_sign * (d - match.principal_offset_px);
            if (signed_d < band_lo || signed_d > band_hi) continue;
            if (!seen_in(other_own_map, map_threshold, Eigen::Vector2d(x_other, l.y()))) continue;
            const double unary = !std::isnan(p) && std::abs(d - p) <= kProfileMatchAgreePx ? -kProfileMatchBonus : 0.0;
            if (n < kProfileCandidates) {
                cand[n++] = ProfileNode{d, unary, -1, -1};
                continue;
            }
            // Full: keep the candidates nearest to the prior (or the first found).
            if (std::isnan(p)) continue;
            int worst = 0;
            for (int c = 1; c < n; ++c)
                if (std::abs(cand[c].disparity - p) > std::abs(cand[worst].disparity - p)) worst = c;
            if (std::abs(d - p) < std::abs(cand[worst].disparity - p)) cand[worst] = ProfileNode{d, unary, -1, -1};
        }
        if (!other_map.empty() && n < kProfileCandidates)
            add_map_candidates(other_map, map_threshold, base_is_left, l, p, band_lo, band_hi, match, cand, n);
        skip_prefix[static_cast<std::size_t>(i + 1)] += n > 0 ? kProfileSkipCost : kProfileSkipEmptyCost;
    }
    // Forward pass: the cheapest continuous chain ending at each candidate.
    int best_i = -1, best_c = -1;
    double best_total = std::numeric_limits<double>::infinity();
    for (int i = 0; i < m; ++i) {
        ProfileNode* cand = &nodes[static_cast<std::size_t>(i) * kProfileCandidates];
        const double own_skip = skip_prefix[static_cast<std::size_t>(i + 1)] - skip_prefix[static_cast<std::size_t>(i)];
        for (int c = 0; c < counts[static_cast<std::size_t>(i)]; ++c) {
            ProfileNode& node = cand[c];
            // Starting here leaves out every steep sample before it.
            double best = skip_prefix[static_cast<std::size_t>(i)];
            int bj = -1, bc = -1;
            // Back over at most kProfileWindow samples with candidates (any
            // number along the rows between them: a loop's flat bottom).
            for (int j = i - 1, visited = 0; j >= 0 && visited < kProfileWindow; --j) {
                if (counts[static_cast<std::size_t>(j)] == 0) continue;
                ++visited;
                const ProfileNode* prev = &nodes[static_cast<std::size_t>(j) * kProfileCandidates];
                const int gap = i - j;
                const double skipped = skip_prefix[static_cast<std::size_t>(i)] - skip_prefix[static_cast<std::size_t>(j + 1)];
                for (int q = 0; q < counts[static_cast<std::size_t>(j)]; ++q) {
                    const double dd = node.disparity - prev[q].disparity;
                    const bool jump = std::abs(dd) > kProfileJumpPx + kProfileJumpSlopePx * gap;
                    const double cost = prev[q].cost + skipped +
                                        (jump ? kProfileBreakCost : dd * dd / (kProfileSigmaPx * kProfileSigmaPx * gap));
                    if (cost < best) {
                        best = cost;
                        bj = j;
                        bc = q;
                    }
                }
            }
            node.cost += best;
            node.back_sample = bj;
            node.back_candidate = bc;
            // Ending here leaves out every steep sample after it.
            const double total = node.cost + skip_prefix[static_cast<std::size_t>(m)] - skip_prefix[static_cast<std::size_t>(i)] - own_skip;
            if (total < best_total) {
                best_total = total;
                best_i = i;
                best_c = c;
            }
        }
    }
    for (int i = 0; i < m; ++i) disparity[static_cast<std::size_t>(i)] = std::numeric_limits<double>::quiet_NaN();
    if (best_i < 0) return 0;
    int chosen = 0;
    int last = best_i, first = best_i;
    for (int i = best_i, c = best_c; i >= 0;) {
        const ProfileNode& node = nodes[static_cast<std::size_t>(i) * kProfileCandidates + static_cast<std::size_t>(c)];
        disparity[static_cast<std::size_t>(i)] = node.disparity;
        ++chosen;
        first = i;
        const int bi = node.back_sample;
        c = node.back_candidate;
        i = bi;
    }
    // Between chosen samples: interpolated.
    for (int i = first, prev = first; i <= last; ++i) {
        if (std::isnan(disparity[static_cast<std::size_t>(i)])) continue;
        for (int q = prev + 1; q < i; ++q) {
            const double w = static_cast<double>(q - prev) / (i - prev);
            disparity[static_cast<std::size_t>(q)] =
                (1.0 - w) * disparity[static_cast<std::size_t>(prev)] + w * disparity[static_cast<std::size_t>(i)];
        }
        prev = i;
    }
    // Beyond the first and the last chosen sample (the right spline ends
    // sooner, or crosses those rows only flat), the thread goes on with the
    // parameter matches' disparities where they continue the profile, and
    // holds its disparity over samples along the rows; a steep sample with
    // neither ends it (it is not seen, or not this strand, in the right view).
    const auto along_rows = [&](int q) {
        return skip_prefix[static_cast<std::size_t>(q + 1)] == skip_prefix[static_cast<std::size_t>(q)];
    };
    const auto extend = [&](int from, int step) {
        double current = disparity[static_cast<std::size_t>(from)];
        int held = 0;
        for (int q = from + step, gap = 1; q >= 0 && q < m; q += step, ++gap) {
            const double p = prior[static_cast<std::size_t>(q)];
            if (!std::isnan(p) && std::abs(p - current) <= kProfileJumpPx + kProfileJumpSlopePx * gap) {
                disparity[static_cast<std::size_t>(q)] = current = p;
                gap = 0;
                continue;
            }
            if (!along_rows(q) || ++held > max_fill) break;
            disparity[static_cast<std::size_t>(q)] = current;
        }
    };
    extend(first, -1);
    extend(last, +1);
    return chosen;
}

} // namespace

Result<ReconstructionReport> ThreadReconstructor::reconstruct(std::span<const Eigen::Vector2d> left_trace,
                                                              std::span<const Eigen::Vector2d> right_trace,
                                                              ThreadModel& model, const DetectionMaps& maps) noexcept {
    Workspace& ws = *ws_;
    for (const ImageView* map : {&maps.left, &maps.right})
        if (!map->empty() && map->format != PixelFormat::gray8)
            return fail(Errc::invalid_argument, "a detection map must be gray8");
    if ((!maps.left.empty() || !maps.right.empty()) && (maps.threshold < 1 || maps.threshold > 255))
        return fail(Errc::invalid_argument, "the detection maps' threshold must be in [1, 255]");
    nurbs::FitOptions fit_options;
    fit_options.num_control_points = params_.control_points;
    fit_options.smoothing = params_.smoothing;
    fit_options.knot_turn_weight = params_.knot_turn_weight;
    fit_options.parametrization = nurbs::Parametrization::chord_length;

    const int m = params_.trace_samples;
    const auto m_size = static_cast<std::size_t>(m);
    if (Status s = fit_and_sample(ws.fitter2d, left_trace, fit_options, model.left, ws.left_arc,
                                  std::span(ws.left_samples.data(), m_size));
        !s)
        return Unexpected<Error>{s.error()};
    if (Status s = fit_and_sample(ws.fitter2d, right_trace, fit_options, model.right, ws.right_arc,
                                  std::span(ws.right_samples.data(), m_size));
        !s)
        return Unexpected<Error>{s.error()};

    const SplineSample2d* left_for_matching = ws.left_samples.data();
    double band_lo = 0.0, band_hi = std::numeric_limits<double>::infinity();
    if (params_.align_parameters) {
        auto aligned = align_stereo_samples(ws.left_samples.data(), m, ws.right_samples.data(), m, params_.match,
                                            ws.align_back.data(), ws.align_back.size(), ws.align_score.data(),
                                            ws.align_score.size(), ws.aligned_left.data());
        if (!aligned) return Unexpected<Error>{aligned.error()};
        left_for_matching = ws.aligned_left.data();
        band_lo = aligned->disparity_lo;
        band_hi = aligned->disparity_hi;
    }
    auto matched = match_stereo_splines(left_for_matching, m, ws.right_samples.data(), m, params_.match,
                                        ws.matches.data(), m);
    if (!matched) return Unexpected<Error>{matched.error()};

    ReconstructionReport report;
    report.matches = matched->count;
    report.orientation = matched->orientation;
    report.match_fraction = static_cast<double>(matched->count) / m;

    const int window = static_cast<int>(std::ceil(params_.match.beta * (m - 1)));
    const auto right_samples = std::span<const SplineSample2d>(ws.right_samples.data(), m_size);
    const auto n_matches = static_cast<std::size_t>(matched->count);
    const auto raw_offsets = std::span<double>(ws.raw_offsets.data(), n_matches);
    const auto offsets = std::span<double>(ws.right_offsets.data(), n_matches);
    for (std::size_t k = 0; k < n_matches; ++k) {
        const StereoMatch& mt = ws.matches[k];
        const double row = ws.left_samples[static_cast<std::size_t>(mt.left)].px.y();
        const double t = refine_on_row(model.right, ws.right_arc, right_samples, mt.right, row, window);
        raw_offsets[k] = t - ws.right_samples[static_cast<std::size_t>(mt.right)].t;
    }
    // Neighbouring offsets may disagree by a couple of pixels along the thread.
    drop_outlier_offsets(raw_offsets, offsets, kOffsetTolerancePx / ws.right_arc.total_length());
    fill_offsets(offsets);

    int n_points = 0;
    for (int k = 0; k < matched->count; ++k) {
        const StereoMatch& mt = ws.matches[static_cast<std::size_t>(k)];
        const Eigen::Vector2d& l = ws.left_samples[static_cast<std::size_t>(mt.left)].px;
        const double t = std::clamp(ws.right_samples[static_cast<std::size_t>(mt.right)].t + offsets[static_cast<std::size_t>(k)], 0.0, 1.0);
        const Eigen::Vector2d r = ws.right_arc.point_at_arclength(model.right, t);
        // Rows may still differ (up to alpha) where no crossing refined the
        // match: the mean row is the least-squares estimate of the common
        // epipolar line.
        auto tri = stereo_.triangulate(RectifiedMatch{l.x(), 0.5 * (l.y() + r.y()), r.x()});
        if (!tri) continue; // zero or negative disparity: not a usable match
        // Outside the alignment's band of disparities (the row refinement
        // may have moved the partner out of it): a false correspondence.
        const double signed_disparity = params_.match.baseline_sign * (l.x() - r.x() - params_.match.principal_offset_px);
        if (signed_disparity < band_lo || signed_disparity > band_hi) {
            ++report.disparity_outliers;
            continue;
        }
        ws.disparities[static_cast<std::size_t>(n_points)] = l.x() - r.x();
        ws.point_left[static_cast<std::size_t>(n_points)] = mt.left;
        ws.point_right[static_cast<std::size_t>(n_points)] = mt.right;
        ws.points[static_cast<std::size_t>(n_points++)] = tri->point;
    }
    // Depth is continuous along the thread, so is disparity: a match whose
    // disparity leaves its neighbours' (a strand paired with the wrong
    // strand at a crossing, a stretch along the rows paired off by a few
    // pixels) is a false correspondence that reprojects perfectly. Such
    // points are dropped before the 3D fit (our addition to the paper).
    {
        const auto raw = std::span<const double>(ws.disparities.data(), static_cast<std::size_t>(n_points));
        const auto kept = std::span<double>(ws.raw_offsets.data(), static_cast<std::size_t>(n_points));
        double median_all = 0.0;
        {
            std::copy(raw.begin(), raw.end(), ws.right_offsets.begin());
            auto mid = ws.right_offsets.begin() + n_points / 2;
            if (n_points > 0) std::nth_element(ws.right_offsets.begin(), mid, ws.right_offsets.begin() + n_points);
            median_all = n_points > 0 ? *mid : 0.0;
        }
        const double tolerance = std::max(kDisparityTolerancePx, kDisparityToleranceFraction * median_all);
        drop_outlier_offsets(raw, kept, tolerance);
        int n_kept = 0;
        for (int k = 0; k < n_points; ++k)
            if (!std::isnan(kept[static_cast<std::size_t>(k)])) {
                ws.points[static_cast<std::size_t>(n_kept)] = ws.points[static_cast<std::size_t>(k)];
                ws.point_left[static_cast<std::size_t>(n_kept)] = ws.point_left[static_cast<std::size_t>(k)];
                ws.point_right[static_cast<std::size_t>(n_kept)] = ws.point_right[static_cast<std::size_t>(k)];
                ws.disparities[static_cast<std::size_t>(n_kept)] = ws.disparities[static_cast<std::size_t>(k)];
                ++n_kept;
            }
        report.disparity_outliers += n_points - n_kept;
        n_points = n_kept;
    }
    if (Status s = ws.left_projector.build(model.left); !s) return Unexpected<Error>{s.error()};
    if (Status s = ws.right_projector.build(model.right); !s) return Unexpected<Error>{s.error()};
    // The reprojection error of a projected model point in each image: the
    // distance to that image's 2D spline or, nearer, to its map's nearest
    // thread pixel (where the profile took a stretch from a map that the
    // image's trace lacks).
    const auto reprojection = [&](const StereoPixel& px) {
        return std::pair{std::min(ws.left_projector.project(model.left, px.left).distance,
                                  map_distance(maps.left, maps.threshold, px.left)),
                         std::min(ws.right_projector.project(model.right, px.right).distance,
                                  map_distance(maps.right, maps.threshold, px.right))};
    };
    if (params_.complete_along_rows && n_points > 0) {
        const auto left_samples = std::span<const SplineSample2d>(ws.left_samples.data(), m_size);
        // Which samples of each spline lie on their own map's thread (the
        // rest bridge a gap), once for the four profiles.
        const auto left_seen = std::span<std::uint8_t>(ws.left_seen.data(), m_size);
        const auto right_seen = std::span<std::uint8_t>(ws.right_seen.data(), m_size);
        mark_seen(left_samples, maps.left, maps.threshold, left_seen);
        mark_seen(right_samples, maps.right, maps.threshold, right_seen);
        // One profile along the trace of `base_is_left`'s image, with the
        // other image's map or without. Returns the samples the row
        // crossings gave a disparity.
        const auto profile = [&](bool base_is_left, std::span<double> disparity, bool with_map) {
            const auto prior = std::span<double>(base_is_left ? ws.sample_prior.data() : ws.sample_prior_right.data(), m_size);
            std::fill(prior.begin(), prior.end(), std::numeric_limits<double>::quiet_NaN());
            for (int k = 0; k < n_points; ++k) {
                const int at = base_is_left ? ws.point_left[static_cast<std::size_t>(k)] : ws.point_right[static_cast<std::size_t>(k)];
                prior[static_cast<std::size_t>(at)] = ws.disparities[static_cast<std::size_t>(k)];
            }
            return disparity_profile(base_is_left ? left_samples : right_samples, base_is_left ? right_samples : left_samples,
                                     base_is_left, prior, band_lo, band_hi, params_.match,
                                     with_map ? (base_is_left ? maps.right : maps.left) : ImageView{}, maps.threshold,
                                     base_is_left ? left_seen : right_seen, base_is_left ? maps.right : maps.left,
                                     static_cast<int>(kMaxFillFraction * m),
                                     std::span<ProfileNode>(ws.profile.data(), m_size * kProfileCandidates),
                                     std::span<int>(ws.profile_counts.data(), m_size),
                                     std::span<double>(ws.skip_prefix.data(), m_size + 1), disparity);
        };
        const auto found = [](std::span<const double> disparity) {
            int n = 0;
            for (const double d : disparity) n += std::isnan(d) ? 0 : 1;
            return n;
        };
        const auto disparity_left = std::span<double>(ws.sample_disparity.data(), m_size);
        const auto disparity_right = std::span<double>(ws.sample_disparity_right.data(), m_size);
        // Along the right trace only where a map can take part: as
        // candidates, or to arbitrate the base below.
        const bool any_map = !maps.left.empty() || !maps.right.empty();
        int chosen_left = profile(true, disparity_left, false);
        int chosen_right = any_map ? profile(false, disparity_right, false) : 0;
        // The maps' crossings only complete what the traces established:
        // only when the traces' own profile, along either trace, passes
        // min_match_fraction. Otherwise a map whose rows do not match the
        // other image's (a wrong calibration) could make a model of its own
        // that passes the reprojection check on the map's thread pixels.
        const auto passes = [&](int n) { return n >= params_.min_match_fraction * m && n > params_.control_points; };
        if (any_map && (passes(found(disparity_left)) || passes(found(disparity_right)))) {
            if (!maps.right.empty()) chosen_left = profile(true, disparity_left, true);
            // Along the right trace the left map's crossings matter only where
            // that profile may become the base: with both maps (below).
            if (!maps.left.empty() && !maps.right.empty()) chosen_right = profile(false, disparity_right, true);
        }
        // The whole profile replaces the matches: every base sample with a
        // disparity is triangulated, in order along the base trace; the 3D
        // curve runs the way the left trace does, whichever the base.
        const auto triangulate_base = [&](bool base_is_left, std::span<const double> disparity, Eigen::Vector3d* out) {
            const SplineSample2d* base = base_is_left ? ws.left_samples.data() : ws.right_samples.data();
            int n = 0;
            for (int i = 0; i < m; ++i) {
                const double d = disparity[static_cast<std::size_t>(i)];
                if (std::isnan(d)) continue;
                const Eigen::Vector2d& q = base[i].px;
                auto tri = stereo_.triangulate(base_is_left ? RectifiedMatch{q.x(), q.y(), q.x() - d}
                                                            : RectifiedMatch{q.x() + d, q.y(), q.x()});
                if (tri) out[n++] = tri->point;
            }
            if (!base_is_left && matched->orientation == TraceOrientation::reversed) std::reverse(out, out + n);
            return n;
        };
        n_points = triangulate_base(true, disparity_left, ws.points.data());
        // How much of the two maps the 3D fit to `points` explains: the
        // length (px) of its projection into each image that lies within
        // kSupportPx of the map's thread pixels, summed over both images,
        // each stretch counted once (a fit that runs over a stretch twice,
        // as one along a trace with a stretch in the wrong order does,
        // explains it once; a bridge over no thread explains nothing); 0
        // when there is too little to fit or the fit would be rejected below.
        // `mean_reprojection`: the fit's mean reprojection error (infinity
        // when there is no fit).
        const auto explained_length = [&](const Eigen::Vector3d* points, int n, double& mean_reprojection) {
            mean_reprojection = std::numeric_limits<double>::infinity();
            if (n <= params_.control_points) return 0.0;
            if (!ws.fitter3d.fit(std::span<const Eigen::Vector3d>(points, static_cast<std::size_t>(n)), fit_options, ws.alt_curve) ||
                !ws.alt_arc.build(ws.alt_curve))
                return 0.0;
            double sum = 0.0;
            for (int i = 0; i < m; ++i) {
                const double t = i + 1 == m ? 1.0 : static_cast<double>(i) / (m - 1);
                auto px = stereo_.project(ws.alt_arc.point_at_arclength(ws.alt_curve, t));
                if (!px) return 0.0;
                ws.projected[0][static_cast<std::size_t>(i)] = px->left;
                ws.projected[1][static_cast<std::size_t>(i)] = px->right;
                const auto [dl, dr] = reprojection(*px);
                sum += dl + dr;
            }
            // A model the reprojection check below would reject is no choice.
            mean_reprojection = sum / (2 * m);
            if (mean_reprojection > params_.max_mean_reprojection_error_px) return 0.0;
            double explained = 0.0;
            for (int c = 0; c < 2; ++c) {
                const ImageView map = c == 0 ? maps.left : maps.right;
                const auto& proj = ws.projected[static_cast<std::size_t>(c)];
                for (int j = 1; j < m; ++j) {
                    const Eigen::Vector2d& q = proj[static_cast<std::size_t>(j)];
                    if (map_distance(map, maps.threshold, q) > kSupportPx) continue;
                    bool repeat = false;
                    for (int i = 0; i + kRepeatGapSamples < j && !repeat; ++i)
                        repeat = (proj[static_cast<std::size_t>(i)] - q).squaredNorm() <= kSupportPx * kSupportPx;
                    if (!repeat) explained += (q - proj[static_cast<std::size_t>(j - 1)]).norm();
                }
            }
            return explained;
        };
        // Along whichever trace gives the model that explains more of both
        // maps (our addition): where the left tracer left a strand out that
        // the right one kept, the model follows the right trace; where the
        // right trace took a shortcut or a wrong order, it stays left. Only
        // the maps can arbitrate: a trace with a stretch in the wrong order
        // explains its own jumps. The right-based model is taken when it
        // explains kBaseSwitchGain more, or when it dominates: explains no
        // less and reprojects no worse, one of the two strictly. (Chosen on
        // the validation split against margins of 0.15-0.6 px on the
        // reprojection: dominance alone gave the lowest mean, max and 3D
        // error there.)
        if (!maps.left.empty() && !maps.right.empty()) {
            const int n_right = triangulate_base(false, disparity_right, ws.points_alt.data());
            double reproj_left = 0.0, reproj_right = 0.0;
            const double explained_left = explained_length(ws.points.data(), n_points, reproj_left);
            const double explained_right = explained_length(ws.points_alt.data(), n_right, reproj_right);
            // tiers-300008 frame 1, gt masks: the left trace bridged 98 px
            // under the tool, which the right view saw; 5% more explained,
            // 0.10 against 1.20 px, 3D error 2.3 -> 0.7 mm.
            const bool dominates = explained_right > 0.0 && explained_right >= explained_left &&
                                   reproj_right <= reproj_left &&
                                   (explained_right > explained_left || reproj_right < reproj_left);
            report.right_based = explained_right > kBaseSwitchGain * explained_left || dominates;
            if (report.right_based) {
                std::copy(ws.points_alt.begin(), ws.points_alt.begin() + n_right, ws.points.begin());
                n_points = n_right;
            }
        }
        report.completed = report.right_based ? chosen_right : chosen_left;
    } else {
        // Depth continuity also fills the holes: left samples between two kept
        // matches (unmatched, or dropped above) get the disparity interpolated
        // along the thread and are triangulated from the left image alone, where
        // the hole spans at most kMaxFillFraction of the trace. Without them the
        // 3D fit bridges a hole straight, away from the thread in both images.
        const int max_fill = static_cast<int>(kMaxFillFraction * m);
        int n_filled = 0;
        for (int k = 0; k < n_points; ++k) {
            if (k > 0) {
                const int ia = ws.point_left[static_cast<std::size_t>(k - 1)], ib = ws.point_left[static_cast<std::size_t>(k)];
                const double da = ws.disparities[static_cast<std::size_t>(k - 1)], db = ws.disparities[static_cast<std::size_t>(k)];
                if (ib - ia > 1 && ib - ia <= max_fill) {
                    for (int i = ia + 1; i < ib; ++i) {
                        const double d = da + (db - da) * (i - ia) / static_cast<double>(ib - ia);
                        const Eigen::Vector2d& l = ws.left_samples[static_cast<std::size_t>(i)].px;
                        auto tri = stereo_.triangulate(RectifiedMatch{l.x(), l.y(), l.x() - d});
                        if (tri) {
                            ws.filled[static_cast<std::size_t>(n_filled++)] = tri->point;
                            ++report.filled;
                        }
                    }
                }
            }
            ws.filled[static_cast<std::size_t>(n_filled++)] = ws.points[static_cast<std::size_t>(k)];
        }
        std::copy(ws.filled.begin(), ws.filled.begin() + n_filled, ws.points.begin());
        n_points = n_filled;
    }
    report.triangulated = n_points;
    // With the profile, a left sample is matched when the right image gives
    // it a depth consistent with its neighbours', whatever the order of the
    // right trace: the fraction of samples the profile triangulated. (The
    // parameter matches' own fraction stays in report.matches.)
    if (params_.complete_along_rows) report.match_fraction = static_cast<double>(n_points) / m;
    if (report.match_fraction < params_.min_match_fraction) {
        report.rejection = "match fraction below min_match_fraction";
        return report;
    }
    if (n_points <= params_.control_points) {
        report.rejection = "fewer triangulated points than the 3D fit needs";
        return report;
    }

    if (Status s = ws.fitter3d.fit(std::span<const Eigen::Vector3d>(ws.points.data(), static_cast<std::size_t>(n_points)),
                                   fit_options, model.curve);
        !s)
        return Unexpected<Error>{s.error()};
    if (Status s = model.arc_length.build(model.curve); !s) return Unexpected<Error>{s.error()};

    // Reprojection check: the 3D model sampled at the trace sampling, each
    // sample projected into both images and measured (reprojection above).
    double sum = 0.0;
    double worst = 0.0;
    int measured = 0;
    for (int i = 0; i < m; ++i) {
        const double t = i + 1 == m ? 1.0 : static_cast<double>(i) / (m - 1);
        auto px = stereo_.project(model.arc_length.point_at_arclength(model.curve, t));
        if (!px) {
            report.rejection = "3D model passes behind the camera";
            return report;
        }
        const auto [dl, dr] = reprojection(*px);
        sum += dl + dr;
        worst = std::max({worst, dl, dr});
        measured += 2;
    }
    report.mean_reprojection_error_px = sum / measured;
    report.max_reprojection_error_px = worst;
    if (report.mean_reprojection_error_px > params_.max_mean_reprojection_error_px) {
        report.rejection = "mean reprojection error above max_mean_reprojection_error_px";
        return report;
    }
    report.accepted = true;
    return report;
}

} // namespace sb::recon
