#pragma once
// FixedParameterFit: the least-squares update of the tracker (module 4).
//
// The tracked thread is a cubic B-spline with K control points on uniform
// clamped knots over [0, 1], observed at N fixed parameters t_i = i/(N-1)
// (the paper's 200 correction points). Because the parameters never change,
// the basis matrix B (N x K) is the same every frame, and so is the
// solution operator of
//
//   min_C  1/N sum_i |Q_i - B_i C|^2 + lambda sum_j |C_{j-1} - 2 C_j + C_{j+1}|^2,
//
//   C = (B^T B + N lambda D^T D)^-1 B^T Q = M Q,
//
// which create() computes once (Jackson and Cavusoglu's update of the
// control points from corrected curve points). update() is then one K x N
// matrix product per coordinate: the same arithmetic every call, no
// factorisation, no heap. The smoothing term keeps the system well posed
// where corrections are missing and damps the wiggles noisy corrections
// would put into free control points.
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"

namespace sb::track {

class FixedParameterFit {
public:
    /// Start-up: `control_points` in [4, kThreadControlPoints], `samples` >
    /// control_points, lambda >= 0 and finite.
    static Result<std::unique_ptr<FixedParameterFit>> create(int control_points, int samples, double lambda);

    int control_points() const noexcept { return k_; }
    int samples() const noexcept { return n_; }
    /// t_i = i / (samples - 1).
    double parameter(int i) const noexcept { return static_cast<double>(i) / (n_ - 1); }
    std::span<const double> knots() const noexcept { return knots_; }

    /// The curve's points at the fixed parameters, into `out` (samples()
    /// entries). Precondition: `curve` was made by this fit (same knots).
    void evaluate(const recon::ThreadCurve3d& curve, std::span<Eigen::Vector3d> out) const noexcept;

    /// Control points from target points at the fixed parameters (samples()
    /// entries, finite). Fails only on non-finite input; `curve` is unchanged then.
    Status update(std::span<const Eigen::Vector3d> targets, recon::ThreadCurve3d& curve) noexcept;

private:
    FixedParameterFit(int control_points, int samples);
    int k_;
    int n_;
    std::vector<double> knots_;
    std::vector<int> span_;           ///< per sample: knot span of t_i
    std::vector<double> basis_;       ///< per sample: the 4 nonzero basis values at t_i
    std::vector<double> solve_;       ///< M, K x N row-major
    std::vector<Eigen::Vector3d> ctrl_; ///< scratch for update()
};

} // namespace sb::track
