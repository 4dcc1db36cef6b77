#pragma once
// Arc length of a NURBS curve and the map from (normalized) arc length back
// to the curve parameter u.
//
// The paper's spline parameter t in [0,1] is the normalized distance along the
// thread (Methods, module 3), but a fitted B-spline's u is not arc length.
// Approach chosen here (see docs/nurbs.md): keep the fitted curve as it is
// and build an ArcLengthTable next to it:
//  - the domain is cut into S sub-intervals per nonempty knot span; the
//    length of each is integrated by Gauss-Legendre quadrature (8 nodes,
//    exact for polynomial speed of degree 15 and inside a span where the
//    integrand is smooth), giving cumulative lengths s_k at nodes u_k;
//  - s -> u inverts that: binary search for the sub-interval, a monotone
//    cubic Hermite guess (du/ds = 1/|C'|), then bounded safeguarded Newton
//    steps on s_k + integral_{u_k}^{u} |C'| - s = 0, bracketed by the
//    sub-interval so it cannot leave it.
// Exact (to the tolerance) rather than approximate like a re-fit would be,
// and it works for any curve, rational ones included.
#include <array>
#include <cmath>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb::nurbs {

/// Gauss-Legendre nodes and weights on [-1, 1]; only the non-negative half is
/// stored (the rule is symmetric). N = 8 or 16.
template <int N>
struct GaussLegendre;

template <>
struct GaussLegendre<8> {
    static constexpr int order = 8;
    static constexpr std::array<double, 4> x{0.18343464249564981, 0.52553240991632899, 0.79666647741362684,
                                             0.96028985649753629};
    static constexpr std::array<double, 4> w{0.36268378337836199, 0.31370664587788738, 0.22238103445337445,
                                             0.10122853629037618};
};

template <>
struct GaussLegendre<16> {
    static constexpr int order = 16;
    static constexpr std::array<double, 8> x{0.095012509837637441, 0.28160355077925892, 0.45801677765722737,
                                             0.61787624440264377,  0.755404408355003,   0.86563120238783176,
                                             0.9445750230732326,   0.98940093499164994};
    static constexpr std::array<double, 8> w{0.18945061045506847, 0.18260341504492361, 0.16915651939500256,
                                             0.14959598881657682, 0.12462897125553395, 0.095158511682492897,
                                             0.062253523938647776, 0.027152459411754058};
};

/// Integral of f over [a, b] by the N-point Gauss-Legendre rule.
template <int N, class F>
inline double gauss_legendre_integrate(double a, double b, F&& f) noexcept {
    const double mid = 0.5 * (a + b);
    const double half = 0.5 * (b - a);
    double sum = 0.0;
    for (std::size_t i = 0; i < GaussLegendre<N>::x.size(); ++i) {
        const double dx = half * GaussLegendre<N>::x[i];
        sum += GaussLegendre<N>::w[i] * (f(mid - dx) + f(mid + dx));
    }
    return half * sum;
}

/// |C'(u)| evaluated inside the given span (one-sided at span ends).
template <class CurveT>
inline double speed_in_span(const CurveT& c, int span, double u) noexcept {
    return c.template derivatives_in_span<1>(span, u)[1].norm();
}

/// Arc length of C over [ua, ub] (clamped into the domain, ua <= ub), by an
/// N-point Gauss-Legendre rule on each knot span piece: splitting at knots
/// keeps the integrand smooth on each piece, where Gauss rules converge fast.
template <int N = 16, class CurveT>
inline double arc_length(const CurveT& c, double ua, double ub) noexcept {
    if (!c.valid()) return 0.0;
    ua = c.clamp_u(ua);
    ub = c.clamp_u(ub);
    if (!(ua < ub)) return 0.0;
    const auto U = c.knots();
    double total = 0.0;
    for (int span = c.span_of(ua); span < c.num_control_points(); ++span) {
        const double a = std::max(ua, U[static_cast<std::size_t>(span)]);
        const double b = std::min(ub, U[static_cast<std::size_t>(span + 1)]);
        if (a >= ub) break;
        if (b > a) total += gauss_legendre_integrate<N>(a, b, [&](double u) { return speed_in_span(c, span, u); });
    }
    return total;
}

