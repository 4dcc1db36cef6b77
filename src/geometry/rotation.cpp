#include "suturebox/geometry/rotation.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace sb::geo {

Eigen::Matrix3d rotation_matrix(const Eigen::Vector3d& r) noexcept {
    const double theta = r.norm();
    if (theta < DBL_EPSILON) return Eigen::Matrix3d::Identity();
    const double c = std::cos(theta);
    const double s = std::sin(theta);
    const double c1 = 1.0 - c;
    const Eigen::Vector3d a = r * (1.0 / theta); // OpenCV multiplies by 1/theta
    Eigen::Matrix3d skew;
    skew << 0.0, -a.z(), a.y(),
            a.z(), 0.0, -a.x(),
            -a.y(), a.x(), 0.0;
    // R = cos(theta) I + (1 - cos(theta)) a a^T + sin(theta) [a]x
    return c * Eigen::Matrix3d::Identity() + c1 * (a * a.transpose()) + s * skew;
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R_in) noexcept {
    // Project onto the rotations first, as OpenCV does, so a slightly
    // non-orthonormal calibration R gives the same vector in both.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R_in, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();

    Eigen::Vector3d r(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
    const double s = std::sqrt((r.x() * r.x() + r.y() * r.y() + r.z() * r.z()) * 0.25);
    const double c = std::clamp((R(0, 0) + R(1, 1) + R(2, 2) - 1.0) * 0.5, -1.0, 1.0);
    double theta = std::acos(c);

    if (s >= 1e-5) return r * (theta / (2.0 * s));
    if (c > 0) return Eigen::Vector3d::Zero();

    // Angle near pi: the antisymmetric part vanishes, recover the axis from
    // the diagonal and the signs of the off-diagonal terms (OpenCV's branch).
    r.x() = std::sqrt(std::max((R(0, 0) + 1.0) * 0.5, 0.0));
    r.y() = std::sqrt(std::max((R(1, 1) + 1.0) * 0.5, 0.0)) * (R(0, 1) < 0 ? -1.0 : 1.0);
    r.z() = std::sqrt(std::max((R(2, 2) + 1.0) * 0.5, 0.0)) * (R(0, 2) < 0 ? -1.0 : 1.0);
    if (std::fabs(r.x()) < std::fabs(r.y()) && std::fabs(r.x()) < std::fabs(r.z()) &&
        (R(1, 2) > 0) != (r.y() * r.z() > 0))
        r.z() = -r.z();
    theta /= r.norm();
    return r * theta;
}

double rotation_defect(const Eigen::Matrix3d& R) noexcept {
    const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    return std::max(orth, std::fabs(R.determinant() - 1.0));
}

} // namespace sb::geo
