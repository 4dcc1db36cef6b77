#pragma once
// Parameters for data points and the knot vector of a least-squares
// approximation (The NURBS Book, section 9.2.1 and eq. 9.68-9.69).
#include <algorithm>
#include <cmath>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb::nurbs {

enum class Parametrization {
    chord_length, ///< eq. 9.4-9.5: steps proportional to |Q_k - Q_{k-1}|
    centripetal,  ///< eq. 9.6: steps proportional to |Q_k - Q_{k-1}|^(1/2)
};

/// Eq. 9.4-9.6: parameters ubar_0 = 0 < ... <= ubar_m = 1 for the m+1 data
/// points, by chord length or centripetal spacing. `out` must hold one value
/// per point. Fails with invalid_argument for fewer than two points, a size
/// mismatch or a non-finite coordinate, and with singular when all points
/// coincide (the total chord length is zero and no parametrization exists).
/// Repeated consecutive points give repeated parameters; the knot builder
/// below detects when that collapses a knot span.
template <class Point>
inline Status parametrize(std::span<const Point> pts, Parametrization kind, std::span<double> out) noexcept {
    const std::size_t count = pts.size();
    if (count < 2) return fail(Errc::invalid_argument, "parametrization needs at least two points");
    if (out.size() != count) return fail(Errc::invalid_argument, "parameter buffer size must equal the point count");
    for (std::size_t k = 0; k < count; ++k)
        if (!pts[k].allFinite()) return fail(Errc::invalid_argument, "non-finite data point");
    // Cumulative (square-rooted) chord lengths first, normalized afterwards.
    out[0] = 0.0;
    for (std::size_t k = 1; k < count; ++k) {
        const double chord = (pts[k] - pts[k - 1]).norm();
        out[k] = out[k - 1] + (kind == Parametrization::centripetal ? std::sqrt(chord) : chord);
    }
    const double total = out[count - 1];
    if (!(total > 0.0)) return fail(Errc::singular, "all data points coincide: zero total chord length");
    if (!std::isfinite(total)) return fail(Errc::invalid_argument, "chord length overflows");
    for (std::size_t k = 1; k + 1 < count; ++k) out[k] /= total;
    out[count - 1] = 1.0; // exact end, not total/total rounded
    return {};
}

/// Knot vector for a least-squares fit of degree p with `num_ctrl` = n+1
/// control points to data with parameters `ubar` (m+1 values, non-decreasing),
/// after eq. 9.68-9.69: clamped ends (p+1 copies of ubar_0 and of ubar_m) and
/// n-p interior knots that each average a range of parameters so every knot
/// span holds data.
///
/// Convention (deliberate, see docs/nurbs.md): the book's eq. 9.68-9.69 puts
/// interior knot j at fractional data index j*d - 1 with d = (m+1)/(n-p+1)
/// (u_{p+j} = (1-a) ubar_{i-1} + a ubar_i, i = int(j d), a = j d - i), which
/// is shifted half an index towards the start: the knots of reversed data are
/// not the reversed knots (NURBS-Python issue #120 shows the resulting hump
/// at one end). We place knot j at fractional index
///     x_j = j * m / (n - p + 1),  j = 1..n-p,
///     i = floor(x_j), a = x_j - i, u_{p+j} = (1-a) ubar_i + a ubar_{i+1},
/// i.e. the index range [0, m] is cut into n-p+1 equal pieces. Then
/// x_j + x_{n-p+1-j} = m exactly, so symmetric parameters give symmetric
/// knots, and since 0 < x_j < m all indices stay in [0, m].
///
/// Needs m+1 > n+1 (more points than control points, as the book's
/// least-squares problem requires). Fails with invalid_argument on size or
/// ordering errors and when an interior span would be empty (knots not
/// strictly increasing, e.g. many repeated data points).
template <int P>
inline Status approximation_knots(std::span<const double> ubar, int num_ctrl, std::span<double> knots) noexcept {
    const int m = static_cast<int>(ubar.size()) - 1;
    const int n = num_ctrl - 1;
    if (n < P) return fail(Errc::invalid_argument, "need at least p+1 control points");
    if (m <= n) return fail(Errc::invalid_argument, "need more data points than control points");
    if (knots.size() != static_cast<std::size_t>(n + P + 2)) return fail(Errc::invalid_argument, "knot buffer size must be n+p+2");
    for (int k = 0; k <= m; ++k) {
        const double v = ubar[static_cast<std::size_t>(k)];
        if (!std::isfinite(v)) return fail(Errc::invalid_argument, "non-finite parameter");
        if (k > 0 && v < ubar[static_cast<std::size_t>(k - 1)]) return fail(Errc::invalid_argument, "parameters must be non-decreasing");
    }
    const double u0 = ubar.front();
    const double u1 = ubar.back();
    if (!(u0 < u1)) return fail(Errc::invalid_argument, "parameters span an empty interval");
    for (int j = 0; j <= P; ++j) {
        knots[static_cast<std::size_t>(j)] = u0;
        knots[static_cast<std::size_t>(n + 1 + j)] = u1;
    }
    const int pieces = n - P + 1;
    for (int j = 1; j <= n - P; ++j) {
        // Integer numerator first so x_j is exact whenever it is an integer.
        const double x = static_cast<double>(j * m) / pieces;
        int i = static_cast<int>(x);
        if (i > m - 1) i = m - 1; // cannot happen for j < pieces; keeps i+1 <= m regardless
        const double a = x - i;
        knots[static_cast<std::size_t>(P + j)] =
            (1.0 - a) * ubar[static_cast<std::size_t>(i)] + a * ubar[static_cast<std::size_t>(i + 1)];
    }
    for (int j = P; j <= n; ++j)
        if (!(knots[static_cast<std::size_t>(j)] < knots[static_cast<std::size_t>(j + 1)]))
            return fail(Errc::invalid_argument, "knot span collapsed: too many repeated data points");
    return {};
}

