#pragma once
// Least-squares approximation of data points by a B-spline curve with a fixed
// number of control points and clamped ends (The NURBS Book, section 9.4.1,
// A9.7-style), plus an optional smoothness term. This is how the paper fits
// its 32-control-point thread model to traces and triangulated points.
//
// Problem: given Q_0..Q_m with parameters ubar_k and the knots of eq. 9.69,
// find P_0..P_n with P_0 = Q_0, P_n = Q_m minimising
//
//   E = 1/(m+1) sum_k |Q_k - C(ubar_k)|^2 + lambda sum_{i=1}^{n-1} |P_{i-1} - 2 P_i + P_{i+1}|^2.
//
// The first term is the book's (normalised by the number of points, so lambda
// does not depend on how densely the thread was sampled); the second
// penalises second differences of the control polygon, which damps the
// wiggles noisy traces would otherwise put into 32 free control points.
// lambda is dimensionless (both terms are squared lengths); 0 gives the
// plain least-squares fit of the book.
//
// Normal equations: (N^T N + mu D^T D) P = N^T R - mu D^T D_fixed, with
// mu = lambda (m+1), N the (m-1) x (n-1) matrix of interior basis values and
// R_k = Q_k - N_0(u_k) Q_0 - N_n(u_k) Q_m. Both matrices are banded, half-
// bandwidth max(p, 2); they are assembled directly in band storage and
// solved by banded Cholesky. The result is non-rational (all weights 1).
#include <algorithm>
#include <array>
#include <cmath>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/nurbs/banded_cholesky.hpp"
#include "suturebox/nurbs/basis.hpp"
#include "suturebox/nurbs/curve.hpp"
#include "suturebox/nurbs/parametrize.hpp"

namespace sb::nurbs {

struct FitOptions {
    int num_control_points = 32; ///< the paper's choice
    Parametrization parametrization = Parametrization::chord_length;
    double smoothing = 0.0; ///< lambda above; >= 0
    /// Knot placement. 0: the book's (eq. 9.69, the same number of data
    /// points in every span). w > 0: a data point counts as 1 + w x theta
    /// points, theta the angle (radians) the data turn through over
    /// kTurnWindow points either side of it, so the spans crowd where the
    /// thread bends sharply (a small loop or a cusp on a long thread, which
    /// evenly spread spans smooth away) and spread out where it runs
    /// straight. Each span keeps at least kMinSpanPoints points. The
    /// number of control points is unchanged.
    double knot_turn_weight = 0.0;
};

/// Data points either side over which the fitter measures a turn, and the
/// fewest data points a span keeps, for FitOptions::knot_turn_weight.
inline constexpr int kTurnWindow = 3;
inline constexpr double kMinSpanPoints = 2.0;

/// Workspace and algorithm in one: holds scratch for up to MaxPts data points
/// and MaxCtrl control points (allocate it once, e.g. as a member; it is a
/// few kilobytes per 100 points). fit() allocates nothing.
template <int Dim, int MaxCtrl, int MaxPts, int P = 3>
class CurveFitter {
public:
    static_assert(MaxPts > MaxCtrl, "a least-squares fit needs more points than control points");
    using CurveT = Curve<Dim, MaxCtrl, P>;
    using Point = typename CurveT::Point;
    static constexpr int max_points = MaxPts;

    /// Parametrizes the points (options.parametrization), builds the knot
    /// vector and fits. Errors (nothing in `out` changes on failure):
    ///  - capacity_exceeded: more points than MaxPts or control points than MaxCtrl;
    ///  - invalid_argument: fewer data points than control points + 1, fewer
    ///    than p+1 control points, bad smoothing, NaN/Inf in the data, or
    ///    repeated points collapsing a knot span;
    ///  - singular: all points coincide, or the normal equations are singular.
    Status fit(std::span<const Point> pts, const FitOptions& options, CurveT& out) noexcept {
        last_count_ = 0; // params_ is overwritten below: no stale parameters() after a failure
        if (Status s = check_sizes(pts.size(), options); !s) return s;
        auto params = std::span<double>(params_.data(), pts.size());
        if (Status s = parametrize(pts, options.parametrization, params); !s) return s;
        return fit_parametrized(pts, options, out);
    }

