// See thread_layout.hpp. Runs once per scenario, not in the cycle, but it
// still allocates nothing and every loop is bounded by the output capacity.
#include "suturebox/sim/thread_layout.hpp"

#include <algorithm>
#include <cmath>

namespace sb::sim {

namespace {

// Squared distance between 2D segments a0-a1 and b0-b1 (0 when they cross).
double seg2_dist2(const Eigen::Vector2d& a0, const Eigen::Vector2d& a1, const Eigen::Vector2d& b0,
                  const Eigen::Vector2d& b1) noexcept {
    const auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); };
    const Eigen::Vector2d da = a1 - a0, db = b1 - b0;
    const double d1 = cross(db, a0 - b0), d2 = cross(db, a1 - b0), d3 = cross(da, b0 - a0), d4 = cross(da, b1 - a0);
    if (((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0))) return 0.0;
    const auto pt_seg = [](const Eigen::Vector2d& p, const Eigen::Vector2d& s0, const Eigen::Vector2d& s1) {
        const Eigen::Vector2d e = s1 - s0;
        const double ee = e.squaredNorm();
        const double t = ee > 0.0 ? std::clamp((p - s0).dot(e) / ee, 0.0, 1.0) : 0.0;
        return (s0 + t * e - p).squaredNorm();
    };
    return std::min({pt_seg(a0, b0, b1), pt_seg(a1, b0, b1), pt_seg(b0, a0, a1), pt_seg(b1, a0, a1)});
}

} // namespace

Status make_straight_polyline(const Eigen::Vector3d& start, const Eigen::Vector3d& direction, double length_mm,
                              ThreadPolyline& out) noexcept {
    const double dn = direction.norm();
    if (!(dn > 0.0) || !(length_mm > 0.0) || !std::isfinite(length_mm)) return fail(Errc::invalid_argument, "bad straight polyline");
    out.size = 2;
    out.points[0] = start;
    out.points[1] = start + (length_mm + 5.0) / dn * direction;
    return {};
}

