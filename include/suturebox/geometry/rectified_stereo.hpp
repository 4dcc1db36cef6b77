#pragma once
// Geometry of a rectified (row-aligned) stereo pair, built from the
// rectified projection matrices P1, P2: projection of 3D points of the left
// rectified camera frame into both images, and triangulation of rectified
// correspondences with the Jacobian that propagates pixel noise to 3D.
//
// Cycle code: nothing here allocates or throws; failures are values.
#include <cstddef>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb {

/// A 3D point's pixels in the two rectified images.
struct StereoPixel {
    Eigen::Vector2d left = Eigen::Vector2d::Zero();  ///< (u, v) in the left image
    Eigen::Vector2d right = Eigen::Vector2d::Zero(); ///< (u, v) in the right image
};

/// A rectified correspondence: left pixel (u_left, v) and the right column
/// u_right on the same row.
struct RectifiedMatch {
    double u_left = 0.0;
    double v = 0.0;
    double u_right = 0.0;
};

/// A triangulated point in the left rectified camera frame, with
/// d(X, Y, Z)/d(u_left, v, u_right) (rows X, Y, Z; columns u_left, v, u_right).
struct Triangulated {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Matrix3d jacobian = Eigen::Matrix3d::Zero();
};

/// One entry of a batch triangulation: `status` is Errc::ok when `value` is
/// valid, else zero_disparity or negative_disparity (value is then zero).
struct TriangulatedEntry {
    Triangulated value;
    Errc status = Errc::ok;
};

/// One entry of a batch projection: `status` is Errc::ok or behind_camera.
struct ProjectedEntry {
    StereoPixel value;
    Errc status = Errc::ok;
};

/// The rectified pair. Left camera: P1 = [fx 0 cx1 0; 0 fy cy 0; 0 0 1 0];
/// right camera: P2 = [fx 0 cx2 fx*Tx; 0 fy cy 0; 0 0 1 0], i.e. the right
/// camera sits at X = -Tx = baseline in the left rectified frame. cx1 != cx2
/// is allowed (rectifications without CALIB_ZERO_DISPARITY); cy must agree,
/// since rows must align. Lengths are in the calibration's units.
class RectifiedStereo {
public:
    /// Validates P1, P2 (finite; positive fx, fy; same fx, fy, cy in both to
    /// 1e-9 relative; no skew; P1's fourth column zero; a horizontal baseline
    /// only, P2(1,3) = P2(2,3) = 0; P2(0,3) != 0). Vertical rigs fail with
    /// invalid_argument: their rows do not align.
    static Result<RectifiedStereo> from_projections(const Eigen::Matrix<double, 3, 4>& P1,
                                                    const Eigen::Matrix<double, 3, 4>& P2) noexcept;

    double fx() const noexcept { return fx_; }
    double fy() const noexcept { return fy_; }
    double cx_left() const noexcept { return cx1_; }
    double cx_right() const noexcept { return cx2_; }
    double cy() const noexcept { return cy_; }
    /// Signed: position of the right camera on the left rectified frame's x
    /// axis (-P2(0,3)/fx); positive for a usual left/right rig.
    double baseline() const noexcept { return baseline_; }

    /// Pixels of `p` (left rectified camera frame). Fails with behind_camera
    /// for p.z() <= 0 (or non-finite p).
    Result<StereoPixel> project(const Eigen::Vector3d& p) const noexcept;

    /// 3D point of a rectified correspondence and its Jacobian. The
    /// disparity (u_left - cx1) - (u_right - cx2), signed so that points in
    /// front of the rig have positive disparity, must be > 0:
    /// zero_disparity for 0 (point at infinity), negative_disparity for < 0
    /// (behind the rig, or a wrong match); non-finite input is invalid_argument.
    Result<Triangulated> triangulate(const RectifiedMatch& m) const noexcept;

    /// Triangulates every match into `out` (which must hold at least
    /// matches.size() entries, else capacity_exceeded and nothing written);
    /// per-entry failures are recorded in the entry. Returns how many succeeded.
    Result<std::size_t> triangulate(std::span<const RectifiedMatch> matches,
                                    std::span<TriangulatedEntry> out) const noexcept;

    /// Projects every point into `out` (at least points.size() entries, else
    /// capacity_exceeded). Returns how many were in front of the cameras.
    Result<std::size_t> project(std::span<const Eigen::Vector3d> points,
                                std::span<ProjectedEntry> out) const noexcept;

private:
    RectifiedStereo() = default;
    double fx_ = 1.0;
    double fy_ = 1.0;
    double cx1_ = 0.0;
    double cx2_ = 0.0;
    double cy_ = 0.0;
    double baseline_ = 1.0;
};

} // namespace sb
