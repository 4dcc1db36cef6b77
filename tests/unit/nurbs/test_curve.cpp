#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "nurbs_test_curves.hpp"
#include "suturebox/nurbs/curve.hpp"

using namespace sb::nurbs;

TEST_CASE("nurbs curve reproduces geomdl's test curve") {
    const auto c = test::geomdl_curve();
    REQUIRE(c.valid());
    const Eigen::Vector2d p03 = c.point(0.3);
    const Eigen::Vector2d p05 = c.point(0.5);
    CHECK(p03.x() == Approx(18.617).margin(1e-3));
    CHECK(p03.y() == Approx(13.377).margin(1e-3));
    CHECK(p05.x() == Approx(27.645).margin(1e-3));
    CHECK(p05.y() == Approx(14.691).margin(1e-3));
    // Clamped ends interpolate the end control points.
    CHECK((c.point(0.0) - Eigen::Vector2d(5, 5)).norm() < 1e-14);
    CHECK((c.point(1.0) - Eigen::Vector2d(50, 5)).norm() < 1e-14);
}
