#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/tracking/fixed_parameter_fit.hpp"

using sb::track::FixedParameterFit;

TEST_CASE("the fixed-parameter fit reproduces a spline on its own knots and agrees with the curve") {
    auto fit = FixedParameterFit::create(32, 200, 0.0);
    REQUIRE(fit.has_value());
    FixedParameterFit& f = **fit;
    CHECK(f.knots().size() == 36);
    CHECK(f.knots().front() == 0.0);
    CHECK(f.knots().back() == 1.0);
    std::vector<Eigen::Vector3d> ctrl;
    for (int i = 0; i < 32; ++i) ctrl.emplace_back(std::sin(0.3 * i), 0.1 * i * i, std::cos(0.2 * i) + 250.0);
    sb::recon::ThreadCurve3d truth;
    REQUIRE(truth.assign(ctrl, {}, f.knots()));
    std::vector<Eigen::Vector3d> pts(200);
    f.evaluate(truth, pts);
    for (int i = 0; i < 200; i += 17) CHECK((pts[i] - truth.point(f.parameter(i))).norm() < 1e-12);
    sb::recon::ThreadCurve3d fitted;
    REQUIRE(f.update(pts, fitted));
    REQUIRE(fitted.num_control_points() == 32);
    for (int i = 0; i < 32; ++i) CHECK((fitted.control_point(i) - ctrl[i]).norm() < 1e-8);
}

TEST_CASE("the fixed-parameter fit smooths, refuses bad input, and does not allocate") {
    CHECK_FALSE(FixedParameterFit::create(3, 200, 0.0).has_value());
    CHECK_FALSE(FixedParameterFit::create(33, 200, 0.0).has_value());
    CHECK_FALSE(FixedParameterFit::create(32, 32, 0.0).has_value());
    CHECK_FALSE(FixedParameterFit::create(32, 200, -1.0).has_value());
    auto fit = FixedParameterFit::create(32, 200, 1e-3);
    REQUIRE(fit.has_value());
    FixedParameterFit& f = **fit;
    // A straight line with a spike: the smoothing term keeps the spike from
    // going through, the least squares keeps the line.
    std::vector<Eigen::Vector3d> pts(200);
    for (int i = 0; i < 200; ++i) pts[i] = {f.parameter(i) * 100.0, 0.0, 300.0};
    pts[100].y() = 10.0;
    sb::recon::ThreadCurve3d curve;
    std::vector<Eigen::Vector3d> out(200);
    sb::diag::AllocCounterScope scope;
    REQUIRE(f.update(pts, curve));
    f.evaluate(curve, out);
    CHECK(scope.thread_allocations() == 0);
    CHECK(std::abs(out[100].y()) < 2.0);
    CHECK(std::abs(out[10].y()) < 0.2);
    CHECK(out[199].x() == Approx(100.0).margin(0.5));
    pts[5].x() = std::nan("");
    const sb::recon::ThreadCurve3d before = curve;
    CHECK(f.update(pts, curve).error().code == sb::Errc::invalid_argument);
    CHECK(curve.control_point(3) == before.control_point(3));
    CHECK(f.update(std::span<const Eigen::Vector3d>(pts.data(), 10), curve).error().code == sb::Errc::invalid_argument);
}
