#include "suturebox/geometry/rectify_map.hpp"

#include <cmath>

#include <Eigen/LU>

#include "suturebox/geometry/stereo_rectify.hpp"

namespace sb::geo {

Result<RectifyMapping> RectifyMapping::create(const Eigen::Matrix3d& K, std::span<const double> D, const Eigen::Matrix3d& R,
                                              const Eigen::Matrix<double, 3, 4>& P) noexcept {
    if (auto s = check_camera_matrix(K); !s) return Unexpected<Error>{s.error()};
    auto d = make_distortion(D);
    if (!d) return Unexpected<Error>{d.error()};
    const Eigen::Matrix3d PR = P.leftCols<3>() * R;
    if (!PR.allFinite() || !(std::fabs(PR.determinant()) > 0.0))
        return fail(Errc::invalid_argument, "rectified projection times rotation is singular");
    RectifyMapping m;
    m.K_ = K;
    m.d_ = *d;
    m.inv_PR_ = PR.inverse();
    m.tilted_ = has_tilt(m.d_);
    if (m.tilted_) m.tilt_ = tilt_matrix(m.d_.k[12], m.d_.k[13]);
    return m;
}

Eigen::Vector2d RectifyMapping::distort_to_pixel(double x, double y) const noexcept {
    // initUndistortRectifyMap's form of the model (a rational radial factor
    // kr), kept as it is so the quantized maps match OpenCV's.
    const auto& k = d_.k;
    const double x2 = x * x, y2 = y * y;
    const double r2 = x2 + y2, xy2 = 2 * x * y;
    const double kr = (1 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2) / (1 + ((k[7] * r2 + k[6]) * r2 + k[5]) * r2);
    const double xd = x * kr + k[2] * xy2 + k[3] * (r2 + 2 * x2) + k[8] * r2 + k[9] * r2 * r2;
    const double yd = y * kr + k[2] * (r2 + 2 * y2) + k[3] * xy2 + k[10] * r2 + k[11] * r2 * r2;
    if (!tilted_) return {K_(0, 0) * xd + K_(0, 2), K_(1, 1) * yd + K_(1, 2)};
    const auto& m = tilt_;
    const double tx = m(0, 0) * xd + m(0, 1) * yd + m(0, 2);
    const double ty = m(1, 0) * xd + m(1, 1) * yd + m(1, 2);
    const double tz = m(2, 0) * xd + m(2, 1) * yd + m(2, 2);
    const double inv = tz != 0.0 ? 1.0 / tz : 1.0;
    return {K_(0, 0) * inv * tx + K_(0, 2), K_(1, 1) * inv * ty + K_(1, 2)};
}

Eigen::Vector2d RectifyMapping::raw_pixel(double u, double v) const noexcept {
    const Eigen::Vector3d ray = inv_PR_ * Eigen::Vector3d(u, v, 1.0);
    const double w = 1.0 / ray.z();
    return distort_to_pixel(ray.x() * w, ray.y() * w);
}

void RectifyMapping::raw_pixels_of_row(int row, std::span<Eigen::Vector2d> out) const noexcept {
    const auto& ir = inv_PR_;
    double X = row * ir(0, 1) + ir(0, 2), Y = row * ir(1, 1) + ir(1, 2), W = row * ir(2, 1) + ir(2, 2);
    for (auto& px : out) {
        const double w = 1.0 / W;
        px = distort_to_pixel(X * w, Y * w);
        X += ir(0, 0);
        Y += ir(1, 0);
        W += ir(2, 0);
    }
}

} // namespace sb::geo
