#include "suturebox/geometry/stereo_rectify.hpp"

#include <array>
#include <cmath>

#include <Eigen/Geometry>

#include "suturebox/geometry/distortion.hpp"
#include "suturebox/geometry/rotation.hpp"

namespace sb::geo {
namespace {

// Step 1 of Bouguet's method: rotate both cameras half-way towards each
// other (r_r = rotation of -om/2), so they share an orientation.
Eigen::Matrix3d half_rotation(const Eigen::Matrix3d& R) noexcept {
    return rotation_matrix(rotation_vector(R) * -0.5);
}

// Which axis the baseline gets aligned with: OpenCV picks x unless the
// half-rotated T has |T_y| >= |T_x| (a vertical rig).
int baseline_axis(const Eigen::Vector3d& t) noexcept { return std::fabs(t.x()) > std::fabs(t.y()) ? 0 : 1; }

// Step 2: the rotation that brings the half-rotated baseline t onto the
// chosen axis (keeping its sign): axis t x u, angle acos(|t_idx| / |t|).
Eigen::Matrix3d alignment_rotation(const Eigen::Vector3d& t, int idx) noexcept {
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    u[idx] = t[idx] > 0 ? 1.0 : -1.0;
    Eigen::Vector3d w = t.cross(u);
    const double nw = w.norm();
    // Already aligned: no rotation (OpenCV guards the same division).
    if (nw > 0.0) w *= std::acos(std::fabs(t[idx]) / t.norm()) / nw;
    return rotation_matrix(w);
}

// Step 4: principal point of one rectified camera, from its undistorted
// image corners: with focal fc and principal point 0, the rectified corners'
// mean must land on the image centre. OpenCV stores the undistorted and the
// projected corners in float32 (CV_32FC2 buffers); the same roundings are
// reproduced so that results agree to far better than float precision.
Eigen::Vector2d corner_centred_principal_point(const Eigen::Matrix3d& K, const Distortion& d,
                                               const Eigen::Matrix3d& Rk, double fc, int width,
                                               int height) noexcept {
    const double nx = width, ny = height;
    double sum_u = 0.0, sum_v = 0.0;
    for (int i = 0; i < 4; ++i) {
        const float cu = static_cast<float>((i % 2) * (nx - 1));
        const float cv = static_cast<float>((i < 2 ? 0 : 1) * (ny - 1));
        const Eigen::Vector2d n = undistort_to_normalized(K, d, Eigen::Vector2d(cu, cv));
        const double x = static_cast<float>(n.x());
        const double y = static_cast<float>(n.y());
        // cv::projectPoints with rotation Rk, zero translation, focal fc,
        // principal point 0, no distortion.
        const double X = Rk(0, 0) * x + Rk(0, 1) * y + Rk(0, 2);
        const double Y = Rk(1, 0) * x + Rk(1, 1) * y + Rk(1, 2);
        double Z = Rk(2, 0) * x + Rk(2, 1) * y + Rk(2, 2);
        Z = Z != 0.0 ? 1.0 / Z : 1.0;
        sum_u += static_cast<float>(X * Z * fc + 0.0);
        sum_v += static_cast<float>(Y * Z * fc + 0.0);
    }
    return {(nx - 1) / 2 - sum_u * 0.25, (ny - 1) / 2 - sum_v * 0.25};
}

} // namespace

Status check_camera_matrix(const Eigen::Matrix3d& K) noexcept {
    if (!K.allFinite()) return fail(Errc::invalid_argument, "camera matrix has non-finite entries");
    if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) return fail(Errc::invalid_argument, "camera matrix focal lengths must be positive");
    // OpenCV reads only fx, fy, cx, cy; the fixed entries are allowed the
    // noise of a printed file, nothing more.
    if (std::fabs(K(1, 0)) > 1e-9 || std::fabs(K(2, 0)) > 1e-9 || std::fabs(K(2, 1)) > 1e-9 ||
        std::fabs(K(2, 2) - 1.0) > 1e-9)
        return fail(Errc::invalid_argument, "camera matrix must have the form [fx 0 cx; 0 fy cy; 0 0 1]");
    // OpenCV's undistortion and rectification ignore skew: a non-zero one
    // would be silently wrong, so it is refused.
    if (std::fabs(K(0, 1)) > 1e-6) return fail(Errc::invalid_argument, "camera matrix skew is not supported");
    return {};
}

