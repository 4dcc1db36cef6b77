#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <vector>

#include "suturebox/nurbs/parametrize.hpp"

using namespace sb::nurbs;

namespace {
// The book's eq. 9.68-9.69 as printed, for comparison only.
std::vector<double> book_knots(const std::vector<double>& ubar, int n, int p) {
    const int m = static_cast<int>(ubar.size()) - 1;
    std::vector<double> U(static_cast<std::size_t>(n + p + 2), 0.0);
    for (int j = 0; j <= p; ++j) U[static_cast<std::size_t>(n + 1 + j)] = 1.0;
    const double d = (m + 1.0) / (n - p + 1.0);
    for (int j = 1; j <= n - p; ++j) {
        const int i = static_cast<int>(j * d);
        const double a = j * d - i;
        U[static_cast<std::size_t>(p + j)] = (1 - a) * ubar[static_cast<std::size_t>(i - 1)] + a * ubar[static_cast<std::size_t>(i)];
    }
    return U;
}

// Data parameters in the knot span [U_j, U_{j+1}).
int points_in_span(const std::vector<double>& ubar, const std::vector<double>& U, int j) {
    int inside = 0;
    for (double v : ubar)
        if (v >= U[static_cast<std::size_t>(j)] && v < U[static_cast<std::size_t>(j + 1)]) ++inside;
    return inside;
}

} // namespace

TEST_CASE("chord length and centripetal parameters (eq 9.4 to 9.6)") {
    // Chords 5, 1, 4 (total 10); square roots sqrt5, 1, 2.
    const std::array<Eigen::Vector2d, 4> pts{Eigen::Vector2d(0, 0), Eigen::Vector2d(3, 4), Eigen::Vector2d(3, 5), Eigen::Vector2d(3, 9)};
    std::array<double, 4> u{};
    REQUIRE(parametrize<Eigen::Vector2d>(pts, Parametrization::chord_length, u).has_value());
    CHECK(u[0] == 0.0);
    CHECK(u[1] == Approx(0.5));
    CHECK(u[2] == Approx(0.6));
    CHECK(u[3] == 1.0);
    REQUIRE(parametrize<Eigen::Vector2d>(pts, Parametrization::centripetal, u).has_value());
    const double total = std::sqrt(5.0) + 1.0 + 2.0;
    CHECK(u[1] == Approx(std::sqrt(5.0) / total));
    CHECK(u[2] == Approx((std::sqrt(5.0) + 1.0) / total));
    CHECK(u[3] == 1.0);
}

TEST_CASE("parametrization rejects degenerate and non-finite data") {
    std::array<double, 3> u{};
    const std::array<Eigen::Vector3d, 3> same{Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3)};
    CHECK(parametrize<Eigen::Vector3d>(same, Parametrization::chord_length, u).error().code == sb::Errc::singular);
    auto nan_pts = same;
    nan_pts[1].y() = std::nan("");
    CHECK(parametrize<Eigen::Vector3d>(nan_pts, Parametrization::chord_length, u).error().code == sb::Errc::invalid_argument);
    std::array<double, 1> u1{};
    CHECK(parametrize<Eigen::Vector3d>(std::span(same).first(1), Parametrization::chord_length, u1).error().code ==
          sb::Errc::invalid_argument);
}

TEST_CASE("approximation knots are clamped strictly increasing and put data in every span") {
    constexpr int p = 3;
    const int n = 31; // 32 control points
    std::vector<double> ubar(500);
    for (std::size_t k = 0; k < ubar.size(); ++k) ubar[k] = std::pow(static_cast<double>(k) / 499.0, 1.7); // uneven
    std::vector<double> U(static_cast<std::size_t>(n + p + 2));
    REQUIRE(approximation_knots<p>(ubar, n + 1, U).has_value());
    for (int j = 0; j <= p; ++j) {
        CHECK(U[static_cast<std::size_t>(j)] == 0.0);
        CHECK(U[static_cast<std::size_t>(n + 1 + j)] == 1.0);
    }
    for (int j = p; j <= n; ++j) {
        CHECK(U[static_cast<std::size_t>(j)] < U[static_cast<std::size_t>(j + 1)]);
        CHECK(points_in_span(ubar, U, j) >= 1);
    }
}

