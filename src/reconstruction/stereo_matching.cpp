#include "suturebox/reconstruction/stereo_matching.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sb::recon {

namespace {

bool sorted_by_t(const SplineSample2d* s, int n) noexcept {
    for (int i = 1; i < n; ++i)
        if (!(s[i].t >= s[i - 1].t)) return false;
    return true;
}

/// The right samples in matching order: as given, or read backwards with
/// t' = 1 - t (the reversed orientation).
struct RightSamples {
    const SplineSample2d* right;
    int n;
    SplineSample2d same(int k) const noexcept { return right[k]; }
    SplineSample2d reversed(int k) const noexcept {
        SplineSample2d s = right[n - 1 - k];
        s.t = 1.0 - s.t;
        return s;
    }
};

/// The matching rules, shared by both orientations and by the counting pass.
/// `right_at(k)` yields the k-th right sample in matching order with its
/// parameter already oriented; `emit(i, k, row_error)` receives each match.
/// Stops after `capacity` matches.
template <class RightAt, class Emit>
int match_core(const SplineSample2d* left, int n_left, int n_right, RightAt right_at, const StereoMatchParams& params,
               int capacity, Emit emit) noexcept {
    int count = 0;
    int first_candidate = 0; // condition c: only right samples after the last match
    double last_t = -1.0;
    for (int i = 0; i < n_left && count < capacity; ++i) {
        const SplineSample2d& l = left[i];
        // Left t only grows: right samples below t - beta can never match
        // again, so the scan start moves with them (keeps the loop linear).
        while (first_candidate < n_right && right_at(first_candidate).t < l.t - params.beta) ++first_candidate;
        int best = -1;
        double best_dt = params.beta; // condition d bounds the search window
        for (int k = first_candidate; k < n_right; ++k) {
            const SplineSample2d r = right_at(k);
            const double dt = r.t - l.t;
            if (dt > params.beta) break; // sorted by t: every further sample is worse
            if (r.t <= last_t) continue;                                   // c
            if (std::abs(dt) > best_dt) continue;                          // d, and the argmin
            if (std::abs(l.px.y() - r.px.y()) > params.alpha_px) continue; // a
            if (params.baseline_sign * (l.px.x() - r.px.x() - params.principal_offset_px) < 0.0) continue; // b
            best = k;
            best_dt = std::abs(dt);
        }
        if (best < 0) continue;
        const SplineSample2d r = right_at(best);
        emit(i, best, std::abs(l.px.y() - r.px.y()));
        ++count;
        last_t = r.t;
        first_candidate = best + 1;
    }
    return count;
}

} // namespace

int match_by_spline_parameter(const SplineSample2d* left, int n_left, const SplineSample2d* right, int n_right,
                              const StereoMatchParams& params, StereoMatch* out, int capacity) noexcept {
    return match_core(
        left, n_left, n_right, [right](int k) { return right[k]; }, params, capacity,
        [out](int i, int k, double) mutable { *out++ = StereoMatch{i, k}; });
}

Result<StereoMatchSummary> match_stereo_splines(const SplineSample2d* left, int n_left, const SplineSample2d* right,
                                                int n_right, const StereoMatchParams& params, StereoMatch* out,
                                                int capacity) noexcept {
    if (n_left < 0 || n_right < 0 || capacity < 0 || (capacity > 0 && out == nullptr))
        return fail(Errc::invalid_argument, "negative sample count or missing output buffer");
    if (!(params.alpha_px > 0.0) || !(params.beta > 0.0) || !std::isfinite(params.alpha_px) || !std::isfinite(params.beta))
        return fail(Errc::invalid_argument, "alpha and beta must be positive and finite");
    if (!std::isfinite(params.principal_offset_px) || (params.baseline_sign != 1.0 && params.baseline_sign != -1.0))
        return fail(Errc::invalid_argument, "principal offset must be finite and baseline sign +1 or -1");
    if (!sorted_by_t(left, n_left) || !sorted_by_t(right, n_right))
        return fail(Errc::invalid_argument, "spline samples must be sorted by parameter");

    const RightSamples samples{right, n_right};
    const auto same_at = [&samples](int k) { return samples.same(k); };
    const auto reversed_at = [&samples](int k) { return samples.reversed(k); };

    // Same orientation straight into `out`; the reversed one only counted, so
    // no second buffer is needed, and rerun into `out` only if it wins.
    double same_rows = 0.0;
    StereoMatch* cursor = out;
    const int same = match_core(left, n_left, n_right, same_at, params, capacity, [&](int i, int k, double row) {
        *cursor++ = StereoMatch{i, k};
        same_rows += row;
    });
    double rev_rows = 0.0;
    const int rev = match_core(left, n_left, n_right, reversed_at, params, capacity,
                               [&](int, int, double row) { rev_rows += row; });

    const bool reversed_wins = rev > same || (rev == same && rev > 0 && rev_rows < same_rows);
    StereoMatchSummary summary;
    if (!reversed_wins) {
        summary.count = same;
        summary.mean_row_error_px = same > 0 ? same_rows / same : 0.0;
        return summary;
    }
    cursor = out;
    (void)match_core(left, n_left, n_right, reversed_at, params, capacity, [&](int i, int k, double) {
        *cursor++ = StereoMatch{i, n_right - 1 - k};
    });
    summary.count = rev;
    summary.orientation = TraceOrientation::reversed;
    summary.mean_row_error_px = rev_rows / rev;
    return summary;
}

