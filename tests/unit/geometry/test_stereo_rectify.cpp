// Properties of the zero-disparity rectification that hold without OpenCV
// (the agreement with cv::stereoRectify is tests/unit/io/test_calibration_oracle.cpp).
#include <catch2/catch.hpp>

#include <cmath>

#include <Eigen/Geometry>

#include "calib_fixtures.hpp"
#include "suturebox/geometry/distortion.hpp"
#include "suturebox/geometry/rectify_map.hpp"
#include "suturebox/geometry/rotation.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"

namespace {

// Raw pixel of a 3D point given in the left raw camera frame.
Eigen::Vector2d raw_pixel(const Eigen::Matrix3d& K, const std::vector<double>& D, const Eigen::Vector3d& p) {
    const auto d = sb::geo::make_distortion(D);
    const Eigen::Vector2d n = sb::geo::distort_normalized(*d, {p.x() / p.z(), p.y() / p.z()});
    return {K(0, 0) * n.x() + K(0, 2), K(1, 1) * n.y() + K(1, 2)};
}

// Rectified pixel of a raw pixel: undistort (converged), rotate, project.
Eigen::Vector2d rectified_pixel(const Eigen::Matrix3d& K, const std::vector<double>& D, const Eigen::Matrix3d& Rk,
                                const Eigen::Matrix<double, 3, 4>& P, const Eigen::Vector2d& uv) {
    const auto d = sb::geo::make_distortion(D);
    const Eigen::Vector2d n = sb::geo::undistort_to_normalized(K, *d, uv, 500);
    const Eigen::Vector3d r = Rk * Eigen::Vector3d(n.x(), n.y(), 1.0);
    const Eigen::Vector3d h = P.leftCols<3>() * r;
    return h.hnormalized();
}

} // namespace

TEST_CASE("rectification aligns rows (or columns for vertical rigs)", "[geometry][rectify]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(rect.has_value());
        CHECK(sb::geo::rotation_defect(rect->R1) < 1e-12);
        CHECK(sb::geo::rotation_defect(rect->R2) < 1e-12);
        const bool vertical = sb::geo::is_vertical_rig(c);
        const int axis = vertical ? 1 : 0;
        // The baseline in the rectified frame lies on the chosen axis.
        const Eigen::Vector3d t = rect->R2 * c.T;
        CHECK(std::fabs(t[1 - axis]) < 1e-12 * c.T.norm());
        CHECK(std::fabs(t[2]) < 1e-12 * c.T.norm());
        CHECK(rect->P2(axis, 3) == Approx(t[axis] * rect->P1(0, 0)).epsilon(1e-12));
        // Zero disparity: same principal point in both rectified cameras.
        CHECK(rect->P1.leftCols<3>() == rect->P2.leftCols<3>());

        // Scene points seen by both cameras land on the same rectified row
        // (vertical rig: column); the lens models are mild enough that 500
        // iterations converge to well below a micro-pixel.
        const double scale = metres_per(c.units);
        for (double x : {-0.05, 0.0, 0.04})
            for (double y : {-0.03, 0.02})
                for (double z : {0.15, 0.4}) {
                    const Eigen::Vector3d pl = Eigen::Vector3d(x, y, z) / scale;
                    const Eigen::Vector3d pr = c.R * pl + c.T;
                    const Eigen::Vector2d rl = rectified_pixel(c.K1, c.D1, rect->R1, rect->P1, raw_pixel(c.K1, c.D1, pl));
                    const Eigen::Vector2d rr = rectified_pixel(c.K2, c.D2, rect->R2, rect->P2, raw_pixel(c.K2, c.D2, pr));
                    CHECK(std::fabs(rl[1 - axis] - rr[1 - axis]) < 1e-6);
                }
    }
}

TEST_CASE("rectification is unit-agnostic apart from the baseline terms", "[geometry][rectify]") {
    const auto m = sb::geo::stereo_rectify_zero_disparity(sb::test::zed_mini());
    const auto mm = sb::geo::stereo_rectify_zero_disparity(sb::test::zed_mini_mm());
    REQUIRE(m.has_value());
    REQUIRE(mm.has_value());
    CHECK((m->R1 - mm->R1).cwiseAbs().maxCoeff() < 1e-13);
    CHECK((m->P1 - mm->P1).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(mm->P2(0, 3) == Approx(1000.0 * m->P2(0, 3)).epsilon(1e-12));
    CHECK(mm->Q(3, 2) == Approx(m->Q(3, 2) / 1000.0).epsilon(1e-12));
    // A ZED Mini's rectified baseline is its 63 mm.
    CHECK(-mm->P2(0, 3) / mm->P2(0, 0) == Approx(sb::test::zed_mini_mm().T.norm()).epsilon(1e-12));
}

TEST_CASE("rectification refuses broken calibrations", "[geometry][rectify]") {
    auto expect_invalid = [](const sb::StereoCalibration& c) {
        const auto r = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE_FALSE(r.has_value());
        CHECK(r.error().code == sb::Errc::invalid_argument);
    };
    auto c = sb::test::zed_mini();
    c.T.setZero();
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.R(0, 0) = 1.1;
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.R = -c.R; // det -1
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.K1(0, 0) = -700;
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.K2(2, 2) = 2;
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.D1 = {0.1, 0.2, 0.3};
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.width = 0;
    expect_invalid(c);
    c = sb::test::zed_mini();
    c.T.x() = NAN;
    expect_invalid(c);
}

TEST_CASE("RectifyMapping inverts the rectification of raw pixels", "[geometry][rectify]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(rect.has_value());
        const auto map = sb::geo::RectifyMapping::create(c.K2, c.D2, rect->R2, rect->P2);
        REQUIRE(map.has_value());
        std::vector<Eigen::Vector2d> row(static_cast<std::size_t>(c.width));
        for (int v = c.height / 4; v < c.height; v += c.height / 4) {
            map->raw_pixels_of_row(v, row);
            for (int u = c.width / 4; u < c.width; u += c.width / 4) {
                const Eigen::Vector2d raw = map->raw_pixel(u, v);
                // Along-row accumulation agrees with the direct evaluation.
                CHECK((row[static_cast<std::size_t>(u)] - raw).norm() < 1e-9);
                const Eigen::Vector2d back = rectified_pixel(c.K2, c.D2, rect->R2, rect->P2, raw);
                CHECK((back - Eigen::Vector2d(u, v)).norm() < 1e-6);
            }
        }
    }
    Eigen::Matrix<double, 3, 4> singular = Eigen::Matrix<double, 3, 4>::Zero();
    CHECK_FALSE(sb::geo::RectifyMapping::create(sb::test::zed_mini().K1, {}, Eigen::Matrix3d::Identity(), singular).has_value());
}
