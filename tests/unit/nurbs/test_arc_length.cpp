#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <vector>

#include "nurbs_test_curves.hpp"
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/nurbs/sample.hpp"

using namespace sb::nurbs;

namespace {
const double kPi = std::acos(-1.0);

// A straight cubic along x with very uneven control point spacing: its speed
// varies by orders of magnitude, but its arc length is exactly 10.
Curve2d<8> uneven_line() {
    const std::array<Eigen::Vector2d, 6> ctrl{Eigen::Vector2d(0, 0), Eigen::Vector2d(0.05, 0), Eigen::Vector2d(0.1, 0),
                                              Eigen::Vector2d(0.2, 0), Eigen::Vector2d(6, 0), Eigen::Vector2d(10, 0)};
    const std::array<double, 10> knots{0, 0, 0, 0, 0.5, 0.7, 1, 1, 1, 1};
    Curve2d<8> c;
    const auto s = c.assign(ctrl, {}, knots);
    (void)s;
    return c;
}
} // namespace

TEST_CASE("Gauss-Legendre rules are exact for polynomials up to degree 2N-1") {
    for (int k = 0; k <= 15; ++k) {
        const double exact = 1.0 / (k + 1);
        CHECK(gauss_legendre_integrate<8>(0.0, 1.0, [k](double x) { return std::pow(x, k); }) == Approx(exact).epsilon(1e-14));
    }
    for (int k = 0; k <= 31; ++k) {
        const double exact = 1.0 / (k + 1);
        CHECK(gauss_legendre_integrate<16>(0.0, 1.0, [k](double x) { return std::pow(x, k); }) == Approx(exact).epsilon(1e-13));
    }
}

TEST_CASE("arc length of a straight line with uneven parametrization") {
    const auto c = uneven_line();
    CHECK(arc_length(c) == Approx(10.0).epsilon(1e-13));
    CHECK(arc_length(c, 0.0, 0.5) == Approx(c.point(0.5).x()).epsilon(1e-13));
    CHECK(arc_length(c, 0.3, 0.9) == Approx(c.point(0.9).x() - c.point(0.3).x()).epsilon(1e-13));
    CHECK(arc_length(c, 0.9, 0.3) == 0.0);
}

TEST_CASE("arc length of the rational unit circle is 2 pi") {
    const auto c = test::unit_circle();
    CHECK(arc_length(c) == Approx(2.0 * kPi).epsilon(1e-12));
    CHECK(arc_length(c, 0.0, 0.25) == Approx(0.5 * kPi).epsilon(1e-12));
    CHECK(arc_length(c, 0.1, 0.6) == Approx(arc_length(c, 0.1, 0.35) + arc_length(c, 0.35, 0.6)).epsilon(1e-12));
    ArcLengthTable<Curve2d<9, 2>> table;
    REQUIRE(table.build(c).has_value());
    CHECK(table.total_length() == Approx(2.0 * kPi).epsilon(1e-12));
    CHECK(table.num_intervals() == 16); // 4 nonempty spans x 4
}

TEST_CASE("arc-length table maps s to u and back") {
    const auto c = test::rational_space_curve();
    ArcLengthTable<Curve3d<8>> table;
    REQUIRE(table.build(c).has_value());
    const double L = table.total_length();
    CHECK(L == Approx(arc_length(c)).epsilon(1e-10));
    for (int i = 0; i <= 500; ++i) {
        const double s = L * i / 500.0;
        const double u = table.u_at_length(c, s);
        CHECK(arc_length(c, c.u_min(), u) == Approx(s).margin(1e-10 * L));
        CHECK(table.length_at(c, u) == Approx(s).margin(1e-10 * L));
    }
    CHECK(table.u_at(c, 0.0) == c.u_min());
    CHECK(table.u_at(c, 1.0) == c.u_max());
    CHECK(table.u_at(c, -0.5) == c.u_min());
    CHECK(table.u_at(c, 1.5) == c.u_max());
    CHECK(table.normalized_at(c, c.u_max()) == Approx(1.0).epsilon(1e-14));
}

TEST_CASE("arc-length table Hermite start alone is already close on regular curves") {
    // Without Newton refinement the table's monotone Hermite guess is the
    // answer; on curves of moderate speed variation it is within a few 1e-6
    // of L (measured 3.6e-6 on geomdl's curve and 6.0e-6 on the circle).
    ArcLengthOptions no_refine;
    no_refine.max_newton_iterations = 0;
    auto worst_error = [&](const auto& c) {
        ArcLengthTable<std::decay_t<decltype(c)>> table;
        const auto st = table.build(c);
        (void)st;
        const double L = table.total_length();
        double worst = 0.0;
        for (int i = 0; i <= 1000; ++i) {
            const double s = L * i / 1000.0;
            worst = std::max(worst, std::abs(table.length_at(c, table.u_at_length(c, s, no_refine)) - s));
        }
        return worst / L;
    };
    CHECK(worst_error(test::geomdl_curve()) < 2e-5);
    CHECK(worst_error(test::unit_circle()) < 2e-5);
}

