#pragma once
// B-spline basis functions: span search, the nonzero basis functions of a
// span and their derivatives. Names and structure follow Piegl & Tiller,
// "The NURBS Book" (2nd ed.), chapter 2; the algorithm number is given with
// each function so the code can be checked against the book line by line.
//
// Conventions (the book's): a curve of degree p with n+1 control points has
// the knot vector U = {u_0, ..., u_m}, m = n + p + 1. Its domain is
// [u_p, u_{n+1}]. Everything here is fixed-size and allocation-free; the
// degree is a template parameter so every scratch array has a static size.
#include <algorithm>
#include <array>
#include <span>

namespace sb::nurbs {

/// The p+1 nonzero basis values N_{span-p,p}(u) ... N_{span,p}(u).
template <int P>
using BasisValues = std::array<double, P + 1>;

/// ders[k][j] = k-th derivative of N_{span-p+j,p}(u), k = 0..D.
template <int P, int D>
using BasisDerivatives = std::array<std::array<double, P + 1>, D + 1>;

/// A2.1 FindSpan: the knot span index i with u_i <= u < u_{i+1}, for
/// i in [p, n]. `n` is the book's n (number of control points - 1).
/// The right end of the domain, u = u_{n+1}, belongs to the last span n (the
/// book's special case), and u outside the domain is clamped to the first or
/// last span, so the result is always a valid index. A NaN u ends the binary
/// search at once and yields some valid span; callers that care check u.
inline int find_span(int n, int p, double u, std::span<const double> U) noexcept {
    if (u >= U[static_cast<std::size_t>(n + 1)]) return n;
    if (u <= U[static_cast<std::size_t>(p)]) return p;
    int low = p;
    int high = n + 1;
    int mid = (low + high) / 2;
    while (u < U[static_cast<std::size_t>(mid)] || u >= U[static_cast<std::size_t>(mid + 1)]) {
        if (u < U[static_cast<std::size_t>(mid)]) high = mid;
        else low = mid;
        mid = (low + high) / 2;
    }
    return mid;
}

/// A2.2 BasisFuns: the p+1 nonzero basis functions at u in knot span `span`.
/// Uses the triangular recurrence with the left/right differences, which
/// avoids the 0/0 terms of the Cox-de Boor formula.
template <int P>
inline void basis_funs(int span, double u, std::span<const double> U, BasisValues<P>& N) noexcept {
    static_assert(P >= 0, "degree must be non-negative");
    std::array<double, P + 1> left{};
    std::array<double, P + 1> right{};
    const auto i = static_cast<std::size_t>(span);
    N[0] = 1.0;
    for (std::size_t j = 1; j <= static_cast<std::size_t>(P); ++j) {
        left[j] = u - U[i + 1 - j];
        right[j] = U[i + j] - u;
        double saved = 0.0;
        for (std::size_t r = 0; r < j; ++r) {
            const double temp = N[r] / (right[r + 1] + left[j - r]);
            N[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        N[j] = saved;
    }
}

/// A2.3 DersBasisFuns: the nonzero basis functions and their derivatives up
/// to order D at u in knot span `span`. Derivatives above the degree are
/// identically zero (the book requires n <= p; we fill the rest with zeros).
template <int P, int D>
inline void ders_basis_funs(int span, double u, std::span<const double> U, BasisDerivatives<P, D>& ders) noexcept {
    static_assert(P >= 0 && D >= 0, "degree and derivative order must be non-negative");
    constexpr int kDu = D < P ? D : P; // highest nonzero derivative order
    constexpr auto p = static_cast<std::size_t>(P);
    const auto i = static_cast<std::size_t>(span);

    // ndu: basis functions (upper triangle) and knot differences (lower).
    std::array<std::array<double, P + 1>, P + 1> ndu{};
    std::array<double, P + 1> left{};
    std::array<double, P + 1> right{};
    ndu[0][0] = 1.0;
    for (std::size_t j = 1; j <= p; ++j) {
        left[j] = u - U[i + 1 - j];
        right[j] = U[i + j] - u;
        double saved = 0.0;
        for (std::size_t r = 0; r < j; ++r) {
            ndu[j][r] = right[r + 1] + left[j - r];
            const double temp = ndu[r][j - 1] / ndu[j][r];
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    for (std::size_t j = 0; j <= p; ++j) ders[0][j] = ndu[j][p];

    // Derivatives by the book's two-row table a[s1], a[s2] of coefficients.
    std::array<std::array<double, P + 1>, 2> a{};
    for (int r = 0; r <= P; ++r) {
        std::size_t s1 = 0;
        std::size_t s2 = 1;
        a[0][0] = 1.0;
        for (int k = 1; k <= kDu; ++k) {
            double d = 0.0;
            const int rk = r - k;
            const int pk = P - k;
            const auto upk1 = static_cast<std::size_t>(pk + 1);
            if (r >= k) {
                a[s2][0] = a[s1][0] / ndu[upk1][static_cast<std::size_t>(rk)];
                d = a[s2][0] * ndu[static_cast<std::size_t>(rk)][static_cast<std::size_t>(pk)];
            }
            const int j1 = rk >= -1 ? 1 : -rk;
            const int j2 = (r - 1 <= pk) ? k - 1 : P - r;
            for (int j = j1; j <= j2; ++j) {
                const auto uj = static_cast<std::size_t>(j);
                const auto rkj = static_cast<std::size_t>(rk + j);
                a[s2][uj] = (a[s1][uj] - a[s1][uj - 1]) / ndu[upk1][rkj];
                d += a[s2][uj] * ndu[rkj][static_cast<std::size_t>(pk)];
            }
            if (r <= pk) {
                const auto uk = static_cast<std::size_t>(k);
                const auto ur = static_cast<std::size_t>(r);
                a[s2][uk] = -a[s1][uk - 1] / ndu[upk1][ur];
                d += a[s2][uk] * ndu[ur][static_cast<std::size_t>(pk)];
            }
            ders[static_cast<std::size_t>(k)][static_cast<std::size_t>(r)] = d;
            std::swap(s1, s2);
        }
    }
    // Multiply by the factors p!/(p-k)!.
    double factor = P;
    for (int k = 1; k <= kDu; ++k) {
        for (std::size_t j = 0; j <= p; ++j) ders[static_cast<std::size_t>(k)][j] *= factor;
        factor *= (P - k);
    }
    for (int k = kDu + 1; k <= D; ++k) ders[static_cast<std::size_t>(k)].fill(0.0);
}

} // namespace sb::nurbs
