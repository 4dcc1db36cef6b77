#pragma once
// A fixed-capacity NURBS curve in 2D or 3D, evaluated in homogeneous
// coordinates (The NURBS Book, chapters 3-4).
//
// The thread model of the paper (Methods, module 3) is a NURBS curve with 32
// control points; capacity is therefore a template parameter and everything
// lives inline: no heap, no dynamic Eigen types, copyable by value.
//
// Storage: the weighted control points Pw_i = (w_i P_i, w_i) of A4.1, and the
// knot vector U = {u_0..u_m}, m = n + p + 1, with n + 1 control points.
#include <array>
#include <cmath>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/nurbs/basis.hpp"

namespace sb::nurbs {

namespace detail {
/// Binomial coefficient for the small orders A4.2 needs.
constexpr double binomial(int n, int k) noexcept {
    double r = 1.0;
    for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
    return r;
}
} // namespace detail

/// A3.2 CurveDerivsAlg1, applied to the homogeneous curve Cw(u): derivatives
/// of order 0..D at u, given the span of u. Orders above the degree are zero.
template <int P, int D, class HPoint>
inline std::array<HPoint, D + 1> curve_derivs_alg1(int span, double u, std::span<const HPoint> Pw,
                                                   std::span<const double> U) noexcept {
    BasisDerivatives<P, D> nders;
    ders_basis_funs<P, D>(span, u, U, nders);
    std::array<HPoint, D + 1> CKw;
    const auto first = static_cast<std::size_t>(span - P);
    for (std::size_t k = 0; k <= static_cast<std::size_t>(D); ++k) {
        CKw[k].setZero();
        for (std::size_t j = 0; j <= static_cast<std::size_t>(P); ++j) CKw[k] += nders[k][j] * Pw[first + j];
    }
    return CKw;
}

/// A4.2 RatCurveDerivs: derivatives of the rational curve C = A / w from the
/// homogeneous derivatives (A^(k), w^(k)), by the Leibniz rule
/// C^(k) = (A^(k) - sum_{i=1..k} binom(k,i) w^(i) C^(k-i)) / w.
template <int Dim, int D, class HPoint>
inline std::array<Eigen::Matrix<double, Dim, 1>, D + 1> rat_curve_derivs(const std::array<HPoint, D + 1>& CKw) noexcept {
    std::array<Eigen::Matrix<double, Dim, 1>, D + 1> CK;
    const double w0 = CKw[0][Dim];
    for (std::size_t k = 0; k <= static_cast<std::size_t>(D); ++k) {
        Eigen::Matrix<double, Dim, 1> v = CKw[k].template head<Dim>();
        for (std::size_t i = 1; i <= k; ++i)
            v -= detail::binomial(static_cast<int>(k), static_cast<int>(i)) * CKw[i][Dim] * CK[k - i];
        CK[k] = v / w0;
    }
    return CK;
}

/// A NURBS curve of degree P in Dim dimensions with at most MaxCtrl control
/// points. Default-constructed it is empty (valid() is false); fill it with
/// assign() (validating) or by a fitter.
template <int Dim, int MaxCtrl, int P = 3>
class Curve {
public:
    static_assert(Dim >= 1, "dimension must be positive");
    static_assert(P >= 1, "degree must be at least 1");
    static_assert(MaxCtrl >= P + 1, "a degree-P curve needs at least P+1 control points");

    static constexpr int dimension = Dim;
    static constexpr int max_control_points = MaxCtrl;
    static constexpr int max_knots = MaxCtrl + P + 1;
    using Point = Eigen::Matrix<double, Dim, 1>;
    using HPoint = Eigen::Matrix<double, Dim + 1, 1>;

    Curve() = default;

    /// Sets control points, weights (empty span: all 1, a non-rational
    /// B-spline) and knots. Validates everything and leaves the curve as it
    /// was on failure: count in [P+1, MaxCtrl], finite values, weights > 0,
    /// knots non-decreasing with count + P + 1 entries, nonempty first and
    /// last spans (u_p < u_{p+1}, u_n < u_{n+1}, so both domain ends have a
    /// well-defined span) and interior multiplicity at most P.
    Status assign(std::span<const Point> ctrl, std::span<const double> weights, std::span<const double> knots) noexcept {
        const auto n = ctrl.size();
        if (n > static_cast<std::size_t>(MaxCtrl)) return fail(Errc::capacity_exceeded, "more control points than the curve's capacity");
        if (n < static_cast<std::size_t>(P + 1)) return fail(Errc::invalid_argument, "a degree-p curve needs at least p+1 control points");
        if (!weights.empty() && weights.size() != n) return fail(Errc::invalid_argument, "weights must be empty or one per control point");
        if (knots.size() != n + static_cast<std::size_t>(P + 1)) return fail(Errc::invalid_argument, "knot count must be control points + degree + 1");
        for (std::size_t i = 0; i < n; ++i) {
            if (!ctrl[i].allFinite()) return fail(Errc::invalid_argument, "non-finite control point");
            if (!weights.empty() && !(weights[i] > 0.0 && std::isfinite(weights[i])))
                return fail(Errc::invalid_argument, "weights must be finite and positive");
        }
        for (std::size_t i = 0; i < knots.size(); ++i) {
            if (!std::isfinite(knots[i])) return fail(Errc::invalid_argument, "non-finite knot");
            if (i > 0 && knots[i] < knots[i - 1]) return fail(Errc::invalid_argument, "knots must be non-decreasing");
        }
        constexpr auto p = static_cast<std::size_t>(P);
        if (!(knots[p] < knots[p + 1]) || !(knots[n - 1] < knots[n]))
            return fail(Errc::invalid_argument, "first and last knot spans of the domain must be nonempty");
        for (std::size_t i = p + 1, run = 1; i < n; ++i) {
            run = knots[i] == knots[i - 1] ? run + 1 : 1;
            if (run > p) return fail(Errc::invalid_argument, "interior knot multiplicity exceeds the degree");
        }
        count_ = static_cast<int>(n);
        for (std::size_t i = 0; i < n; ++i) {
            const double w = weights.empty() ? 1.0 : weights[i];
            pw_[i].template head<Dim>() = w * ctrl[i];
            pw_[i][Dim] = w;
        }
        for (std::size_t i = 0; i < knots.size(); ++i) knots_[i] = knots[i];
        return {};
    }

