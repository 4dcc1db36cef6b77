#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "suturebox/nurbs/basis.hpp"

using namespace sb::nurbs;

namespace {
// The NURBS Book, Ex2.3/Ex2.4: p = 2, U = {0,0,0,1,2,3,4,4,5,5,5}, so n = 7.
constexpr std::array<double, 11> kBookU{0, 0, 0, 1, 2, 3, 4, 4, 5, 5, 5};
constexpr int kBookN = 7;
// A cubic with uneven interior knots for generic checks.
constexpr std::array<double, 12> kCubicU{0, 0, 0, 0, 0.1, 0.15, 0.5, 0.8, 1, 1, 1, 1};
constexpr int kCubicN = 7;
} // namespace

TEST_CASE("A2.1 find_span on the book's knot vector") {
    CHECK(find_span(kBookN, 2, 2.5, kBookU) == 4);
    CHECK(find_span(kBookN, 2, 0.0, kBookU) == 2);
    CHECK(find_span(kBookN, 2, 0.5, kBookU) == 2);
    CHECK(find_span(kBookN, 2, 1.0, kBookU) == 3);
    CHECK(find_span(kBookN, 2, 3.999, kBookU) == 5);
    CHECK(find_span(kBookN, 2, 4.0, kBookU) == 7); // double knot at 4: span [4,5)
    CHECK(find_span(kBookN, 2, 5.0, kBookU) == 7); // right end belongs to the last span
    // Outside the domain: clamped to the end spans, never out of range.
    CHECK(find_span(kBookN, 2, -3.0, kBookU) == 2);
    CHECK(find_span(kBookN, 2, 9.0, kBookU) == 7);
    const int nan_span = find_span(kBookN, 2, std::nan(""), kBookU);
    CHECK(nan_span >= 2);
    CHECK(nan_span <= 7);
}

TEST_CASE("A2.2 basis_funs matches the book's example at u = 5/2") {
    BasisValues<2> N;
    basis_funs<2>(4, 2.5, kBookU, N);
    CHECK(N[0] == Approx(1.0 / 8.0).margin(1e-15));
    CHECK(N[1] == Approx(6.0 / 8.0).margin(1e-15));
    CHECK(N[2] == Approx(1.0 / 8.0).margin(1e-15));
}

TEST_CASE("A2.3 ders_basis_funs matches the book's example derivatives") {
    // Ex2.4: on [2,3] N_{2,2} = (3-u)^2/2, N_{3,2} = -11/2 + 5u - u^2,
    // N_{4,2} = (u-2)^2/2; at u = 5/2 their derivatives are -1/2, 0, 1/2 and
    // their second derivatives 1, -2, 1.
    BasisDerivatives<2, 3> d;
    ders_basis_funs<2, 3>(4, 2.5, kBookU, d);
    const std::array<std::array<double, 3>, 4> expected{{{0.125, 0.75, 0.125}, {-0.5, 0.0, 0.5}, {1.0, -2.0, 1.0}, {0, 0, 0}}};
    for (std::size_t k = 0; k < 4; ++k)
        for (std::size_t j = 0; j < 3; ++j) CHECK(d[k][j] == Approx(expected[k][j]).margin(1e-14));
}

TEST_CASE("cubic basis functions form a partition of unity and agree between A2.2 and A2.3") {
    for (int i = 0; i <= 200; ++i) {
        const double u = i / 200.0;
        const int span = find_span(kCubicN, 3, u, kCubicU);
        BasisValues<3> N;
        basis_funs<3>(span, u, kCubicU, N);
        BasisDerivatives<3, 3> d;
        ders_basis_funs<3, 3>(span, u, kCubicU, d);
        double sum = 0.0;
        double dsum = 0.0;
        double d2sum = 0.0;
        for (std::size_t j = 0; j < 4; ++j) {
            sum += N[j];
            dsum += d[1][j];
            d2sum += d[2][j];
            CHECK(N[j] >= 0.0);
            CHECK(d[0][j] == Approx(N[j]).margin(1e-15));
        }
        CHECK(sum == Approx(1.0).margin(1e-14));
        CHECK(dsum == Approx(0.0).margin(1e-10)); // derivatives of a constant
        CHECK(d2sum == Approx(0.0).margin(1e-8));
    }
}

TEST_CASE("A2.3 cubic basis derivatives agree with finite differences") {
    const double h = 1e-6;
    for (double u : {0.03, 0.12, 0.3, 0.62, 0.9}) {
        const int span = find_span(kCubicN, 3, u, kCubicU);
        BasisDerivatives<3, 3> d;
        BasisDerivatives<3, 3> dp;
        BasisDerivatives<3, 3> dm;
        ders_basis_funs<3, 3>(span, u, kCubicU, d);
        // Same span on both sides (no knot within h of these u).
        ders_basis_funs<3, 3>(span, u + h, kCubicU, dp);
        ders_basis_funs<3, 3>(span, u - h, kCubicU, dm);
        for (std::size_t k = 0; k < 3; ++k) {
            for (std::size_t j = 0; j < 4; ++j) {
                const double fd = (dp[k][j] - dm[k][j]) / (2.0 * h);
                const double scale = std::max(1.0, std::abs(d[k + 1][j]));
                CHECK(std::abs(fd - d[k + 1][j]) / scale < 1e-5);
            }
        }
    }
}
