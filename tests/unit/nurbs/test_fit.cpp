#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "nurbs_test_curves.hpp"
#include "suturebox/nurbs/closest_point.hpp"
#include "suturebox/nurbs/fit.hpp"

using namespace sb::nurbs;

namespace {
using Fitter = CurveFitter3d<32, 512>;
using Curve32 = Curve3d<32>;

// Roughness of a control polygon: sum of squared second differences.
template <class C>
double roughness(const C& c) {
    double r = 0.0;
    for (int i = 1; i + 1 < c.num_control_points(); ++i)
        r += (c.control_point(i - 1) - 2.0 * c.control_point(i) + c.control_point(i + 1)).squaredNorm();
    return r;
}

std::vector<Eigen::Vector3d> thread_samples(int count, double noise_sigma, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, noise_sigma);
    std::vector<Eigen::Vector3d> pts(static_cast<std::size_t>(count));
    for (int k = 0; k < count; ++k) {
        const double t = k / (count - 1.0);
        pts[static_cast<std::size_t>(k)] = test::thread_shape(t);
        if (noise_sigma > 0.0 && k > 0 && k + 1 < count)
            pts[static_cast<std::size_t>(k)] += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    }
    return pts;
}
} // namespace

TEST_CASE("nurbs least-squares fit recovers a known spline from its exact samples") {
    // Known cubic with K control points on the knots our convention builds
    // for these parameters; its exact samples must give it back.
    for (int K : {6, 12, 32}) {
        const int count = 400;
        std::mt19937 rng(7u + static_cast<unsigned>(K));
        std::uniform_real_distribution<double> coord(-1.0, 1.0);
        std::vector<double> params(static_cast<std::size_t>(count));
        for (int k = 0; k < count; ++k) params[static_cast<std::size_t>(k)] = std::pow(k / (count - 1.0), 1.3); // uneven
        std::vector<double> knots(static_cast<std::size_t>(K + 4));
        REQUIRE(approximation_knots<3>(params, K, knots).has_value());
        std::vector<Eigen::Vector3d> ctrl(static_cast<std::size_t>(K));
        for (auto& c : ctrl) c = Eigen::Vector3d(coord(rng), coord(rng), coord(rng));
        Curve32 truth;
        REQUIRE(truth.assign(ctrl, {}, knots).has_value());
        std::vector<Eigen::Vector3d> pts(static_cast<std::size_t>(count));
        for (int k = 0; k < count; ++k) pts[static_cast<std::size_t>(k)] = truth.point(params[static_cast<std::size_t>(k)]);

        auto fitter = std::make_unique<Fitter>();
        Curve32 fitted;
        FitOptions opt;
        opt.num_control_points = K;
        REQUIRE(fitter->fit_with_parameters(pts, params, opt, fitted).has_value());
        REQUIRE(fitted.num_control_points() == K);
        double worst = 0.0;
        for (int i = 0; i < K; ++i) worst = std::max(worst, (fitted.control_point(i) - truth.control_point(i)).norm());
        CHECK(worst < 1e-8);
        for (int i = 0; i < fitted.num_knots(); ++i) CHECK(fitted.knot(i) == knots[static_cast<std::size_t>(i)]);
        CHECK(fitted.weight(K / 2) == 1.0);
    }
}

TEST_CASE("nurbs fit with chord-length parameters follows a smooth thread closely") {
    const auto pts = thread_samples(500, 0.0, 1);
    auto fitter = std::make_unique<Fitter>();
    Curve32 c;
    REQUIRE(fitter->fit(pts, FitOptions{}, c).has_value());
    CHECK(c.num_control_points() == 32);
    CHECK(c.degree() == 3);
    // Clamped ends: first/last control points are the first/last data points.
    CHECK((c.control_point(0) - pts.front()).norm() == 0.0);
    CHECK((c.control_point(31) - pts.back()).norm() == 0.0);
    Projector<Curve32> proj;
    REQUIRE(proj.build(c).has_value());
    double worst = 0.0;
    for (const auto& p : pts) worst = std::max(worst, proj.project(c, p).distance);
    // Approximation error, not noise: measured 15 um with 32 control points
    // (130 um with 16) on a 10 cm thread.
    CHECK(worst < 3e-5);
    CHECK(fitter->parameters().size() == 500);
    CHECK(fitter->parameters().back() == 1.0);
}

