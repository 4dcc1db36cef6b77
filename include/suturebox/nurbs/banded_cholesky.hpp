#pragma once
// A symmetric positive definite banded linear system with several right-hand
// sides, solved by banded Cholesky (A = L L^T). Fixed capacity, no heap.
//
// Why banded: in a B-spline least-squares fit each data row touches only p+1
// consecutive basis functions, so N^T N has half-bandwidth p; a second
// difference smoothness term has half-bandwidth 2. Factoring the band costs
// O(n b^2) instead of O(n^3) and the storage is n (b+1) doubles.
#include <array>
#include <cmath>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"

namespace sb::nurbs {

/// MaxN: capacity (unknowns), B: half-bandwidth, Cols: right-hand sides.
template <int MaxN, int B, int Cols>
class BandedSpdSystem {
public:
    static_assert(MaxN >= 1 && B >= 0 && Cols >= 1, "bad banded system shape");
    using Rhs = Eigen::Matrix<double, Cols, 1>;

    /// Relative pivot threshold: a pivot that shrinks below this fraction of
    /// its original diagonal entry means the matrix is (numerically) singular.
    static constexpr double kPivotTolerance = 1e-13;

    /// Starts a new n x n system, all zero. Fails with capacity_exceeded for n > MaxN.
    Status reset(int n) noexcept {
        if (n < 0 || n > MaxN) return fail(Errc::capacity_exceeded, "banded system larger than its capacity");
        n_ = n;
        for (int i = 0; i < n; ++i) {
            band_[ui(i)].fill(0.0);
            rhs_[ui(i)].setZero();
        }
        return {};
    }
    int size() const noexcept { return n_; }

    /// Lower-band entry A(i, j), 0 <= i - j <= B. Only the lower half is
    /// stored: add each off-diagonal product once.
    double& lower(int i, int j) noexcept { return band_[ui(i)][ui(i - j)]; }
    Rhs& rhs(int i) noexcept { return rhs_[ui(i)]; }
    /// After solve(): the solution x_i.
    const Rhs& solution(int i) const noexcept { return rhs_[ui(i)]; }

    /// Factors in place (A -> L) and overwrites the right-hand sides with the
    /// solution. Fails with singular when a pivot is not safely positive
    /// (not positive definite, rank deficient, or NaN in the matrix).
    Status solve() noexcept {
        // Banded Cholesky, row by row: L(i,j) for max(0,i-B) <= j <= i.
        for (int i = 0; i < n_; ++i) {
            const int j0 = i - B > 0 ? i - B : 0;
            for (int j = j0; j <= i; ++j) {
                double s = lower(i, j);
                for (int k = j0; k < j; ++k) s -= lower(i, k) * lower(j, k);
                if (i == j) {
                    const double original = lower(i, i);
                    if (!(s > kPivotTolerance * original) || !(original > 0.0))
                        return fail(Errc::singular, "normal equations are not positive definite");
                    lower(i, i) = std::sqrt(s);
                } else {
                    lower(i, j) = s / lower(j, j);
                }
            }
        }
        // Forward substitution L y = b.
        for (int i = 0; i < n_; ++i) {
            const int j0 = i - B > 0 ? i - B : 0;
            Rhs s = rhs_[ui(i)];
            for (int k = j0; k < i; ++k) s -= lower(i, k) * rhs_[ui(k)];
            rhs_[ui(i)] = s / lower(i, i);
        }
        // Back substitution L^T x = y.
        for (int i = n_ - 1; i >= 0; --i) {
            const int k1 = i + B < n_ - 1 ? i + B : n_ - 1;
            Rhs s = rhs_[ui(i)];
            for (int k = i + 1; k <= k1; ++k) s -= lower(k, i) * rhs_[ui(k)];
            rhs_[ui(i)] = s / lower(i, i);
        }
        return {};
    }

private:
    static std::size_t ui(int i) noexcept { return static_cast<std::size_t>(i); }

    std::array<std::array<double, B + 1>, MaxN> band_{};
    std::array<Rhs, MaxN> rhs_{};
    int n_ = 0;
};

} // namespace sb::nurbs