namespace {

constexpr double kDepthAgreementWeight = 2.0;

/// Walks the best path of `back` (0: skip left, 1: skip right, 2: pair) from
/// its end and calls pair(i, k) for every paired left sample i and right
/// sample k (in matching order), last pair first. Bounded: n_left + n_right.
template <class Pair>
void for_each_pair(const std::uint8_t* back, int n_left, int n_right, Pair pair) noexcept {
    for (int i = n_left, k = n_right; i > 0 && k > 0;) {
        const std::uint8_t how = back[static_cast<std::size_t>(i - 1) * static_cast<std::size_t>(n_right) + (k - 1)];
        if (how == 2) {
            pair(i - 1, k - 1);
            --i;
            --k;
        } else if (how == 1) {
            --k;
        } else {
            --i;
        }
    }
}

/// One orientation of the alignment: a longest-common-subsequence style
/// dynamic programme over (left i, right k), where a pair scores
/// 1 - |dt| / 4 when conditions a and b hold and |dt| is within
/// max_alignment_shift. Fills `back` (0: skip left,
/// 1: skip right, 2: pair) and returns the score; `pairs` the pair count.
/// Disparities within [lo, hi] are admissible (the rig's sign of condition
/// b folded in: d = baseline_sign * (u_L - u_R - principal_offset)).
struct DisparityBand {
    double lo = 0.0;
    double hi = std::numeric_limits<double>::infinity();
    /// Second pass: pairs further than 10% from the median disparity score
    /// less, so of two pairings (the orientations) the one whose depths agree
    /// wins even against one that pairs a few more samples.
    double median = 0.0;
    double weight = 0.0;
};

template <class RightAt>
double align_core(const SplineSample2d* left, int n_left, int n_right, RightAt right_at, const StereoMatchParams& params,
                  const DisparityBand& band, std::uint8_t* back, double* score, int& pairs) noexcept {
    double* prev = score;
    double* cur = score + n_right + 1;
    for (int k = 0; k <= n_right; ++k) prev[k] = 0.0;
    for (int i = 1; i <= n_left; ++i) {
        const SplineSample2d& l = left[i - 1];
        cur[0] = 0.0;
        std::uint8_t* row = back + static_cast<std::size_t>(i - 1) * static_cast<std::size_t>(n_right);
        for (int k = 1; k <= n_right; ++k) {
            double best = prev[k];
            std::uint8_t how = 0;
            if (cur[k - 1] > best) {
                best = cur[k - 1];
                how = 1;
            }
            const SplineSample2d r = right_at(k - 1);
            const double disparity = params.baseline_sign * (l.px.x() - r.px.x() - params.principal_offset_px);
            if (std::abs(r.t - l.t) <= params.max_alignment_shift && std::abs(l.px.y() - r.px.y()) <= params.alpha_px &&
                disparity >= band.lo && disparity <= band.hi) {
                double cand = prev[k - 1] + 1.0 - 0.25 * std::abs(r.t - l.t);
                if (band.median > 0.0)
                    cand -= band.weight * std::max(0.0, std::abs(disparity - band.median) / band.median - 0.1);
                if (cand > best) {
                    best = cand;
                    how = 2;
                }
            }
            cur[k] = best;
            row[k - 1] = how;
        }
        double* t = prev;
        prev = cur;
        cur = t;
    }
    // Count the pairs along the best path.
    pairs = 0;
    for_each_pair(back, n_left, n_right, [&pairs](int, int) { ++pairs; });
    return prev[n_right];
}

} // namespace