TEST_CASE("equal steps in normalized arc length give equal spacing") {
    SECTION("straight line with very uneven parametrization: equal chords") {
        const auto c = uneven_line();
        ArcLengthTable<Curve2d<8>> table;
        REQUIRE(table.build(c).has_value());
        std::array<Eigen::Vector2d, 101> pts;
        pts.fill(Eigen::Vector2d::Zero());
        REQUIRE(sample_uniform_arclength(c, table, std::span(pts)).has_value());
        for (std::size_t i = 1; i < pts.size(); ++i) CHECK((pts[i] - pts[i - 1]).norm() == Approx(0.1).margin(1e-10));
        // Uniform u is far from uniform here: the test above is not vacuous.
        std::array<Eigen::Vector2d, 101> by_u;
        by_u.fill(Eigen::Vector2d::Zero());
        REQUIRE(sample_uniform_u(c, std::span(by_u)).has_value());
        double lo = 1e9;
        double hi = 0.0;
        for (std::size_t i = 1; i < by_u.size(); ++i) {
            lo = std::min(lo, (by_u[i] - by_u[i - 1]).norm());
            hi = std::max(hi, (by_u[i] - by_u[i - 1]).norm());
        }
        CHECK(hi > 10.0 * lo);
    }
    SECTION("circle: equal chords") {
        const auto c = test::unit_circle();
        ArcLengthTable<Curve2d<9, 2>> table;
        REQUIRE(table.build(c).has_value());
        std::array<Eigen::Vector2d, 37> pts;
        pts.fill(Eigen::Vector2d::Zero());
        REQUIRE(sample_uniform_arclength(c, table, std::span(pts)).has_value());
        const double chord = 2.0 * std::sin(kPi / 36.0);
        for (std::size_t i = 1; i < pts.size(); ++i) CHECK((pts[i] - pts[i - 1]).norm() == Approx(chord).margin(1e-10));
        CHECK((pts[9] - Eigen::Vector2d(0, 1)).norm() < 1e-10); // a quarter of the way round
    }
    SECTION("rational space curve: equal arc lengths between samples") {
        const auto c = test::rational_space_curve();
        ArcLengthTable<Curve3d<8>> table;
        REQUIRE(table.build(c).has_value());
        std::array<Eigen::Vector3d, 200> pts;
        pts.fill(Eigen::Vector3d::Zero());
        std::array<double, 200> u;
        REQUIRE(sample_uniform_arclength(c, table, std::span(pts), std::span(u)).has_value());
        const double step = table.total_length() / 199.0;
        for (std::size_t i = 1; i < u.size(); ++i) {
            CHECK(arc_length(c, u[i - 1], u[i]) == Approx(step).margin(1e-9 * step));
            CHECK((c.point(u[i]) - pts[i]).norm() < 1e-15);
        }
        CHECK(table.point_at_arclength(c, 0.5).isApprox(c.point(table.u_at(c, 0.5))));
    }
}

TEST_CASE("sampling handles edge sizes and bad input") {
    const auto c = test::geomdl_curve();
    std::array<Eigen::Vector2d, 1> one;
    one.fill(Eigen::Vector2d::Zero());
    REQUIRE(sample_uniform_u(c, std::span(one)).has_value());
    CHECK((one[0] - Eigen::Vector2d(5, 5)).norm() < 1e-15);
    std::array<Eigen::Vector2d, 5> five;
    five.fill(Eigen::Vector2d::Zero());
    REQUIRE(sample_uniform_u(c, std::span(five)).has_value());
    CHECK((five[4] - Eigen::Vector2d(50, 5)).norm() < 1e-15);
    CHECK((five[2] - c.point(0.5)).norm() < 1e-15);
    std::array<double, 4> wrong{};
    CHECK(sample_uniform_u(c, std::span(five), std::span(wrong)).error().code == sb::Errc::invalid_argument);
    ArcLengthTable<Curve2d<8>> unbuilt;
    CHECK(sample_uniform_arclength(c, unbuilt, std::span(five)).error().code == sb::Errc::not_ready);
    const Curve2d<8> empty;
    CHECK(sample_uniform_u(empty, std::span(five)).error().code == sb::Errc::invalid_argument);
    CHECK(unbuilt.build(empty).error().code == sb::Errc::invalid_argument);
}

TEST_CASE("arc-length table of a zero-length curve is an error value") {
    const std::array<Eigen::Vector3d, 4> same{Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 1),
                                              Eigen::Vector3d(1, 1, 1)};
    const std::array<double, 8> knots{0, 0, 0, 0, 1, 1, 1, 1};
    Curve3d<4> c;
    REQUIRE(c.assign(same, {}, knots).has_value());
    ArcLengthTable<Curve3d<4>> table;
    CHECK(table.build(c).error().code == sb::Errc::singular);
    CHECK(!table.valid());
    CHECK(table.u_at(c, 0.5) == c.u_min());
}
