#pragma once
// Closest-point projection of a point onto a NURBS curve (The NURBS Book,
// section 6.1, "point inversion and projection"), as used for the paper's
// correction vectors (Methods, module 4).
//
// Method: a coarse start, then Newton on f(u) = C'(u) . (C(u) - P) = 0,
//   u_{i+1} = u_i - f(u_i) / (C''(u_i) . (C(u_i) - P) + |C'(u_i)|^2),
// clamped to the domain [u_min, u_max] (the thread is an open curve), with
// the book's three stopping tests: point coincidence |C - P| <= eps1, zero
// cosine |C' . (C - P)| / (|C'| |C - P|) <= eps2, and a parameter step that no
// longer moves the point, |(u_{i+1} - u_i) C'| <= eps1 (this last one also
// ends the iteration when clamping pins u at an end).
// The start comes from a polyline of the curve sampled at S points per knot
// span: the segments nearest to P, with u interpolated along them. Newton
// runs from the two best local minima of the segment distance (not just the
// nearest segment): when two parts of the thread are almost equally close, or
// the nearest polyline vertex is shared by two segments, the polyline alone
// cannot tell which basin holds the true minimum. The polyline is built once
// per curve (Projector) and reused for every query, which is what makes
// projecting 200 points cheap.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb::nurbs {

struct ProjectOptions {
    int max_iterations = 10;        ///< bound on Newton steps
    double point_tolerance = 0.0;   ///< eps1 (length units); <= 0: 1e-12 x the control polygon's extent
    double cosine_tolerance = 1e-12; ///< eps2
};

template <class Point>
struct Projection {
    double u = 0.0;
    Point point = Point::Zero();
    double distance = 0.0;
    int iterations = 0; ///< Newton steps taken, <= max_iterations
    /// ok; not_converged (u/point/distance still hold the best found);
    /// invalid_argument (non-finite query or empty curve: nothing found).
    Error error{};
    bool ok() const noexcept { return error.code == Errc::ok; }
};

/// The coarse polyline of one curve plus the Newton refinement. Like the
/// arc-length table it holds no reference to the curve: pass the same curve
/// to project() that was passed to build().
template <class CurveT, int SamplesPerSpan = 4>
class Projector {
public:
    static_assert(SamplesPerSpan >= 1, "need at least one sample per span");
    using Point = typename CurveT::Point;
    static constexpr int max_samples = (CurveT::max_control_points - CurveT::degree()) * SamplesPerSpan + 1;

    Status build(const CurveT& c) noexcept {
        count_ = 0;
        if (!c.valid()) return fail(Errc::invalid_argument, "projection onto an empty curve");
        const auto U = c.knots();
        for (int span = CurveT::degree(); span < c.num_control_points(); ++span) {
            const double a = U[static_cast<std::size_t>(span)];
            const double b = U[static_cast<std::size_t>(span + 1)];
            if (!(b > a)) continue;
            for (int q = 0; q < SamplesPerSpan; ++q) push(c, span, a + (b - a) * q / SamplesPerSpan);
        }
        push(c, c.num_control_points() - 1, c.u_max());
        // How far the polyline strays from the curve: the midpoint gap of
        // each segment, with a safety factor (the chord error of a smooth arc
        // peaks near the middle). Used only to skip hopeless second starts.
        deviation_ = 0.0;
        for (int i = 0; i + 1 < count_; ++i) {
            const auto ui = static_cast<std::size_t>(i);
            const Point mid = c.point(0.5 * (u_[ui] + u_[ui + 1]));
            deviation_ = std::max(deviation_, (mid - 0.5 * (pts_[ui] + pts_[ui + 1])).norm());
        }
        deviation_ *= 2.0;
        // Scale for the default eps1: the extent of the control polygon.
        Point lo = c.control_point(0);
        Point hi = lo;
        for (int i = 1; i < c.num_control_points(); ++i) {
            lo = lo.cwiseMin(c.control_point(i));
            hi = hi.cwiseMax(c.control_point(i));
        }
        extent_ = (hi - lo).norm();
        return {};
    }
    bool valid() const noexcept { return count_ > 0; }

    /// Closest point on c to p; see the header comment. Never fails hard:
    /// when the iteration bound is hit (or Newton cannot make progress), the
    /// best point found is returned with error not_converged. The bound
    /// applies to each of the (at most two) Newton runs; `iterations` is that
    /// of the returned one.
    Projection<Point> project(const CurveT& c, const Point& p, const ProjectOptions& options = {}) const noexcept {
        Projection<Point> best;
        if (count_ == 0 || !c.valid()) {
            best.error = Error{Errc::invalid_argument, "projector not built"};
            return best;
        }
        if (!p.allFinite()) {
            best.error = Error{Errc::invalid_argument, "non-finite query point"};
            return best;
        }
        const double eps1 = options.point_tolerance > 0.0 ? options.point_tolerance : 1e-12 * std::max(extent_, 1e-300);
        const double eps2 = options.cosine_tolerance;

        const Starts starts = coarse_starts(p);
        Projection<Point> result = newton(c, p, starts.u[0], eps1, eps2, options);
        // The second basin can only win if its polyline distance, less the
        // polyline's deviation from the curve, beats the first result.
        if (starts.count > 1 && (!result.ok() || std::sqrt(starts.d2[1]) - deviation_ < result.distance)) {
            const Projection<Point> other = newton(c, p, starts.u[1], eps1, eps2, options);
            // Prefer a converged result; among equals, the nearer.
            if ((other.ok() && !result.ok()) || (other.ok() == result.ok() && other.distance < result.distance)) result = other;
        }
        return result;
    }

private:
    struct Starts {
        std::array<double, 2> u{};
        std::array<double, 2> d2{}; ///< squared polyline distances
        int count = 0;
    };