Result<StereoAlignment> align_stereo_samples(const SplineSample2d* left, int n_left, const SplineSample2d* right,
                                             int n_right, const StereoMatchParams& params, std::uint8_t* back,
                                             std::size_t back_size, double* score, std::size_t score_size,
                                             SplineSample2d* aligned) noexcept {
    if (n_left < 1 || n_right < 1 || !left || !right || !aligned || !back || !score)
        return fail(Errc::invalid_argument, "empty samples or missing buffers");
    if (back_size < static_cast<std::size_t>(n_left) * static_cast<std::size_t>(n_right) ||
        score_size < 2 * (static_cast<std::size_t>(n_right) + 1))
        return fail(Errc::capacity_exceeded, "alignment scratch too small");
    if (!(params.alpha_px > 0.0) || !std::isfinite(params.alpha_px))
        return fail(Errc::invalid_argument, "alpha must be positive and finite");
    if (!sorted_by_t(left, n_left) || !sorted_by_t(right, n_right))
        return fail(Errc::invalid_argument, "spline samples must be sorted by parameter");
    const RightSamples samples{right, n_right};
    const auto same_at = [&samples](int k) { return samples.same(k); };
    const auto reversed_at = [&samples](int k) { return samples.reversed(k); };
    // Pass 1 with condition b alone; then the band of disparities the
    // thread can have: a thread spans a limited range of depths, so a pair
    // far from the median disparity of the first pairing is a false
    // correspondence (near zero disparity: a point metres away).
    // Per orientation: pass 1 with condition b alone, then the median
    // disparity of its pairs, then pass 2 within the band around it (a
    // thread spans a limited range of depths: a pair far from the median is
    // a false correspondence, near zero disparity a point metres away),
    // scoring depth agreement. The orientation with the better pass 2 wins.
    const auto second_pass_band = [&](auto right_at) {
        DisparityBand band;
        int pairs = 0;
        (void)align_core(left, n_left, n_right, right_at, params, band, back, score, pairs);
        double* d = score; // scratch: 2 * (n_right + 1) >= pairs
        int nd = 0;
        const int cap = static_cast<int>(score_size);
        for_each_pair(back, n_left, n_right, [&](int i, int k) {
            const SplineSample2d r = right_at(k);
            if (nd < cap) d[nd++] = params.baseline_sign * (left[i].px.x() - r.px.x() - params.principal_offset_px);
        });
        if (nd > 0) {
            std::nth_element(d, d + nd / 2, d + nd);
            const double median = d[nd / 2];
            band.lo = std::max(0.0, median * (1.0 - params.disparity_band));
            band.hi = median * (1.0 + params.disparity_band) + params.alpha_px;
            band.median = median > 0.0 ? median : 0.0;
            band.weight = kDepthAgreementWeight;
        }
        return band;
    };
    const DisparityBand same_band = second_pass_band(same_at);
    const DisparityBand rev_band = second_pass_band(reversed_at);
    int same_pairs = 0, rev_pairs = 0;
    const double same_score = align_core(left, n_left, n_right, same_at, params, same_band, back, score, same_pairs);
    const double rev_score = align_core(left, n_left, n_right, reversed_at, params, rev_band, back, score, rev_pairs);
    const bool reversed = rev_score > same_score;
    if (!reversed) (void)align_core(left, n_left, n_right, same_at, params, same_band, back, score, same_pairs);
    const DisparityBand& band = reversed ? rev_band : same_band;
    StereoAlignment result;
    result.disparity_lo = band.lo;
    result.disparity_hi = band.hi;
    result.orientation = reversed ? TraceOrientation::reversed : TraceOrientation::same;
    result.pairs = reversed ? rev_pairs : same_pairs;
    // Partner parameters along the path (NaN: unpaired).
    for (int i = 0; i < n_left; ++i) {
        aligned[i] = left[i];
        aligned[i].t = std::numeric_limits<double>::quiet_NaN();
    }
    for_each_pair(back, n_left, n_right, [&](int i, int k) {
        aligned[i].t = reversed ? 1.0 - right[n_right - 1 - k].t : right[k].t;
    });
    if (result.pairs == 0) {
        for (int i = 0; i < n_left; ++i) aligned[i].t = left[i].t;
        return result;
    }
    // Several left samples may share one partner; unpaired ones between
    // paired ones are interpolated in the left parameter; before the first
    // and after the last, the left parameter is shifted with the nearest.
    int first = -1, last = -1;
    for (int i = 0; i < n_left; ++i)
        if (!std::isnan(aligned[i].t)) {
            if (first < 0) first = i;
            last = i;
        }
    for (int i = 0; i < first; ++i) aligned[i].t = left[i].t + (aligned[first].t - left[first].t);
    for (int i = last + 1; i < n_left; ++i) aligned[i].t = left[i].t + (aligned[last].t - left[last].t);
    for (int i = first + 1; i < last;) {
        if (!std::isnan(aligned[i].t)) {
            ++i;
            continue;
        }
        int j = i;
        while (std::isnan(aligned[j].t)) ++j;
        const int a = i - 1;
        const double ta = left[a].t, tb = left[j].t;
        for (int q = i; q < j; ++q) {
            const double w = tb > ta ? (left[q].t - ta) / (tb - ta) : 0.0;
            aligned[q].t = aligned[a].t + w * (aligned[j].t - aligned[a].t);
        }
        i = j;
    }
    // Non-decreasing by construction of a monotone path; enforce it against
    // rounding so match_stereo_splines accepts the samples.
    for (int i = 1; i < n_left; ++i) aligned[i].t = std::max(aligned[i].t, aligned[i - 1].t);
    return result;
}

} // namespace sb::recon