    // ---- export accessors (the result file stores degree, K x Dim control
    // points, K x 1 weights and the 1 x L knot vector) ----
    static constexpr int degree() noexcept { return P; }
    bool valid() const noexcept { return count_ > 0; }
    int num_control_points() const noexcept { return count_; }
    int num_knots() const noexcept { return count_ > 0 ? count_ + P + 1 : 0; }
    Point control_point(int i) const noexcept { return pw_[idx(i)].template head<Dim>() / pw_[idx(i)][Dim]; }
    double weight(int i) const noexcept { return pw_[idx(i)][Dim]; }
    double knot(int i) const noexcept { return knots_[idx(i)]; }
    std::span<const double> knots() const noexcept { return {knots_.data(), static_cast<std::size_t>(num_knots())}; }
    std::span<const HPoint> weighted_control_points() const noexcept {
        return {pw_.data(), static_cast<std::size_t>(count_)};
    }
    /// The domain [u_p, u_{n+1}].
    double u_min() const noexcept { return knots_[static_cast<std::size_t>(P)]; }
    double u_max() const noexcept { return knots_[static_cast<std::size_t>(count_)]; }

    /// Clamps u into the domain; NaN maps to u_min so evaluation never
    /// indexes outside the arrays.
    double clamp_u(double u) const noexcept {
        if (!(u > u_min())) return u_min();
        if (u > u_max()) return u_max();
        return u;
    }
    /// A2.1 on this curve's knots (u clamped into the domain).
    int span_of(double u) const noexcept { return find_span(count_ - 1, P, clamp_u(u), knots()); }

    /// A4.1 CurvePoint: C(u) = (sum N_i,p(u) Pw_i) projected from homogeneous
    /// space. u is clamped into the domain. Precondition: valid().
    Point point(double u) const noexcept {
        u = clamp_u(u);
        return point_in_span(span_of(u), u);
    }
    /// A4.1 with the span already known (u must lie in it).
    Point point_in_span(int span, double u) const noexcept {
        BasisValues<P> N;
        basis_funs<P>(span, u, knots(), N);
        HPoint cw = HPoint::Zero();
        const auto first = static_cast<std::size_t>(span - P);
        for (std::size_t j = 0; j <= static_cast<std::size_t>(P); ++j) cw += N[j] * pw_[first + j];
        return cw.template head<Dim>() / cw[Dim];
    }

    /// A3.2 + A4.2: C(u), C'(u), ..., C^(D)(u) of the rational curve.
    /// u is clamped into the domain. Precondition: valid().
    template <int D>
    std::array<Point, D + 1> derivatives(double u) const noexcept {
        u = clamp_u(u);
        return derivatives_in_span<D>(span_of(u), u);
    }
    /// As derivatives(), with the span given: lets a caller evaluate one-sided
    /// derivatives at a knot (e.g. the end of a span) or skip the search.
    template <int D>
    std::array<Point, D + 1> derivatives_in_span(int span, double u) const noexcept {
        const auto CKw = curve_derivs_alg1<P, D, HPoint>(span, u, weighted_control_points(), knots());
        return rat_curve_derivs<Dim, D, HPoint>(CKw);
    }

private:
    static std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }

    std::array<HPoint, MaxCtrl> pw_{};
    std::array<double, max_knots> knots_{};
    int count_ = 0;
};

/// The name docs/architecture.md uses.
template <int Dim, int MaxCtrl, int P = 3>
using NurbsCurve = Curve<Dim, MaxCtrl, P>;
template <int MaxCtrl, int P = 3>
using Curve2d = Curve<2, MaxCtrl, P>;
template <int MaxCtrl, int P = 3>
using Curve3d = Curve<3, MaxCtrl, P>;

} // namespace sb::nurbs