TEST_CASE("nurbs noisy fit stays close and the smoothness term removes wiggles") {
    const double sigma = 0.5e-3; // 0.5 mm noise on a 10 cm thread
    const auto pts = thread_samples(500, sigma, 42);
    auto fitter = std::make_unique<Fitter>();
    Curve32 plain;
    Curve32 smooth;
    FitOptions opt;
    REQUIRE(fitter->fit(pts, opt, plain).has_value());
    opt.smoothing = 0.01;
    REQUIRE(fitter->fit(pts, opt, smooth).has_value());

    // Distance of each fitted curve to the noise-free truth.
    auto deviation = [](const Curve32& c) {
        double worst = 0.0;
        double sum2 = 0.0;
        const int samples = 1000;
        Projector<Curve32> proj;
        const auto st = proj.build(c);
        (void)st;
        for (int i = 0; i < samples; ++i) {
            const double d = proj.project(c, test::thread_shape(i / (samples - 1.0))).distance;
            worst = std::max(worst, d);
            sum2 += d * d;
        }
        return std::pair<double, double>{worst, std::sqrt(sum2 / samples)};
    };
    const auto [plain_max, plain_rms] = deviation(plain);
    const auto [smooth_max, smooth_rms] = deviation(smooth);
    INFO("plain max " << plain_max << " rms " << plain_rms << "  smooth max " << smooth_max << " rms " << smooth_rms);
    INFO("roughness plain " << roughness(plain) << " smooth " << roughness(smooth));
    // Measured: plain rms 0.40 sigma, max 0.78 sigma; smoothed rms 0.25 sigma,
    // max 0.45 sigma, roughness / 7. Checked with margin.
    CHECK(plain_rms < 0.6 * sigma);
    CHECK(smooth_rms < 0.35 * sigma);
    CHECK(smooth_max < 0.6 * sigma);
    CHECK(smooth_rms < 0.8 * plain_rms);
    CHECK(roughness(smooth) < 0.3 * roughness(plain));
}

TEST_CASE("nurbs 2D fit works like the 3D one") {
    std::vector<Eigen::Vector2d> pts(200);
    for (std::size_t k = 0; k < pts.size(); ++k) {
        const double t = static_cast<double>(k) / 199.0;
        pts[k] = Eigen::Vector2d(400.0 * t, 100.0 * std::sin(5.0 * t)); // pixels
    }
    auto fitter = std::make_unique<CurveFitter2d<32, 256>>();
    Curve2d<32> c;
    REQUIRE(fitter->fit(pts, FitOptions{}, c).has_value());
    double worst = 0.0;
    const auto params = fitter->parameters();
    for (std::size_t k = 0; k < pts.size(); ++k) worst = std::max(worst, (c.point(params[k]) - pts[k]).norm());
    CHECK(worst < 3e-3); // pixels; measured 1.1e-3 (and 0.058 with 16, 2.5 with 8 control points)
}

TEST_CASE("nurbs fit reports bad input as error values") {
    auto fitter = std::make_unique<Fitter>();
    Curve32 c;
    const auto good = thread_samples(100, 0.0, 3);
    REQUIRE(fitter->fit(good, FitOptions{}, c).has_value());
    const Eigen::Vector3d before = c.point(0.3);
    FitOptions opt;

    SECTION("fewer data points than control points") {
        CHECK(fitter->fit(std::span(good).first(20), opt, c).error().code == sb::Errc::invalid_argument);
        CHECK(fitter->fit(std::span(good).first(32), opt, c).error().code == sb::Errc::invalid_argument);
    }
    SECTION("data capacity exceeded") {
        const auto many = thread_samples(513, 0.0, 3);
        CHECK(fitter->fit(many, opt, c).error().code == sb::Errc::capacity_exceeded);
    }
    SECTION("control point capacity exceeded") {
        opt.num_control_points = 33;
        CHECK(fitter->fit(good, opt, c).error().code == sb::Errc::capacity_exceeded);
        opt.num_control_points = 3;
        CHECK(fitter->fit(good, opt, c).error().code == sb::Errc::invalid_argument);
    }
    SECTION("NaN in the data") {
        auto bad = good;
        bad[50].z() = std::nan("");
        CHECK(fitter->fit(bad, opt, c).error().code == sb::Errc::invalid_argument);
        std::vector<double> params(bad.size());
        for (std::size_t k = 0; k < params.size(); ++k) params[k] = static_cast<double>(k) / 99.0;
        CHECK(fitter->fit_with_parameters(bad, params, opt, c).error().code == sb::Errc::invalid_argument);
        opt.smoothing = std::nan("");
        CHECK(fitter->fit(good, opt, c).error().code == sb::Errc::invalid_argument);
        opt.smoothing = -1.0;
        CHECK(fitter->fit(good, opt, c).error().code == sb::Errc::invalid_argument);
    }
    SECTION("degenerate data: all points identical") {
        const std::vector<Eigen::Vector3d> same(100, Eigen::Vector3d(0.01, 0.02, 0.03));
        CHECK(fitter->fit(same, opt, c).error().code == sb::Errc::singular);
        opt.parametrization = Parametrization::centripetal;
        CHECK(fitter->fit(same, opt, c).error().code == sb::Errc::singular);
    }
    SECTION("degenerate data: a long run of repeated points collapses knot spans") {
        auto bad = good;
        for (std::size_t k = 10; k < 90; ++k) bad[k] = bad[10];
        CHECK(fitter->fit(bad, opt, c).error().code == sb::Errc::invalid_argument);
    }
    // Failures leave the previous curve in place.
    CHECK((c.point(0.3) - before).norm() == 0.0);
}