TEST_CASE("approximation knots are symmetric for symmetric parameters") {
    constexpr int p = 3;
    const int n = 31;
    const double pi = std::acos(-1.0);
    for (int count : {100, 333, 500}) {
        std::vector<double> uniform(static_cast<std::size_t>(count));
        std::vector<double> cosine(static_cast<std::size_t>(count));
        for (int k = 0; k < count; ++k) {
            uniform[static_cast<std::size_t>(k)] = k / (count - 1.0);
            cosine[static_cast<std::size_t>(k)] = 0.5 - 0.5 * std::cos(pi * k / (count - 1.0));
        }
        for (const auto* ubar : {&uniform, &cosine}) {
            std::vector<double> U(static_cast<std::size_t>(n + p + 2));
            REQUIRE(approximation_knots<p>(*ubar, n + 1, U).has_value());
            for (std::size_t j = 0; j < U.size(); ++j) CHECK(U[j] + U[U.size() - 1 - j] == Approx(1.0).margin(1e-14));
        }
        // Uniform parameters give exactly uniform interior knots j/(n-p+1).
        std::vector<double> U(static_cast<std::size_t>(n + p + 2));
        REQUIRE(approximation_knots<p>(uniform, n + 1, U).has_value());
        for (int j = 1; j <= n - p; ++j) CHECK(U[static_cast<std::size_t>(p + j)] == Approx(j / (n - p + 1.0)).margin(1e-14));
        // The book's printed formula is biased towards u = 0 (NURBS-Python
        // issue #120): its knots are not symmetric. This is why we deviate.
        const auto B = book_knots(uniform, n, p);
        double asym = 0.0;
        for (std::size_t j = 0; j < B.size(); ++j) asym = std::max(asym, std::abs(B[j] + B[B.size() - 1 - j] - 1.0));
        CHECK(asym > 0.5 / count);
    }
}

TEST_CASE("approximation knots reject too few points and collapsed spans") {
    std::vector<double> U(8);
    const std::vector<double> four{0.0, 0.3, 0.6, 1.0};
    CHECK(approximation_knots<3>(four, 4, U).error().code == sb::Errc::invalid_argument); // m = n
    std::vector<double> U6(10);
    const std::vector<double> repeated{0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0};
    CHECK(approximation_knots<3>(repeated, 6, U6).error().code == sb::Errc::invalid_argument);
    const std::vector<double> unordered{0.0, 0.5, 0.4, 0.6, 0.8, 0.9, 1.0};
    CHECK(approximation_knots<3>(unordered, 5, std::span(U6).first(9)).error().code == sb::Errc::invalid_argument);
}

TEST_CASE("weighted approximation knots: even weights give the plain knots, heavy points get more spans, every span keeps data") {
    constexpr int p = 3;
    const int n = 31;
    std::vector<double> ubar(400);
    for (std::size_t k = 0; k < ubar.size(); ++k) ubar[k] = std::pow(static_cast<double>(k) / 399.0, 1.3);
    std::vector<double> plain(static_cast<std::size_t>(n + p + 2)), U(plain.size());
    REQUIRE(approximation_knots<p>(ubar, n + 1, plain).has_value());
    std::vector<double> W(ubar.size());
    SECTION("cumulative weight k: the plain knots") {
        for (std::size_t k = 0; k < W.size(); ++k) W[k] = static_cast<double>(k);
        REQUIRE(weighted_approximation_knots<p>(ubar, W, n + 1, 2.0, U).has_value());
        for (std::size_t j = 0; j < U.size(); ++j) CHECK(U[j] == Approx(plain[j]).margin(1e-12));
    }
    SECTION("points 180..220 ten times as heavy: most spans there, none with fewer than 2 points") {
        for (std::size_t k = 1; k < W.size(); ++k) W[k] = W[k - 1] + (k > 180 && k <= 220 ? 10.0 : 1.0);
        REQUIRE(weighted_approximation_knots<p>(ubar, W, n + 1, 2.0, U).has_value());
        int in_heavy = 0;
        for (int j = p + 1; j <= n; ++j) {
            const double u = U[static_cast<std::size_t>(j)];
            in_heavy += u > ubar[180] && u < ubar[220] ? 1 : 0;
        }
        CHECK(in_heavy >= 14); // 400 / 760 of the weight there: about half of the 28 interior knots (plain: 2 or 3)
        for (int j = p; j <= n; ++j) {
            REQUIRE(U[static_cast<std::size_t>(j)] < U[static_cast<std::size_t>(j + 1)]);
            CHECK(points_in_span(ubar, U, j) >= 2);
        }
    }
    SECTION("all the weight on one point: the spans stay at least 2 points wide") {
        for (std::size_t k = 1; k < W.size(); ++k) W[k] = W[k - 1] + (k == 200 ? 1e6 : 1.0);
        REQUIRE(weighted_approximation_knots<p>(ubar, W, n + 1, 2.0, U).has_value());
        for (int j = p; j <= n; ++j) CHECK(points_in_span(ubar, U, j) >= 2);
    }
    SECTION("bad weights are refused") {
        for (std::size_t k = 0; k < W.size(); ++k) W[k] = static_cast<double>(k);
        W[100] = W[99] - 1.0; // decreasing
        CHECK(weighted_approximation_knots<p>(ubar, W, n + 1, 2.0, U).error().code == sb::Errc::invalid_argument);
        std::vector<double> shorter(W.begin(), W.end() - 1);
        CHECK(weighted_approximation_knots<p>(ubar, shorter, n + 1, 2.0, U).error().code == sb::Errc::invalid_argument);
        std::vector<double> zero(W.size(), 0.0);
        CHECK(weighted_approximation_knots<p>(ubar, zero, n + 1, 2.0, U).error().code == sb::Errc::invalid_argument);
    }
}
