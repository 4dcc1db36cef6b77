#pragma once
// Distance from a point to a line segment, in 2D or 3D: the tracker's trace
// agreement and the evaluation's centre-line and coverage figures share it.
#include <algorithm>

namespace sb::geo {

/// |p - q| for q the point of segment [a, b] nearest to p (a degenerate
/// segment is its end point).
template <class Vec>
double segment_distance(const Vec& p, const Vec& a, const Vec& b) noexcept {
    const Vec ab = b - a;
    const double len2 = ab.squaredNorm();
    if (!(len2 > 0.0)) return (p - a).norm();
    const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
    return (a + t * ab - p).norm();
}

} // namespace sb::geo
