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

TEST_CASE("nurbs rational quadratic circle stays on the unit circle") {
    const auto c = test::unit_circle();
    REQUIRE(c.valid());
    double worst = 0.0;
    double worst_tangent = 0.0;
    for (int i = 0; i <= 20000; ++i) {
        const double u = i / 20000.0;
        const auto d = c.derivatives<1>(u);
        worst = std::max(worst, std::abs(d[0].norm() - 1.0));
        worst = std::max(worst, std::abs(c.point(u).norm() - 1.0));
        // On a circle the tangent is orthogonal to the radius.
        worst_tangent = std::max(worst_tangent, std::abs(d[0].dot(d[1])) / d[1].norm());
    }
    CHECK(worst < 1e-12);
    CHECK(worst_tangent < 1e-12);
    CHECK((c.point(0.25) - Eigen::Vector2d(0, 1)).norm() < 1e-15);
    CHECK((c.point(0.5) - Eigen::Vector2d(-1, 0)).norm() < 1e-15);
}

TEST_CASE("nurbs rational derivatives agree with finite differences") {
    const auto c = test::rational_space_curve();
    REQUIRE(c.valid());
    const double h = 1e-6;
    for (double u : {0.05, 0.3, 0.5, 0.61, 0.85, 0.97}) {
        const auto d = c.derivatives<3>(u);
        const auto dp = c.derivatives<3>(u + h);
        const auto dm = c.derivatives<3>(u - h);
        CHECK((d[0] - c.point(u)).norm() < 1e-13);
        for (std::size_t k = 0; k < 3; ++k) {
            const Eigen::Vector3d fd = (dp[k] - dm[k]) / (2.0 * h);
            CHECK((fd - d[k + 1]).norm() / std::max(1.0, d[k + 1].norm()) < 1e-5);
        }
    }
}

TEST_CASE("nurbs non-rational derivatives above the degree vanish") {
    const auto c = test::geomdl_curve();
    const auto d = c.derivatives<4>(0.4);
    CHECK(d[4].norm() < 1e-9);
    CHECK(d[3].norm() > 1.0);
}

TEST_CASE("nurbs curve exports degree control points weights and knots") {
    const auto c = test::unit_circle();
    CHECK(c.degree() == 2);
    CHECK(c.num_control_points() == 9);
    CHECK(c.num_knots() == 12);
    CHECK(c.knots().size() == 12);
    CHECK(c.knot(3) == 0.25);
    CHECK((c.control_point(3) - Eigen::Vector2d(-1, 1)).norm() < 1e-15);
    CHECK(c.weight(3) == Approx(std::sqrt(0.5)));
    CHECK(c.weight(4) == 1.0);
    CHECK(c.u_min() == 0.0);
    CHECK(c.u_max() == 1.0);
    // Round trip through the exported arrays reproduces the curve.
    std::array<Eigen::Vector2d, 9> ctrl;
    ctrl.fill(Eigen::Vector2d::Zero());
    std::array<double, 9> w;
    for (int i = 0; i < 9; ++i) {
        ctrl[static_cast<std::size_t>(i)] = c.control_point(i);
        w[static_cast<std::size_t>(i)] = c.weight(i);
    }
    Curve2d<16, 2> copy;
    REQUIRE(copy.assign(ctrl, w, c.knots()).has_value());
    CHECK((copy.point(0.37) - c.point(0.37)).norm() < 1e-15);
}

TEST_CASE("nurbs curve assign rejects bad input as values") {
    const std::array<Eigen::Vector2d, 4> ctrl{Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(2, 1), Eigen::Vector2d(3, 0)};
    const std::array<double, 8> knots{0, 0, 0, 0, 1, 1, 1, 1};
    Curve2d<4> c;
    REQUIRE(c.assign(ctrl, {}, knots).has_value());
    const Eigen::Vector2d before = c.point(0.5);

    const std::array<double, 7> short_knots{0, 0, 0, 0, 1, 1, 1};
    const auto r1 = c.assign(ctrl, {}, short_knots);
    CHECK(r1.error().code == sb::Errc::invalid_argument);
    const std::array<double, 8> decreasing{0, 0, 0, 0, 1, 0.5, 1, 1};
    CHECK(c.assign(ctrl, {}, decreasing).error().code == sb::Errc::invalid_argument);
    const std::array<double, 4> bad_w{1, -1, 1, 1};
    CHECK(c.assign(ctrl, bad_w, knots).error().code == sb::Errc::invalid_argument);
    auto nan_ctrl = ctrl;
    nan_ctrl[2].x() = std::nan("");
    CHECK(c.assign(nan_ctrl, {}, knots).error().code == sb::Errc::invalid_argument);
    const std::array<Eigen::Vector2d, 5> too_many{};
    const std::array<double, 9> knots5{0, 0, 0, 0, 0.5, 1, 1, 1, 1};
    CHECK(c.assign(too_many, {}, knots5).error().code == sb::Errc::capacity_exceeded);
    const std::array<Eigen::Vector2d, 3> too_few{};
    const std::array<double, 7> knots3{0, 0, 0, 0, 1, 1, 1};
    CHECK(c.assign(too_few, {}, knots3).error().code == sb::Errc::invalid_argument);
    // Failed assigns leave the curve as it was.
    CHECK((c.point(0.5) - before).norm() == 0.0);
    CHECK(!Curve2d<4>().valid());
}
