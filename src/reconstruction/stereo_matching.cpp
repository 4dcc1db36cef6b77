#include "suturebox/reconstruction/stereo_matching.hpp"

#include <cmath>

namespace sb::recon {

namespace {

bool sorted_by_t(const SplineSample2d* s, int n) noexcept {
    for (int i = 1; i < n; ++i)
        if (!(s[i].t >= s[i - 1].t)) return false;
    return true;
}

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

    const auto same_at = [right](int k) { return right[k]; };
    const auto reversed_at = [right, n_right](int k) {
        SplineSample2d s = right[n_right - 1 - k];
        s.t = 1.0 - s.t;
        return s;
    };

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

} // namespace sb::recon