    /// As fit(), with caller-chosen parameters (non-decreasing, one per
    /// point; the curve's domain becomes [params.front(), params.back()]).
    Status fit_with_parameters(std::span<const Point> pts, std::span<const double> params, const FitOptions& options,
                               CurveT& out) noexcept {
        last_count_ = 0; // as in fit()
        if (Status s = check_sizes(pts.size(), options); !s) return s;
        if (params.size() != pts.size()) return fail(Errc::invalid_argument, "one parameter per data point required");
        for (std::size_t k = 0; k < pts.size(); ++k) {
            if (!pts[k].allFinite()) return fail(Errc::invalid_argument, "non-finite data point");
            params_[k] = params[k];
        }
        return fit_parametrized(pts, options, out);
    }

    /// The data parameters of the last fit (ubar_k); empty when the last
    /// call failed.
    std::span<const double> parameters() const noexcept { return {params_.data(), last_count_}; }

private:
    static constexpr int kBand = P > 2 ? P : 2;

    Status check_sizes(std::size_t count, const FitOptions& o) const noexcept {
        if (o.num_control_points > MaxCtrl) return fail(Errc::capacity_exceeded, "more control points than the fitter's capacity");
        if (o.num_control_points < P + 1) return fail(Errc::invalid_argument, "need at least p+1 control points");
        if (count > static_cast<std::size_t>(MaxPts)) return fail(Errc::capacity_exceeded, "more data points than the fitter's capacity");
        if (count <= static_cast<std::size_t>(o.num_control_points))
            return fail(Errc::invalid_argument, "need more data points than control points");
        if (!(o.smoothing >= 0.0) || !std::isfinite(o.smoothing)) return fail(Errc::invalid_argument, "smoothing must be finite and >= 0");
        if (!(o.knot_turn_weight >= 0.0) || !std::isfinite(o.knot_turn_weight))
            return fail(Errc::invalid_argument, "knot_turn_weight must be finite and >= 0");
        return {};
    }

