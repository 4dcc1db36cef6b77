// Thread layouts, projection and tier checks; see scenario_layout.hpp.
#include "suturebox/sim/scenario_layout.hpp"

#include <algorithm>
#include <cmath>

namespace sb::sim {

Eigen::Vector2d project_to_image(const StereoCameraRig& rig, int cam, const Eigen::Vector3d& world,
                                 double* depth) noexcept {
    const Eigen::Vector3d p = StereoCameraRig::left_to_cam(rig.to_left(world), cam, rig.baseline);
    if (depth) *depth = p.z();
    return {rig.fx * p.x() / p.z() + rig.cx, rig.fy * p.y() / p.z() + rig.cy};
}

std::vector<Eigen::Vector2d> project_polyline(const StereoCameraRig& rig, int cam,
                                              const std::vector<Eigen::Vector3d>& world) {
    std::vector<Eigen::Vector2d> px;
    px.reserve(world.size());
    for (const auto& p : world) px.push_back(project_to_image(rig, cam, p));
    return px;
}

bool in_view_of_both(const StereoCameraRig& rig, const std::vector<Eigen::Vector3d>& world, double margin_px) {
    for (const auto& p : world)
        for (int cam = 0; cam < 2; ++cam) {
            double z = 0.0;
            const Eigen::Vector2d px = project_to_image(rig, cam, p, &z);
            if (z <= 1.0 || px.x() < margin_px || px.y() < margin_px || px.x() > rig.width - 1 - margin_px ||
                px.y() > rig.height - 1 - margin_px)
                return false;
        }
    return true;
}

namespace {

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) noexcept { return a.x() * b.y() - a.y() * b.x(); }

/// Intersection of segments [a, b) and [c, d): half-open, so a crossing
/// exactly at a vertex is counted once, by one pair; parallel segments
/// (overlapping or not) do not cross.
bool segments_cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                    const Eigen::Vector2d& d) noexcept {
    const Eigen::Vector2d r = b - a, s = d - c;
    const double denom = cross2(r, s);
    if (std::abs(denom) <= 1e-12 * r.norm() * s.norm()) return false;
    const double t = cross2(c - a, s) / denom, u = cross2(c - a, r) / denom;
    return t >= 0.0 && t < 1.0 && u >= 0.0 && u < 1.0;
}

} // namespace

int count_self_crossings(const std::vector<Eigen::Vector2d>& px, int min_gap) {
    const int n = static_cast<int>(px.size());
    int crossings = 0;
    for (int i = 0; i + 1 < n; ++i) {
        const Eigen::Vector2d lo_i = px[i].cwiseMin(px[i + 1]), hi_i = px[i].cwiseMax(px[i + 1]);
        for (int j = i + min_gap; j + 1 < n; ++j) {
            // Bounding-box reject first: most pairs are far apart.
            const Eigen::Vector2d lo_j = px[j].cwiseMin(px[j + 1]), hi_j = px[j].cwiseMax(px[j + 1]);
            if ((hi_i.array() < lo_j.array()).any() || (hi_j.array() < lo_i.array()).any()) continue;
            if (segments_cross(px[i], px[i + 1], px[j], px[j + 1])) ++crossings;
        }
    }
    return crossings;
}

double polyline_length(const std::vector<Eigen::Vector3d>& pts) noexcept {
    double len = 0.0;
    for (std::size_t i = 1; i < pts.size(); ++i) len += (pts[i] - pts[i - 1]).norm();
    return len;
}

std::vector<Eigen::Vector3d> resample_polyline(const std::vector<Eigen::Vector3d>& pts, double spacing) {
    std::vector<Eigen::Vector3d> out;
    if (pts.empty() || spacing <= 0.0) return out;
    out.push_back(pts.front());
    double carried = 0.0; // length walked since the last emitted point
    for (std::size_t i = 1; i < pts.size(); ++i) {
        const Eigen::Vector3d a = pts[i - 1], b = pts[i];
        const double seg = (b - a).norm();
        double at = spacing - carried; // distance into this segment of the next sample
        while (at <= seg) {
            out.push_back(a + (b - a) * (at / seg));
            at += spacing;
        }
        carried = seg - (at - spacing);
    }
    if ((out.back() - pts.back()).norm() > 1e-9 * spacing) out.push_back(pts.back());
    return out;
}