/// As approximation_knots, but the interior knots divide a cumulative
/// weight along the data into equal steps instead of the count of data
/// points: `cumulative[k]` is the weight of the data up to point k
/// (non-decreasing, cumulative[0] = 0), so a stretch of heavy points gets
/// more knots (the fitter weighs points by how sharply the data turn
/// there: a small loop on a long thread gets the spans it needs). Every
/// span keeps at least `min_gap` data points' worth of parameter (less only
/// when there are too few points for that), so the least-squares system
/// stays regular. With cumulative[k] = k it gives approximation_knots'
/// knots. Bounded: O(m + n).
template <int P>
inline Status weighted_approximation_knots(std::span<const double> ubar, std::span<const double> cumulative, int num_ctrl,
                                           double min_gap, std::span<double> knots) noexcept {
    // The plain knots first: the same input checks, and the clamped ends.
    if (Status s = approximation_knots<P>(ubar, num_ctrl, knots); !s) return s;
    const int m = static_cast<int>(ubar.size()) - 1;
    const int n = num_ctrl - 1;
    if (cumulative.size() != ubar.size()) return fail(Errc::invalid_argument, "one cumulative weight per data point required");
    const double total = cumulative.back();
    if (!(total > 0.0) || !std::isfinite(total) || cumulative.front() != 0.0)
        return fail(Errc::invalid_argument, "cumulative weights must start at 0 and end positive and finite");
    for (int k = 1; k <= m; ++k)
        if (!(cumulative[static_cast<std::size_t>(k)] >= cumulative[static_cast<std::size_t>(k - 1)]))
            return fail(Errc::invalid_argument, "cumulative weights must be non-decreasing");
    const int pieces = n - P + 1;
    const double gap = std::min(std::max(min_gap, 0.0), static_cast<double>(m) / pieces);
    // Knot positions in data-index space, x_0 = 0 < x_1 .. x_{pieces-1} < x_pieces = m,
    // kept in the knot buffer's interior slots while they are adjusted.
    const auto x = [&](int j) -> double& { return knots[static_cast<std::size_t>(P + j)]; };
    int k = 0;
    for (int j = 1; j < pieces; ++j) {
        const double target = total * j / pieces;
        while (k < m - 1 && cumulative[static_cast<std::size_t>(k + 1)] < target) ++k;
        const double w0 = cumulative[static_cast<std::size_t>(k)], w1 = cumulative[static_cast<std::size_t>(k + 1)];
        x(j) = k + (w1 > w0 ? std::clamp((target - w0) / (w1 - w0), 0.0, 1.0) : 0.0);
    }
    // At least `gap` points per span: forward from x_0, then back from x_pieces.
    for (int j = 1; j < pieces; ++j) x(j) = std::max(x(j), (j == 1 ? 0.0 : x(j - 1)) + gap);
    for (int j = pieces - 1; j >= 1; --j) x(j) = std::min(x(j), (j == pieces - 1 ? static_cast<double>(m) : x(j + 1)) - gap);
    for (int j = 1; j < pieces; ++j) {
        const double xj = std::clamp(x(j), 0.0, static_cast<double>(m));
        int i = static_cast<int>(xj);
        if (i > m - 1) i = m - 1;
        const double a = xj - i;
        x(j) = (1.0 - a) * ubar[static_cast<std::size_t>(i)] + a * ubar[static_cast<std::size_t>(i + 1)];
    }
    for (int j = P; j <= n; ++j)
        if (!(knots[static_cast<std::size_t>(j)] < knots[static_cast<std::size_t>(j + 1)]))
            return fail(Errc::invalid_argument, "knot span collapsed: too many repeated data points");
    return {};
}

} // namespace sb::nurbs
