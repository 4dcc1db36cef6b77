#include "suturebox/tracking/fixed_parameter_fit.hpp"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include "suturebox/nurbs/basis.hpp"

namespace sb::track {

namespace {
constexpr int kDegree = 3;
} // namespace

FixedParameterFit::FixedParameterFit(int control_points, int samples)
    : k_(control_points), n_(samples), knots_(static_cast<std::size_t>(control_points + kDegree + 1)),
      span_(static_cast<std::size_t>(samples)), basis_(static_cast<std::size_t>(samples) * (kDegree + 1)),
      solve_(static_cast<std::size_t>(control_points) * static_cast<std::size_t>(samples)),
      ctrl_(static_cast<std::size_t>(control_points)) {}

Result<std::unique_ptr<FixedParameterFit>> FixedParameterFit::create(int control_points, int samples, double lambda) {
    if (control_points < kDegree + 1 || control_points > recon::kThreadControlPoints)
        return fail(Errc::invalid_argument, "tracking: control points must be 4..32");
    if (samples <= control_points || samples > 4096)
        return fail(Errc::invalid_argument, "tracking: correction points must exceed the control points (and be at most 4096)");
    if (!(lambda >= 0.0) || !std::isfinite(lambda)) return fail(Errc::invalid_argument, "tracking: smoothing must be finite and >= 0");
    std::unique_ptr<FixedParameterFit> f(new FixedParameterFit(control_points, samples));
    const int K = control_points;
    const int N = samples;
    // Uniform clamped knots on [0, 1].
    const int pieces = K - kDegree;
    for (int j = 0; j <= kDegree; ++j) {
        f->knots_[static_cast<std::size_t>(j)] = 0.0;
        f->knots_[static_cast<std::size_t>(K + j)] = 1.0;
    }
    for (int j = 1; j < pieces; ++j) f->knots_[static_cast<std::size_t>(kDegree + j)] = static_cast<double>(j) / pieces;
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(N, K);
    nurbs::BasisValues<kDegree> Nb;
    for (int i = 0; i < N; ++i) {
        const double t = f->parameter(i);
        const int span = nurbs::find_span(K - 1, kDegree, t, std::span<const double>(f->knots_));
        nurbs::basis_funs<kDegree>(span, t, std::span<const double>(f->knots_), Nb);
        f->span_[static_cast<std::size_t>(i)] = span;
        for (int a = 0; a <= kDegree; ++a) {
            f->basis_[static_cast<std::size_t>(i * (kDegree + 1) + a)] = Nb[static_cast<std::size_t>(a)];
            B(i, span - kDegree + a) = Nb[static_cast<std::size_t>(a)];
        }
    }
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(K - 2, K);
    for (int j = 0; j + 2 < K; ++j) {
        D(j, j) = 1.0;
        D(j, j + 1) = -2.0;
        D(j, j + 2) = 1.0;
    }
    const Eigen::MatrixXd A = B.transpose() * B + (N * lambda) * (D.transpose() * D);
    Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12))
        return fail(Errc::singular, "tracking: the fixed-parameter normal equations are singular");
    const Eigen::MatrixXd M = ldlt.solve(B.transpose());
    for (int r = 0; r < K; ++r)
        for (int c = 0; c < N; ++c) f->solve_[static_cast<std::size_t>(r * N + c)] = M(r, c);
    return f;
}

void FixedParameterFit::evaluate(const recon::ThreadCurve3d& curve, std::span<Eigen::Vector3d> out) const noexcept {
    const auto Pw = curve.weighted_control_points();
    for (int i = 0; i < n_; ++i) {
        const int first = span_[static_cast<std::size_t>(i)] - kDegree;
        Eigen::Vector4d cw = Eigen::Vector4d::Zero();
        for (int a = 0; a <= kDegree; ++a)
            cw += basis_[static_cast<std::size_t>(i * (kDegree + 1) + a)] * Pw[static_cast<std::size_t>(first + a)];
        out[static_cast<std::size_t>(i)] = cw.head<3>() / cw[3];
    }
}

Status FixedParameterFit::update(std::span<const Eigen::Vector3d> targets, recon::ThreadCurve3d& curve) noexcept {
    if (targets.size() != static_cast<std::size_t>(n_)) return fail(Errc::invalid_argument, "tracking: one target per correction point");
    for (const Eigen::Vector3d& q : targets)
        if (!q.allFinite()) return fail(Errc::invalid_argument, "tracking: non-finite target point");
    for (int r = 0; r < k_; ++r) {
        const double* m = &solve_[static_cast<std::size_t>(r * n_)];
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int i = 0; i < n_; ++i) c += m[i] * targets[static_cast<std::size_t>(i)];
        ctrl_[static_cast<std::size_t>(r)] = c;
    }
    return curve.assign(std::span<const Eigen::Vector3d>(ctrl_.data(), ctrl_.size()), {}, knots());
}

} // namespace sb::track