    // Expects params_[0..count) filled and sizes checked.
    Status fit_parametrized(std::span<const Point> pts, const FitOptions& o, CurveT& out) noexcept {
        const int count = static_cast<int>(pts.size());
        const int m = count - 1;
        const int n = o.num_control_points - 1;
        const auto ubar = std::span<const double>(params_.data(), pts.size());
        const auto U = std::span<double>(knots_.data(), static_cast<std::size_t>(n + P + 2));
        if (o.knot_turn_weight > 0.0) {
            const auto W = std::span<double>(cumulative_.data(), pts.size());
            double prev_w = 1.0;
            W[0] = 0.0;
            for (int k = 0; k <= m; ++k) {
                const Point a = pts[static_cast<std::size_t>(std::max(0, k - kTurnWindow))];
                const Point b = pts[static_cast<std::size_t>(k)];
                const Point c = pts[static_cast<std::size_t>(std::min(m, k + kTurnWindow))];
                const Point in = b - a, out_dir = c - b;
                const double ni = in.norm(), no = out_dir.norm();
                double turn = 0.0;
                if (ni > 1e-12 && no > 1e-12) turn = std::acos(std::clamp(in.dot(out_dir) / (ni * no), -1.0, 1.0));
                const double w = 1.0 + o.knot_turn_weight * turn;
                if (k > 0) W[static_cast<std::size_t>(k)] = W[static_cast<std::size_t>(k - 1)] + 0.5 * (prev_w + w);
                prev_w = w;
            }
            if (Status s = weighted_approximation_knots<P>(ubar, W, n + 1, kMinSpanPoints, U); !s) return s;
        } else if (Status s = approximation_knots<P>(ubar, n + 1, U); !s) {
            return s;
        }

        const Point& q0 = pts.front();
        const Point& qm = pts.back();
        // Unknowns are P_1..P_{n-1}: system index i-1 for control point i.
        if (Status s = sys_.reset(n - 1); !s) return s;

        // Data term, rows k = 1..m-1 (rows 0 and m are zero: N_0(u_0) = 1,
        // N_n(u_m) = 1 and the end points are fixed).
        BasisValues<P> N;
        for (int k = 1; k < m; ++k) {
            const double u = ubar[static_cast<std::size_t>(k)];
            const int span = find_span(n, P, u, U);
            basis_funs<P>(span, u, U, N);
            const int first = span - P; // control index of N[0]
            Point r = pts[static_cast<std::size_t>(k)];
            if (first == 0) r -= N[0] * q0;
            if (span == n) r -= N[P] * qm;
            for (int a = 0; a <= P; ++a) {
                const int ia = first + a;
                if (ia < 1 || ia > n - 1) continue;
                const double na = N[static_cast<std::size_t>(a)];
                sys_.rhs(ia - 1) += na * r;
                for (int b = 0; b <= a; ++b) {
                    const int ib = first + b;
                    if (ib < 1) continue;
                    sys_.lower(ia - 1, ib - 1) += na * N[static_cast<std::size_t>(b)];
                }
            }
        }

        // Smoothness term: mu * sum_i |P_{i-1} - 2 P_i + P_{i+1}|^2.
        const double mu = o.smoothing * (m + 1);
        if (mu > 0.0) {
            constexpr std::array<double, 3> c{1.0, -2.0, 1.0};
            for (int i = 1; i <= n - 1; ++i) {
                for (int a = 0; a < 3; ++a) {
                    const int ia = i - 1 + a;
                    if (ia < 1 || ia > n - 1) continue;
                    for (int b = 0; b < 3; ++b) {
                        const int ib = i - 1 + b;
                        const double coef = mu * c[static_cast<std::size_t>(a)] * c[static_cast<std::size_t>(b)];
                        if (ib == 0) sys_.rhs(ia - 1) -= coef * q0;
                        else if (ib == n) sys_.rhs(ia - 1) -= coef * qm;
                        else if (ib <= ia) sys_.lower(ia - 1, ib - 1) += coef;
                    }
                }
            }
        }

        if (Status s = sys_.solve(); !s) return s;
        ctrl_[0] = q0;
        for (int i = 1; i < n; ++i) ctrl_[static_cast<std::size_t>(i)] = sys_.solution(i - 1);
        ctrl_[static_cast<std::size_t>(n)] = qm;
        for (int i = 0; i <= n; ++i)
            if (!ctrl_[static_cast<std::size_t>(i)].allFinite()) return fail(Errc::singular, "fit produced non-finite control points");
        if (Status s = out.assign(std::span<const Point>(ctrl_.data(), static_cast<std::size_t>(n + 1)), {}, U); !s) return s;
        last_count_ = pts.size();
        return {};
    }

    std::array<double, MaxPts> params_{};
    std::array<double, MaxPts> cumulative_{}; // knot_turn_weight's cumulative weights
    std::array<double, MaxCtrl + P + 1> knots_{};
    std::array<Point, MaxCtrl> ctrl_{};
    BandedSpdSystem<MaxCtrl, kBand, Dim> sys_{};
    std::size_t last_count_ = 0;
};

template <int MaxCtrl, int MaxPts, int P = 3>
using CurveFitter2d = CurveFitter<2, MaxCtrl, MaxPts, P>;
template <int MaxCtrl, int MaxPts, int P = 3>
using CurveFitter3d = CurveFitter<3, MaxCtrl, MaxPts, P>;

} // namespace sb::nurbs