TEST_CASE("nurbs fit with a tiny control count and heavy smoothing still solves") {
    const auto pts = thread_samples(50, 1e-3, 5);
    auto fitter = std::make_unique<Fitter>();
    Curve32 c;
    FitOptions opt;
    opt.num_control_points = 4; // a single Bezier segment
    REQUIRE(fitter->fit(pts, opt, c).has_value());
    opt.num_control_points = 32;
    opt.smoothing = 1e6; // control polygon pulled to a straight line
    REQUIRE(fitter->fit(pts, opt, c).has_value());
    const Eigen::Vector3d dir = (pts.back() - pts.front()).normalized();
    double off_line = 0.0;
    for (int i = 0; i < 32; ++i) {
        const Eigen::Vector3d v = c.control_point(i) - pts.front();
        off_line = std::max(off_line, (v - v.dot(dir) * dir).norm());
    }
    CHECK(off_line < 1e-5); // 10 micrometres off the chord of a 10 cm thread
}

TEST_CASE("nurbs fitter parameters are empty after a failed fit instead of stale") {
    const auto pts = thread_samples(500, 0.0, 1);
    auto fitter = std::make_unique<Fitter>();
    Curve32 c;
    REQUIRE(fitter->fit(pts, FitOptions{}, c).has_value());
    REQUIRE(fitter->parameters().size() == 500);
    std::vector<double> decreasing(pts.size());
    for (std::size_t k = 0; k < decreasing.size(); ++k) decreasing[k] = 1.0 - static_cast<double>(k) / 499.0;
    CHECK_FALSE(fitter->fit_with_parameters(pts, decreasing, FitOptions{}, c).has_value());
    CHECK(fitter->parameters().empty());
    REQUIRE(fitter->fit(pts, FitOptions{}, c).has_value());
    CHECK(fitter->parameters().size() == 500);
}

TEST_CASE("nurbs fit with knots crowded where the data turn keeps a small loop on a long thread") {
    // A 700 px thread with a loop of 8 px radius in its middle (about a
    // tenth of the control points' worth of length, drawn at 1 px
    // spacing): evenly spread spans (about 24 px each) smooth the loop
    // into a bump; weighted by the turn they crowd into it.
    std::vector<Eigen::Vector2d> pts;
    for (int k = 0; k <= 340; ++k) pts.emplace_back(static_cast<double>(k), 0.0);
    constexpr double kPi = 3.14159265358979323846;
    for (int k = 1; k < 50; ++k) {
        const double a = 2.0 * kPi * k / 50.0;
        pts.emplace_back(340.0 + 8.0 * std::sin(a), -8.0 + 8.0 * std::cos(a));
    }
    for (int k = 0; k <= 360; ++k) pts.emplace_back(340.0 + k, 0.0);
    auto fitter = std::make_unique<CurveFitter2d<32, 1024>>();
    const auto worst_error = [&](double weight) {
        FitOptions o;
        o.knot_turn_weight = weight;
        Curve2d<32> c;
        REQUIRE(fitter->fit(pts, o, c).has_value());
        const auto params = fitter->parameters();
        double worst = 0.0;
        for (std::size_t k = 0; k < pts.size(); ++k) worst = std::max(worst, (c.point(params[k]) - pts[k]).norm());
        return worst;
    };
    const double even = worst_error(0.0), crowded = worst_error(4.0);
    INFO("worst error even " << even << " px, crowded " << crowded << " px");
    CHECK(even > 3.0);
    CHECK(crowded < 0.5 * even); // measured 4.5 and 1.0 px
    FitOptions bad;
    bad.knot_turn_weight = -1.0;
    Curve2d<32> c;
    CHECK(fitter->fit(pts, bad, c).error().code == sb::Errc::invalid_argument);
}
