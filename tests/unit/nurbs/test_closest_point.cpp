#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "nurbs_test_curves.hpp"
#include "suturebox/nurbs/closest_point.hpp"

using namespace sb::nurbs;

namespace {
const double kPi = std::acos(-1.0);

// A unit vector orthogonal to t.
Eigen::Vector3d normal_to(const Eigen::Vector3d& t, const Eigen::Vector3d& hint) {
    return (hint - hint.dot(t) / t.squaredNorm() * t).normalized();
}
} // namespace

TEST_CASE("closest point on the circle is the radial foot point") {
    const auto c = test::unit_circle();
    Projector<Curve2d<9, 2>> proj;
    REQUIRE(proj.build(c).has_value());
    for (int i = 0; i < 73; ++i) {
        const double a = 2.0 * kPi * i / 73.0 + 0.01;
        for (double r : {0.3, 0.9, 1.0, 1.7, 5.0}) {
            const Eigen::Vector2d p(r * std::cos(a), r * std::sin(a));
            const auto res = proj.project(c, p);
            CHECK(res.ok());
            CHECK((res.point - Eigen::Vector2d(std::cos(a), std::sin(a))).norm() < 1e-9);
            CHECK(res.distance == Approx(std::abs(r - 1.0)).margin(1e-9));
            CHECK((c.point(res.u) - res.point).norm() < 1e-15);
        }
    }
}

TEST_CASE("closest point recovers foot points of offsets along the normal") {
    const auto c = test::rational_space_curve();
    Projector<Curve3d<8>> proj;
    REQUIRE(proj.build(c).has_value());
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> uni(0.02, 0.98);
    std::uniform_real_distribution<double> dir(-1.0, 1.0);
    for (int i = 0; i < 200; ++i) {
        const double u = uni(rng);
        const auto d = c.derivatives<2>(u);
        // Offset smaller than the radius of curvature, so the foot is unique locally.
        const double kappa = d[1].cross(d[2]).norm() / std::pow(d[1].norm(), 3);
        const double delta = std::min(0.05, 0.2 / std::max(kappa, 1e-9));
        const Eigen::Vector3d p = d[0] + delta * normal_to(d[1], Eigen::Vector3d(dir(rng), dir(rng), dir(rng)));
        const auto res = proj.project(c, p);
        CHECK(res.ok());
        CHECK(res.iterations <= 10);
        CHECK(res.u == Approx(u).margin(1e-8));
        CHECK(res.distance == Approx(delta).margin(1e-10));
    }
}

TEST_CASE("closest point matches dense brute-force sampling") {
    const auto c = test::rational_space_curve();
    Projector<Curve3d<8>> proj;
    REQUIRE(proj.build(c).has_value());
    auto brute_force = [&](const Eigen::Vector3d& p) {
        double best = 1e300;
        for (int k = 0; k <= 5000; ++k) best = std::min(best, (c.point(k / 5000.0) - p).norm());
        return best;
    };
    std::mt19937 rng(5);
    SECTION("points near the curve (the tracking use): the global minimum") {
        std::uniform_real_distribution<double> uni(0.0, 1.0);
        std::uniform_real_distribution<double> off(-0.4, 0.4);
        for (int i = 0; i < 300; ++i) {
            const Eigen::Vector3d p = c.point(uni(rng)) + Eigen::Vector3d(off(rng), off(rng), off(rng));
            const double brute = brute_force(p);
            const auto res = proj.project(c, p);
            CHECK(res.ok());
            CHECK(res.distance <= brute + 1e-9);
        }
    }
    SECTION("points far from the curve: a converged local minimum near the global one") {
        // Far away, two basins can be equally deep to 0.1% and closer together
        // than the coarse polyline resolves; then the shallower one may be
        // returned (seen on aarch64 for one of these points).
        std::uniform_real_distribution<double> box(-2.0, 10.0);
        for (int i = 0; i < 200; ++i) {
            const Eigen::Vector3d p(box(rng), box(rng) * 0.5, box(rng) * 0.5);
            const double brute = brute_force(p);
            const auto res = proj.project(c, p);
            CHECK(res.ok());
            CHECK(res.distance <= brute * 1.005 + 1e-9);
        }
    }
}

TEST_CASE("closest point clamps to the curve ends") {
    const auto c = test::rational_space_curve();
    const auto d0 = c.derivatives<1>(0.0);
    const auto d1 = c.derivatives<1>(1.0);
    const Eigen::Vector3d before = d0[0] - 0.7 * d0[1].normalized();
    const Eigen::Vector3d after = d1[0] + 0.7 * d1[1].normalized() + 0.1 * normal_to(d1[1], Eigen::Vector3d(0, 0, 1));
    const auto r0 = closest_point(c, before);
    CHECK(r0.ok());
    CHECK(r0.u == 0.0);
    CHECK(r0.distance == Approx(0.7).epsilon(1e-12));
    const auto r1 = closest_point(c, after);
    CHECK(r1.ok());
    CHECK(r1.u == 1.0);
    CHECK(r1.distance == Approx((after - d1[0]).norm()).epsilon(1e-12));
}

TEST_CASE("closest point respects its iteration bound and keeps the best found") {
    const auto c = test::rational_space_curve();
    Projector<Curve3d<8>> proj;
    REQUIRE(proj.build(c).has_value());
    const double u_true = 0.537;
    const auto d = c.derivatives<2>(u_true);
    const Eigen::Vector3d p = d[0] + 0.3 * normal_to(d[1], Eigen::Vector3d(0.3, -1, 0.5));
    const auto full = proj.project(c, p);
    REQUIRE(full.ok());
    for (int bound : {0, 1, 2}) {
        ProjectOptions opt;
        opt.max_iterations = bound;
        const auto r = proj.project(c, p, opt);
        CHECK(r.iterations <= bound);
        CHECK(r.distance >= full.distance - 1e-15);
        if (!r.ok()) {
            CHECK(r.error.code == sb::Errc::not_converged);
            CHECK(std::isfinite(r.distance));
            CHECK((c.point(r.u) - r.point).norm() < 1e-15);
        }
    }
    ProjectOptions zero;
    zero.max_iterations = 0;
    const auto r0 = proj.project(c, p, zero);
    CHECK(r0.error.code == sb::Errc::not_converged); // the polyline start is not the foot
    CHECK(r0.distance < full.distance + 0.05);        // but close to it
}

TEST_CASE("closest point reports bad queries as values") {
    const auto c = test::rational_space_curve();
    const auto r = closest_point(c, Eigen::Vector3d(std::nan(""), 0, 0));
    CHECK(r.error.code == sb::Errc::invalid_argument);
    const Curve3d<8> empty;
    CHECK(closest_point(empty, Eigen::Vector3d(0, 0, 0)).error.code == sb::Errc::invalid_argument);
    Projector<Curve3d<8>> unbuilt;
    CHECK(unbuilt.project(c, Eigen::Vector3d(0, 0, 0)).error.code == sb::Errc::invalid_argument);
    // A point on the curve converges at once.
    const auto on = closest_point(c, c.point(0.42));
    CHECK(on.ok());
    CHECK(on.distance < 1e-12);
}
