#include "suturebox/geometry/distortion.hpp"

#include <cmath>

namespace sb::geo {
namespace {

// The tilted-sensor model: matTilt = ProjZ * RotY(tau_y) * RotX(tau_x), with
// ProjZ projecting back onto the z = 1 plane (see OpenCV's
// computeTiltProjectionMatrix documentation for the formula).
Eigen::Matrix3d tilt_rotation(double tau_x, double tau_y) noexcept {
    const double cx = std::cos(tau_x), sx = std::sin(tau_x);
    const double cy = std::cos(tau_y), sy = std::sin(tau_y);
    Eigen::Matrix3d rot_x;
    rot_x << 1, 0, 0, 0, cx, sx, 0, -sx, cx;
    Eigen::Matrix3d rot_y;
    rot_y << cy, 0, -sy, 0, 1, 0, sy, 0, cy;
    return rot_y * rot_x;
}

Eigen::Matrix3d inverse_tilt_matrix(double tau_x, double tau_y) noexcept {
    const Eigen::Matrix3d rxy = tilt_rotation(tau_x, tau_y);
    const double inv = 1.0 / rxy(2, 2);
    Eigen::Matrix3d inv_proj_z;
    inv_proj_z << inv, 0, inv * rxy(0, 2), 0, inv, inv * rxy(1, 2), 0, 0, 1;
    return rxy.transpose() * inv_proj_z;
}


// Applies a tilt matrix to (x, y, 1) and dehomogenizes, as OpenCV does
// (a zero third coordinate leaves the point unscaled).
Eigen::Vector2d apply_projective(const Eigen::Matrix3d& M, double x, double y) noexcept {
    const Eigen::Vector3d v = M * Eigen::Vector3d(x, y, 1.0);
    const double inv = v.z() != 0.0 ? 1.0 / v.z() : 1.0;
    return {inv * v.x(), inv * v.y()};
}

} // namespace

Eigen::Matrix3d tilt_matrix(double tau_x, double tau_y) noexcept {
    const Eigen::Matrix3d rxy = tilt_rotation(tau_x, tau_y);
    Eigen::Matrix3d proj_z;
    proj_z << rxy(2, 2), 0, -rxy(0, 2), 0, rxy(2, 2), -rxy(1, 2), 0, 0, 1;
    return proj_z * rxy;
}

bool has_tilt(const Distortion& d) noexcept { return d.k[12] != 0.0 || d.k[13] != 0.0; }

Result<Distortion> make_distortion(std::span<const double> coeffs) noexcept {
    if (!valid_distortion_count(coeffs.size()))
        return fail(Errc::invalid_argument, "distortion must have 0, 4, 5, 8, 12 or 14 coefficients");
    Distortion d;
    for (std::size_t i = 0; i < coeffs.size(); ++i) {
        if (!std::isfinite(coeffs[i])) return fail(Errc::invalid_argument, "non-finite distortion coefficient");
        d.k[i] = coeffs[i];
    }
    return d;
}

Eigen::Vector2d distort_normalized(const Distortion& d, const Eigen::Vector2d& xy) noexcept {
    const auto& k = d.k;
    const double x = xy.x(), y = xy.y();
    const double r2 = x * x + y * y;
    const double r4 = r2 * r2;
    const double r6 = r4 * r2;
    const double a1 = 2 * x * y;
    const double a2 = r2 + 2 * x * x;
    const double a3 = r2 + 2 * y * y;
    const double cdist = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6;
    const double icdist2 = 1. / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6);
    const double xd0 = x * cdist * icdist2 + k[2] * a1 + k[3] * a2 + k[8] * r2 + k[9] * r4;
    const double yd0 = y * cdist * icdist2 + k[2] * a3 + k[3] * a1 + k[10] * r2 + k[11] * r4;
    if (!has_tilt(d)) return {xd0, yd0};
    return apply_projective(tilt_matrix(k[12], k[13]), xd0, yd0);
}

Eigen::Vector2d undistort_to_normalized(const Eigen::Matrix3d& K, const Distortion& d,
                                        const Eigen::Vector2d& uv, int iterations) noexcept {
    const auto& k = d.k;
    // OpenCV multiplies by the reciprocals; keep that for bitwise-close results.
    const double ifx = 1. / K(0, 0);
    const double ify = 1. / K(1, 1);
    double x = (uv.x() - K(0, 2)) * ifx;
    double y = (uv.y() - K(1, 2)) * ify;
    if (has_tilt(d)) {
        const Eigen::Vector2d untilted = apply_projective(inverse_tilt_matrix(k[12], k[13]), x, y);
        x = untilted.x();
        y = untilted.y();
    }
    const double x0 = x, y0 = y;
    // Fixed-point iteration x = (x_d - tangential(x)) / radial(x); OpenCV runs
    // a fixed count with no tolerance test, which is what we must match.
    for (int j = 0; j < iterations; ++j) {
        const double r2 = x * x + y * y;
        const double icdist = (1 + ((k[7] * r2 + k[6]) * r2 + k[5]) * r2) / (1 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2);
        const double dx = 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x) + k[8] * r2 + k[9] * r2 * r2;
        const double dy = k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y + k[10] * r2 + k[11] * r2 * r2;
        x = (x0 - dx) * icdist;
        y = (y0 - dy) * icdist;
    }
    return {x, y};
}

} // namespace sb::geo