Status make_draped_polyline(const Phantom& ph, const ThreadParams& params, const DrapeSpec& spec, Rng& rng,
                            ThreadPolyline& out) noexcept {
    out.size = 0;
    const double r = 0.5 * params.diameter_mm;
    const double top = ph.thickness + r;
    const Eigen::Vector3d wound = ph.wound_world() + Eigen::Vector3d(0.0, 0.0, r);
    const Eigen::Vector3d& a = spec.anchor;
    if (!(spec.point_spacing_mm >= 0.2 && spec.point_spacing_mm <= 10.0) || !(spec.loop_radius_mm >= 2.0) ||
        !(spec.curvature_corr_mm > 0.0) || !(spec.curvature_sigma >= 0.0) || !(spec.needle_sag_mm >= 0.0))
        return fail(Errc::invalid_argument, "drape spec out of range");
    if (!(a.z() > ph.surface_height(a.head<2>()) + r + 3.0) || !(a.z() > wound.z() + 3.0))
        return fail(Errc::invalid_argument, "anchor must be above the pad surface and the wound");
    const auto push = [&out](const Eigen::Vector3d& p) -> bool {
        if (out.size == kThreadLayoutMaxPoints) return false;
        out.points[out.size++] = p;
        return true;
    };
    const double ds = spec.point_spacing_mm;

    // Needle side: anchor -> wound, sagging by at most a fifth of the drop
    // (so it stays above the skin next to the wound).
    const double run = (wound - a).norm();
    const double sag = std::min(spec.needle_sag_mm, 0.2 * (a.z() - wound.z()));
    const int nn = std::max(2, static_cast<int>(std::ceil(run / ds)));
    for (int i = 0; i < nn; ++i) { // the wound point itself starts the tail
        const double u = static_cast<double>(i) / nn;
        if (!push(a + u * (wound - a) - Eigen::Vector3d(0.0, 0.0, 4.0 * sag * u * (1.0 - u))))
            return fail(Errc::capacity_exceeded, "draped polyline needs more points");
    }
    double arc = run + 8.0 * sag * sag / (3.0 * std::max(run, 1.0)); // parabola's extra length
    const std::size_t tail_start = out.size;
    if (!push(wound)) return fail(Errc::capacity_exceeded, "draped polyline needs more points");

    // Tail: a 2D curve of smoothly random curvature (Ornstein-Uhlenbeck in
    // arc length), laid on whatever surface is under it.
    const double target = 1.06 * params.length_mm + 5.0;
    const double rho = std::exp(-ds / spec.curvature_corr_mm);
    const double kick = spec.curvature_sigma * std::sqrt(1.0 - rho * rho);
    double heading = rng.uniform(0.0, 2.0 * M_PI);
    double kappa = rng.normal(0.0, spec.curvature_sigma);
    const bool loop = rng.chance(spec.loop_probability);
    const double tail_len = target - arc;
    const double loop_at = rng.uniform(0.15, 0.5) * tail_len;
    const double loop_arc = 2.0 * M_PI * spec.loop_radius_mm;
    const double loop_sign = rng.chance(0.5) ? 1.0 : -1.0;
    double s_tail = 0.0;
    Eigen::Vector2d xy = wound.head<2>();
    const double D = params.diameter_mm;
    // Bounded: each pass adds ds of arc; the capacity check ends it anyway.
    for (std::size_t guard = 0; arc < target && guard < kThreadLayoutMaxPoints; ++guard) {
        const bool in_loop = loop && s_tail >= loop_at && s_tail < loop_at + loop_arc;
        const double k = in_loop ? loop_sign / spec.loop_radius_mm : kappa;
        heading += k * ds;
        kappa = rho * kappa + kick * rng.normal();
        const Eigen::Vector2d nxy = xy + ds * Eigen::Vector2d(std::cos(heading), std::sin(heading));
        const bool was_on = ph.contains_xy(xy), now_on = ph.contains_xy(nxy);
        const Eigen::Vector3d prev = out.points[out.size - 1];
        if (was_on && !now_on) { // over the edge, then down the wall
            if (!push(Eigen::Vector3d(nxy.x(), nxy.y(), top))) return fail(Errc::capacity_exceeded, "draped polyline needs more points");
            arc += (Eigen::Vector3d(nxy.x(), nxy.y(), top) - prev).norm() + (top - r);
        } else if (!was_on && now_on) { // up the wall, then onto the top
            if (!push(Eigen::Vector3d(xy.x(), xy.y(), top))) return fail(Errc::capacity_exceeded, "draped polyline needs more points");
            arc += (top - r) + ds;
        } else {
            arc += ds;
        }
        Eigen::Vector3d q(nxy.x(), nxy.y(), ph.surface_height(nxy) + r);
        // Crossing an earlier part of the tail: this part lies on top of it.
        const Eigen::Vector2d p2 = out.points[out.size - 1].head<2>();
        for (std::size_t e = tail_start; e + 4 < out.size; ++e) {
            const Eigen::Vector3d& e0 = out.points[e];
            const Eigen::Vector3d& e1 = out.points[e + 1];
            if (seg2_dist2(p2, nxy, e0.head<2>(), e1.head<2>()) < (1.5 * D) * (1.5 * D)) {
                const double over = std::max(e0.z(), e1.z()) + 1.05 * D;
                q.z() = std::max(q.z(), over);
                out.points[out.size - 1].z() = std::max(out.points[out.size - 1].z(), over);
            }
        }
        if (!push(q)) return fail(Errc::capacity_exceeded, "draped polyline needs more points");
        xy = nxy;
        s_tail += ds;
    }
    if (arc < target) return fail(Errc::capacity_exceeded, "draped polyline needs more points");
    return {};
}

} // namespace sb::sim