std::vector<Eigen::Vector3d> layout_needle_side(const Phantom& phantom, const Eigen::Vector3d& anchor,
                                                const Eigen::Vector3d& wound, double length,
                                                const Eigen::Vector3d& sag_direction, double clearance,
                                                double spacing) {
    const Eigen::Vector3d dir = sag_direction.normalized();
    constexpr int kSamples = 400;
    const auto curve = [&](double bulge) {
        std::vector<Eigen::Vector3d> pts;
        pts.reserve(kSamples + 1);
        for (int k = 0; k <= kSamples; ++k) {
            const double t = static_cast<double>(k) / kSamples;
            Eigen::Vector3d p = anchor + t * (wound - anchor) + bulge * std::sin(M_PI * t) * dir;
            if (k < kSamples) p.z() = std::max(p.z(), phantom.surface_height(p.head<2>()) + clearance);
            pts.push_back(p);
        }
        return pts;
    };
    // The length grows with the bulge; bisect for the requested one.
    double lo = 0.0, hi = std::max(length, 1.0);
    for (int guard = 0; guard < 60 && polyline_length(curve(hi)) < length; ++guard) hi *= 2.0;
    for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (polyline_length(curve(mid)) < length ? lo : hi) = mid;
    }
    return resample_polyline(curve(0.5 * (lo + hi)), spacing);
}

std::vector<Eigen::Vector3d> layout_tail(const Phantom& phantom, const Eigen::Vector3d& wound, const TailShape& shape,
                                         double spacing, Rng& rng) {
    // Walk in the x-y plane at `spacing` and follow the surface in z, until
    // the 3D length (which includes the drop at the pad's edge) is reached.
    std::vector<Eigen::Vector3d> pts{wound};
    double walked = 0.0;
    // Appends p, cut short where the length runs out; false once it has.
    const auto append = [&](Eigen::Vector3d p) {
        const double seg = (p - pts.back()).norm();
        if (walked + seg >= shape.length) {
            p = pts.back() + (p - pts.back()) * ((shape.length - walked) / seg);
            walked = shape.length;
            pts.push_back(p);
            return false;
        }
        walked += seg;
        pts.push_back(p);
        return true;
    };
    Eigen::Vector2d xy = wound.head<2>();
    double heading = shape.heading, kappa = shape.curvature;
    const int max_steps = static_cast<int>(std::ceil(shape.length / spacing)) + 1;
    for (int k = 1; k <= max_steps && walked < shape.length; ++k) {
        kappa += shape.curvature_noise * std::sqrt(spacing) * rng.normal();
        // The loop's extra turning rises and falls as sin^2 over its length
        // (a cursive "l"): a constant rate would trace a circle that comes
        // back tangent to itself instead of crossing.
        const double loop_len = shape.loop_turn_rad * shape.loop_radius;
        double loop_kappa = 0.0;
        if (loop_len > 0.0 && walked >= shape.loop_at && walked < shape.loop_at + loop_len) {
            const double u = std::sin(M_PI * (walked - shape.loop_at) / loop_len);
            loop_kappa = shape.loop_sign * 2.0 * u * u / shape.loop_radius;
        }
        heading += (kappa + loop_kappa) * spacing;
        xy += spacing * Eigen::Vector2d(std::cos(heading), std::sin(heading));
        const double lift = std::min(shape.max_lift, shape.lift_start + shape.lift_per_mm * walked);
        const Eigen::Vector3d next(xy.x(), xy.y(), phantom.surface_height(xy) + lift);
        // Off the pad's edge: first out over it at the old height, then down
        // outside its wall (a straight segment would cut through the pad).
        // Back onto it: up outside the wall first, then in over the edge.
        const Eigen::Vector3d here = pts.back();
        if (next.z() < here.z() - 0.5 * spacing && !append(Eigen::Vector3d(next.x(), next.y(), here.z()))) break;
        if (next.z() > here.z() + 0.5 * spacing && !append(Eigen::Vector3d(here.x(), here.y(), next.z()))) break;
        if (!append(next)) break;
    }
    return pts;
}

} // namespace sb::sim
