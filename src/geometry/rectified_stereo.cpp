#include "suturebox/geometry/rectified_stereo.hpp"

#include <cmath>

namespace sb {
namespace {

bool close_rel(double a, double b, double scale) noexcept { return std::fabs(a - b) <= 1e-9 * scale; }

} // namespace

Result<RectifiedStereo> RectifiedStereo::from_projections(const Eigen::Matrix<double, 3, 4>& P1,
                                                          const Eigen::Matrix<double, 3, 4>& P2) noexcept {
    if (!P1.allFinite() || !P2.allFinite()) return fail(Errc::invalid_argument, "P1/P2 have non-finite entries");
    const double fx = P1(0, 0), fy = P1(1, 1);
    if (!(fx > 0.0) || !(fy > 0.0)) return fail(Errc::invalid_argument, "P1 focal lengths must be positive");
    const double scale = fx;
    if (P1(0, 1) != 0.0 || P1(1, 0) != 0.0 || P1.row(2) != Eigen::RowVector4d(0, 0, 1, 0) || P1(0, 3) != 0.0 || P1(1, 3) != 0.0)
        return fail(Errc::invalid_argument, "P1 must be [fx 0 cx 0; 0 fy cy 0; 0 0 1 0]");
    if (P2(0, 1) != 0.0 || P2(1, 0) != 0.0 || P2.row(2) != Eigen::RowVector4d(0, 0, 1, 0))
        return fail(Errc::invalid_argument, "P2 must be [fx 0 cx Tx*fx; 0 fy cy 0; 0 0 1 0]");
    if (!close_rel(P2(0, 0), fx, scale) || !close_rel(P2(1, 1), fy, scale))
        return fail(Errc::invalid_argument, "P1 and P2 focal lengths differ");
    if (P2(1, 3) != 0.0) return fail(Errc::invalid_argument, "vertical stereo rig: rows do not align");
    if (!close_rel(P2(1, 2), P1(1, 2), scale)) return fail(Errc::invalid_argument, "P1 and P2 principal rows differ: rows do not align");
    if (P2(0, 3) == 0.0) return fail(Errc::invalid_argument, "zero baseline in P2");

    RectifiedStereo s;
    s.fx_ = fx;
    s.fy_ = fy;
    s.cx1_ = P1(0, 2);
    s.cx2_ = P2(0, 2);
    s.cy_ = P1(1, 2);
    s.baseline_ = -P2(0, 3) / P2(0, 0);
    return s;
}

Result<StereoPixel> RectifiedStereo::project(const Eigen::Vector3d& p) const noexcept {
    // Non-finite input fails too: `!(z > 0)` is true for NaN.
    if (!(p.z() > 0.0) || !p.allFinite()) return fail(Errc::behind_camera, "point not in front of the rectified cameras");
    const double iz = 1.0 / p.z();
    StereoPixel px;
    px.left = {fx_ * p.x() * iz + cx1_, fy_ * p.y() * iz + cy_};
    px.right = {fx_ * (p.x() - baseline_) * iz + cx2_, px.left.y()};
    return px;
}

Result<Triangulated> RectifiedStereo::triangulate(const RectifiedMatch& m) const noexcept {
    if (!std::isfinite(m.u_left) || !std::isfinite(m.v) || !std::isfinite(m.u_right))
        return fail(Errc::invalid_argument, "non-finite correspondence");
    const double a = m.u_left - cx1_;  // left column relative to its principal point
    const double b = m.v - cy_;
    const double d = a - (m.u_right - cx2_); // disparity, principal points removed
    // Z = fx * B / d: in front of the rig when d has the sign of the baseline.
    const double signed_d = baseline_ > 0.0 ? d : -d;
    if (signed_d == 0.0) return fail(Errc::zero_disparity, "zero disparity: point at infinity");
    if (signed_d < 0.0) return fail(Errc::negative_disparity, "negative disparity: behind the rig or a wrong match");

    const double fb = fx_ * baseline_;
    const double z = fb / d;
    const double dz_dd = -z / d; // dZ/dd = -fx B / d^2
    Triangulated t;
    t.point = {a * z / fx_, b * z / fy_, z};
    // d = u_left - u_right + const: dd/du_left = 1, dd/du_right = -1, dd/dv = 0.
    const double dz_dul = dz_dd, dz_dur = -dz_dd;
    t.jacobian << z / fx_ + a / fx_ * dz_dul, 0.0, a / fx_ * dz_dur,
                  b / fy_ * dz_dul,           z / fy_, b / fy_ * dz_dur,
                  dz_dul,                     0.0,     dz_dur;
    return t;
}

Result<std::size_t> RectifiedStereo::triangulate(std::span<const RectifiedMatch> matches,
                                                 std::span<TriangulatedEntry> out) const noexcept {
    if (out.size() < matches.size()) return fail(Errc::capacity_exceeded, "triangulation output buffer too small");
    std::size_t ok = 0;
    for (std::size_t i = 0; i < matches.size(); ++i) {
        const Result<Triangulated> r = triangulate(matches[i]);
        if (r) {
            out[i] = TriangulatedEntry{*r, Errc::ok};
            ++ok;
        } else {
            out[i] = TriangulatedEntry{Triangulated{}, r.error().code};
        }
    }
    return ok;
}

Result<std::size_t> RectifiedStereo::project(std::span<const Eigen::Vector3d> points,
                                             std::span<ProjectedEntry> out) const noexcept {
    if (out.size() < points.size()) return fail(Errc::capacity_exceeded, "projection output buffer too small");
    std::size_t ok = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
        const Result<StereoPixel> r = project(points[i]);
        if (r) {
            out[i] = ProjectedEntry{*r, Errc::ok};
            ++ok;
        } else {
            out[i] = ProjectedEntry{StereoPixel{}, r.error().code};
        }
    }
    return ok;
}

} // namespace sb