/// Arc length of the whole curve.
template <int N = 16, class CurveT>
inline double arc_length(const CurveT& c) noexcept {
    return c.valid() ? arc_length<N>(c, c.u_min(), c.u_max()) : 0.0;
}

struct ArcLengthOptions {
    int max_newton_iterations = 6;  ///< bound on the refinement steps per query
    double relative_tolerance = 1e-12; ///< stop when |s(u) - s| <= this * total length
};

/// Cumulative arc-length table of one curve, for the s -> u and u -> s maps.
/// The table does not keep a reference to the curve: pass the same curve to
/// every query (rebuild after the curve changes). SubPerSpan sub-intervals per
/// nonempty knot span (4 by default: 29 spans of the paper's 32-point cubic
/// give 116 sub-intervals).
template <class CurveT, int SubPerSpan = 4>
class ArcLengthTable {
public:
    static_assert(SubPerSpan >= 1, "need at least one sub-interval per span");
    using Point = typename CurveT::Point;
    static constexpr int max_intervals = (CurveT::max_control_points - CurveT::degree()) * SubPerSpan;

    /// Integrates the curve's length. Fails with invalid_argument for an
    /// empty curve and singular for a curve of zero (or non-finite) length.
    Status build(const CurveT& c) noexcept {
        count_ = 0;
        total_ = 0.0;
        if (!c.valid()) return fail(Errc::invalid_argument, "arc-length table of an empty curve");
        const auto U = c.knots();
        double s = 0.0;
        for (int span = CurveT::degree(); span < c.num_control_points(); ++span) {
            const double a = U[static_cast<std::size_t>(span)];
            const double b = U[static_cast<std::size_t>(span + 1)];
            if (!(b > a)) continue; // repeated knot: empty span
            for (int q = 0; q < SubPerSpan; ++q) {
                const double u0 = a + (b - a) * q / SubPerSpan;
                const double u1 = q + 1 == SubPerSpan ? b : a + (b - a) * (q + 1) / SubPerSpan;
                Interval& iv = iv_[static_cast<std::size_t>(count_++)];
                iv.span = span;
                iv.u0 = u0;
                iv.u1 = u1;
                iv.s0 = s;
                iv.len = gauss_legendre_integrate<8>(u0, u1, [&](double u) { return speed_in_span(c, span, u); });
                iv.speed0 = speed_in_span(c, span, u0);
                iv.speed1 = speed_in_span(c, span, u1);
                s += iv.len;
            }
        }
        total_ = s;
        if (!(total_ > 0.0) || !std::isfinite(total_)) {
            count_ = 0;
            total_ = 0.0;
            return fail(Errc::singular, "curve has zero or non-finite arc length");
        }
        return {};
    }

    bool valid() const noexcept { return count_ > 0; }
    double total_length() const noexcept { return total_; }
    int num_intervals() const noexcept { return count_; }

    /// u -> s: arc length from u_min to u (u clamped to the domain).
    double length_at(const CurveT& c, double u) const noexcept {
        if (count_ == 0) return 0.0;
        u = c.clamp_u(u);
        const Interval& iv = iv_[static_cast<std::size_t>(find_by_u(u))];
        return iv.s0 + partial(c, iv, u);
    }
    /// u -> t = s / L in [0, 1].
    double normalized_at(const CurveT& c, double u) const noexcept { return count_ ? length_at(c, u) / total_ : 0.0; }