    // Bounded, clamped Newton from u (see the header comment).
    static Projection<Point> newton(const CurveT& c, const Point& p, double u, double eps1, double eps2,
                                    const ProjectOptions& options) noexcept {
        Projection<Point> best;
        best.u = u;
        best.distance = std::numeric_limits<double>::infinity();
        const double a = c.u_min();
        const double b = c.u_max();
        const char* reason = "closest point: Newton iteration bound reached";
        int it = 0;
        for (;; ++it) {
            const auto d = c.template derivatives<2>(u);
            const Point diff = d[0] - p;
            const double dist = diff.norm();
            // Near the minimum the distance is flat to rounding, so "best by
            // distance" is only the fallback; a converged iterate is returned as is.
            const Projection<Point> here{u, d[0], dist, it, Error{}};
            if (dist < best.distance) best = here;
            if (dist <= eps1) return here; // point coincidence
            const double num = d[1].dot(diff);
            const double speed = d[1].norm();
            if (std::abs(num) <= eps2 * speed * dist) return here; // zero cosine
            if (it >= options.max_iterations) break;
            const double den = d[2].dot(diff) + speed * speed;
            if (!(den > 0.0)) { // not a minimum direction: keep the best found
                reason = "closest point: Newton step undefined (not near a minimum)";
                break;
            }
            double next = u - num / den;
            next = next < a ? a : (next > b ? b : next);
            if (std::abs(next - u) * speed <= eps1) { // the step no longer moves the point
                if (next == u) return here; // e.g. pinned at a clamped end
                const Point q = c.point(next);
                return Projection<Point>{next, q, (q - p).norm(), it + 1, Error{}};
            }
            u = next;
        }
        best.iterations = it; // Newton steps taken
        best.error = Error{Errc::not_converged, reason};
        return best;
    }

    void push(const CurveT& c, int span, double u) noexcept {
        u_[static_cast<std::size_t>(count_)] = u;
        pts_[static_cast<std::size_t>(count_)] = c.point_in_span(span, u);
        ++count_;
    }

    // The two best local minima (over segments) of the distance from p to
    // the polyline; u interpolated linearly along each segment.
    Starts coarse_starts(const Point& p) const noexcept {
        Starts st;
        if (count_ == 1) {
            st.u[0] = u_[0];
            st.count = 1;
            return st;
        }
        const int segments = count_ - 1;
        std::array<double, 2> best_d2{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
        double prev_d2 = std::numeric_limits<double>::infinity();
        double prev_u = 0.0;
        bool prev_descending = true; // d(i-1) < d(i-2), i.e. we came down into i-1
        for (int i = 0; i <= segments; ++i) {
            double d2 = std::numeric_limits<double>::infinity();
            double u = 0.0;
            if (i < segments) {
                const auto ui = static_cast<std::size_t>(i);
                const Point& a = pts_[ui];
                const Point ab = pts_[ui + 1] - a;
                const double len2 = ab.squaredNorm();
                double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
                t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
                d2 = (a + t * ab - p).squaredNorm();
                u = u_[ui] + t * (u_[ui + 1] - u_[ui]);
            }
            // Segment i-1 is a local minimum if it is below its left neighbour
            // and not above its right one (a plateau counts once).
            if (i > 0 && prev_descending && prev_d2 <= d2) {
                if (prev_d2 < best_d2[0]) {
                    best_d2[1] = best_d2[0];
                    st.u[1] = st.u[0];
                    best_d2[0] = prev_d2;
                    st.u[0] = prev_u;
                } else if (prev_d2 < best_d2[1]) {
                    best_d2[1] = prev_d2;
                    st.u[1] = prev_u;
                }
            }
            prev_descending = i == 0 || d2 < prev_d2;
            prev_d2 = d2;
            prev_u = u;
        }
        st.count = best_d2[1] < std::numeric_limits<double>::infinity() ? 2 : 1;
        st.d2 = best_d2;
        return st;
    }

    std::array<double, static_cast<std::size_t>(max_samples)> u_{};
    std::array<Point, static_cast<std::size_t>(max_samples)> pts_{};
    int count_ = 0;
    double extent_ = 0.0;
    double deviation_ = 0.0;
};

/// One-off projection: builds the coarse polyline on the stack, then
/// projects. For many points onto one curve, build a Projector once.
template <class CurveT>
inline Projection<typename CurveT::Point> closest_point(const CurveT& c, const typename CurveT::Point& p,
                                                        const ProjectOptions& options = {}) noexcept {
    Projector<CurveT> projector;
    if (Status s = projector.build(c); !s) {
        Projection<typename CurveT::Point> r;
        r.error = s.error();
        return r;
    }
    return projector.project(c, p, options);
}

} // namespace sb::nurbs
