// See nurbs_bench.hpp. Setup (data, workspaces, the fitted curve) happens
// outside the timed lambdas; each lambda does exactly the measured operation.
#include "nurbs_bench.hpp"

#include <array>
#include <cmath>
#include <memory>
#include <random>

#include "suturebox/nurbs/nurbs.hpp"

namespace sb::bench {

namespace {

constexpr int kFitPoints = 500;
constexpr int kQueryPoints = 200;
using Curve32 = nurbs::Curve3d<32>;

// A realistic thread: ~12 cm in metres, a loose loop and a wave, with 0.3 mm
// triangulation noise (a fixed seed, so every run measures the same data).
std::vector<Eigen::Vector3d> thread_points(int count) {
    std::mt19937 rng(1234);
    std::normal_distribution<double> noise(0.0, 0.3e-3);
    std::vector<Eigen::Vector3d> pts(static_cast<std::size_t>(count));
    for (int k = 0; k < count; ++k) {
        const double t = k / (count - 1.0);
        const double a = 7.0 * t;
        pts[static_cast<std::size_t>(k)] =
            Eigen::Vector3d(0.1 * t + 0.012 * std::cos(a), 0.015 * std::sin(a) + 0.02 * t * t, 0.006 * std::sin(2.1 * a + 0.4)) +
            Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    }
    return pts;
}

// Keeps results observable so the optimiser cannot drop the work.
volatile double g_sink = 0.0;

} // namespace

std::vector<CaseResult> run_nurbs_benchmarks() {
    std::vector<CaseResult> results;
    const auto pts = thread_points(kFitPoints);
    std::vector<Eigen::Vector2d> pts2(pts.size());
    for (std::size_t k = 0; k < pts.size(); ++k) pts2[k] = 4000.0 * pts[k].head<2>(); // pixels-ish

    // Workspaces are a few kB each: heap-allocate them once, here, not in the loop.
    auto fitter = std::make_unique<nurbs::CurveFitter3d<32, 512>>();
    auto fitter2 = std::make_unique<nurbs::CurveFitter2d<32, 512>>();
    auto curve = std::make_unique<Curve32>();
    auto curve2 = std::make_unique<nurbs::Curve2d<32>>();
    auto table = std::make_unique<nurbs::ArcLengthTable<Curve32>>();
    auto projector = std::make_unique<nurbs::Projector<Curve32>>();
    auto out = std::make_unique<std::array<Eigen::Vector3d, kQueryPoints>>();
    nurbs::FitOptions options;
    options.num_control_points = 32;
    options.smoothing = 1e-3;

    results.push_back(time_case("nurbs_fit_3d_32cp_500pts", "3D, 32 control points, 500 noisy points, chord length, lambda 1e-3",
                                20, 500, [&] { g_sink = fitter->fit(pts, options, *curve).has_value(); }));
    results.push_back(time_case("nurbs_fit_2d_32cp_500pts", "2D, 32 control points, 500 points, chord length, lambda 1e-3", 20,
                                500, [&] { g_sink = fitter2->fit(pts2, options, *curve2).has_value(); }));

    // The curve the remaining cases use.
    if (!fitter->fit(pts, options, *curve)) return results;
    if (!table->build(*curve)) return results;
    if (!projector->build(*curve)) return results;

    results.push_back(time_case("nurbs_eval_200pts", "200 points uniform in u, 3D, 32 control points", 50, 2000, [&] {
        const auto st = nurbs::sample_uniform_u(*curve, std::span(*out));
        g_sink = st.has_value() ? (*out)[kQueryPoints / 2].x() : 0.0;
    }));

    // Query points: off the curve by up to ~2 mm, like mask/trace points.
    std::vector<Eigen::Vector3d> queries(kQueryPoints);
    {
        std::mt19937 rng(99);
        std::uniform_real_distribution<double> off(-2e-3, 2e-3);
        for (int i = 0; i < kQueryPoints; ++i)
            queries[static_cast<std::size_t>(i)] = curve->point(i / (kQueryPoints - 1.0)) + Eigen::Vector3d(off(rng), off(rng), off(rng));
    }
    results.push_back(time_case("nurbs_closest_point_200pts", "200 projections onto a 32-control-point 3D curve, polyline built inside",
                                20, 500, [&] {
                                    double sum = 0.0;
                                    if (projector->build(*curve)) {
                                        for (const auto& q : queries) sum += projector->project(*curve, q).distance;
                                    }
                                    g_sink = sum;
                                }));
    results.push_back(time_case("nurbs_arclength_table_build", "cumulative arc length, 29 spans x 4 x Gauss-Legendre 8", 20, 500,
                                [&] { g_sink = table->build(*curve).has_value() ? table->total_length() : 0.0; }));
    results.push_back(time_case("nurbs_sample_arclength_200pts", "200 points uniform in normalized arc length (table prebuilt)", 20,
                                500, [&] {
                                    const auto st = nurbs::sample_uniform_arclength(*curve, *table, std::span(*out));
                                    g_sink = st.has_value() ? (*out)[kQueryPoints / 2].x() : 0.0;
                                }));
    return results;
}

} // namespace sb::bench