    /// s -> u for arc length s (clamped into [0, L]). See the header comment
    /// for the method; at most options.max_newton_iterations quadratures.
    double u_at_length(const CurveT& c, double s, const ArcLengthOptions& options = {}) const noexcept {
        if (count_ == 0) return c.valid() ? c.u_min() : 0.0;
        if (!(s > 0.0)) return iv_[0].u0;
        if (s >= total_) return iv_[static_cast<std::size_t>(count_ - 1)].u1;
        const Interval& iv = iv_[static_cast<std::size_t>(find_by_s(s))];
        double lo = iv.u0;
        double hi = iv.u1;
        double u = hermite_guess(iv, s);
        const double tol = options.relative_tolerance * total_;
        for (int it = 0; it < options.max_newton_iterations; ++it) {
            const double f = iv.s0 + partial(c, iv, u) - s;
            if (std::abs(f) <= tol) break;
            if (f < 0.0) lo = u;
            else hi = u;
            const double df = speed_in_span(c, iv.span, u);
            double next = df > 0.0 ? u - f / df : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi); // Newton left the bracket: bisect
            u = next;
        }
        return u;
    }
    /// t -> u for normalized arc length t in [0, 1].
    double u_at(const CurveT& c, double t, const ArcLengthOptions& options = {}) const noexcept {
        return u_at_length(c, t * total_, options);
    }
    /// The point at normalized arc length t in [0, 1].
    Point point_at_arclength(const CurveT& c, double t, const ArcLengthOptions& options = {}) const noexcept {
        return c.point(u_at(c, t, options));
    }

private:
    struct Interval {
        int span = 0;
        double u0 = 0.0, u1 = 0.0; ///< parameter range, inside knot span `span`
        double s0 = 0.0, len = 0.0; ///< cumulative length at u0, length of the interval
        double speed0 = 0.0, speed1 = 0.0; ///< |C'| at u0 and u1, one-sided within the span
    };

    // Length from iv.u0 to u inside the interval.
    static double partial(const CurveT& c, const Interval& iv, double u) noexcept {
        if (!(u > iv.u0)) return 0.0;
        return gauss_legendre_integrate<8>(iv.u0, u, [&](double v) { return speed_in_span(c, iv.span, v); });
    }
    /// Index of the last interval whose `key` (Interval::s0 or Interval::u0)
    /// is <= value; both keys increase along the table.
    int last_interval_with(double Interval::*key, double value) const noexcept {
        int lo = 0;
        int hi = count_ - 1;
        while (lo < hi) {
            const int mid = (lo + hi + 1) / 2;
            if (iv_[static_cast<std::size_t>(mid)].*key <= value) lo = mid;
            else hi = mid - 1;
        }
        return lo;
    }
    int find_by_s(double s) const noexcept { return last_interval_with(&Interval::s0, s); }
    int find_by_u(double u) const noexcept { return last_interval_with(&Interval::u0, u); }
    // Cubic Hermite interpolation of u(s) on the interval with slopes
    // du/ds = 1/|C'| at the ends; falls back to linear when the slopes would
    // make it non-monotone (Fritsch-Carlson: alpha^2 + beta^2 <= 9) or are
    // undefined (zero speed).
    static double hermite_guess(const Interval& iv, double s) noexcept {
        const double h = iv.len;
        const double du = iv.u1 - iv.u0;
        if (!(h > 0.0)) return iv.u0;
        const double t = (s - iv.s0) / h;
        const double alpha = iv.speed0 > 0.0 ? h / (iv.speed0 * du) : 1e300;
        const double beta = iv.speed1 > 0.0 ? h / (iv.speed1 * du) : 1e300;
        if (!(alpha * alpha + beta * beta <= 9.0)) return iv.u0 + t * du;
        const double t2 = t * t;
        const double t3 = t2 * t;
        const double h10 = t3 - 2.0 * t2 + t;
        const double h01 = -2.0 * t3 + 3.0 * t2;
        const double h11 = t3 - t2;
        return iv.u0 + du * (h10 * alpha + h01 + h11 * beta);
    }

    std::array<Interval, static_cast<std::size_t>(max_intervals)> iv_{};
    int count_ = 0;
    double total_ = 0.0;
};

} // namespace sb::nurbs