Status check_rotation(const Eigen::Matrix3d& R, double tolerance) noexcept {
    if (!R.allFinite()) return fail(Errc::invalid_argument, "rotation has non-finite entries");
    if (!(rotation_defect(R) <= tolerance)) return fail(Errc::invalid_argument, "matrix is not a rotation (orthonormal, det +1)");
    return {};
}

Status check_stereo_calibration(const StereoCalibration& c) noexcept {
    if (auto s = check_camera_matrix(c.K1); !s) return s;
    if (auto s = check_camera_matrix(c.K2); !s) return s;
    if (!make_distortion(c.D1)) return fail(Errc::invalid_argument, "D1 must be 0, 4, 5, 8, 12 or 14 finite coefficients");
    if (!make_distortion(c.D2)) return fail(Errc::invalid_argument, "D2 must be 0, 4, 5, 8, 12 or 14 finite coefficients");
    if (auto s = check_rotation(c.R); !s) return s;
    if (!c.T.allFinite()) return fail(Errc::invalid_argument, "T has non-finite entries");
    if (!(c.T.norm() > 0.0)) return fail(Errc::invalid_argument, "zero baseline (T = 0)");
    if (c.width <= 0 || c.height <= 0) return fail(Errc::invalid_argument, "image size must be positive");
    return {};
}

bool is_vertical_rig(const StereoCalibration& c) noexcept {
    return baseline_axis(half_rotation(c.R) * c.T) == 1;
}

Result<StereoRectification> stereo_rectify_zero_disparity(const StereoCalibration& c) noexcept {
    if (auto s = check_stereo_calibration(c); !s) return Unexpected<Error>{s.error()};
    const Distortion d1 = *make_distortion(c.D1);
    const Distortion d2 = *make_distortion(c.D2);

    const Eigen::Matrix3d r_r = half_rotation(c.R);
    const Eigen::Vector3d t_half = r_r * c.T;
    const int idx = baseline_axis(t_half);
    const Eigen::Matrix3d wR = alignment_rotation(t_half, idx);

    StereoRectification out;
    out.R1 = wR * r_r.transpose();
    out.R2 = wR * r_r;
    const Eigen::Vector3d t = out.R2 * c.T; // baseline in the rectified frame: along axis idx

    // Step 3: common focal length, the mean of both cameras' focal lengths
    // across the baseline (fy for a horizontal rig), scaled by the new/old
    // image size ratio (1 here). This is OpenCV 4.6's rule; older releases
    // took a distortion-corrected minimum instead.
    const int f_axis = idx ^ 1;
    const double ratio = (f_axis == 1 ? static_cast<double>(c.height) / c.height
                                      : static_cast<double>(c.width) / c.width) / 2;
    const double fc = (c.K1(f_axis, f_axis) + c.K2(f_axis, f_axis)) * ratio;

    const std::array<Eigen::Vector2d, 2> cc0 = {
        corner_centred_principal_point(c.K1, d1, out.R1, fc, c.width, c.height),
        corner_centred_principal_point(c.K2, d2, out.R2, fc, c.width, c.height)};
    // Zero disparity: both cameras share the mean principal point.
    const Eigen::Vector2d cc_mean((cc0[0].x() + cc0[1].x()) * 0.5, (cc0[0].y() + cc0[1].y()) * 0.5);
    // OpenCV rescales to the new image size even when it equals the old one;
    // (w * c) / w is not always c in floating point, so do the same.
    const double cx = c.width * cc_mean.x() / c.width;
    const double cy = c.height * cc_mean.y() / c.height;

    out.P1.setZero();
    out.P1(0, 0) = out.P1(1, 1) = fc;
    out.P1(0, 2) = cx;
    out.P1(1, 2) = cy;
    out.P1(2, 2) = 1.0;
    out.P2 = out.P1;
    out.P2(idx, 3) = t[idx] * fc; // alpha < 0: scale s = 1

    out.Q.setZero();
    out.Q(0, 0) = out.Q(1, 1) = 1.0;
    out.Q(0, 3) = -cx;
    out.Q(1, 3) = -cy;
    out.Q(2, 3) = fc;
    out.Q(3, 2) = -1.0 / t[idx];
    out.Q(3, 3) = 0.0 / t[idx]; // (c1 - c2) / t with equal principal points
    return out;
}

} // namespace sb::geo
