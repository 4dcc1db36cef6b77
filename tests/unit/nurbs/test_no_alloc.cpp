// Proof that the cycle-facing operations allocate nothing: the allocation
// counter must read zero, and they must also run inside sb::NoHeapScope (in
// the debug preset EIGEN_RUNTIME_NO_MALLOC turns any Eigen allocation there
// into an assertion failure). Counts are read into locals before any CHECK,
// because Catch2 allocates.
#include "suturebox/core/no_heap.hpp"

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include "nurbs_test_curves.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/nurbs/nurbs.hpp"

using namespace sb::nurbs;

namespace {
using Curve32 = Curve3d<32>;

struct Fixture {
    std::vector<Eigen::Vector3d> pts;
    std::unique_ptr<CurveFitter3d<32, 512>> fitter = std::make_unique<CurveFitter3d<32, 512>>();
    std::unique_ptr<Curve32> curve = std::make_unique<Curve32>();
    std::unique_ptr<ArcLengthTable<Curve32>> table = std::make_unique<ArcLengthTable<Curve32>>();
    std::unique_ptr<Projector<Curve32>> projector = std::make_unique<Projector<Curve32>>();
    std::array<Eigen::Vector3d, 200> out{};
    std::array<double, 200> params{};

    Fixture() : pts(500) {
        for (std::size_t k = 0; k < pts.size(); ++k) {
            const double t = static_cast<double>(k) / 499.0;
            pts[k] = test::thread_shape(t) + 1e-4 * Eigen::Vector3d(std::sin(97.0 * t), std::cos(61.0 * t), std::sin(13.0 * t));
        }
    }
};
} // namespace

TEST_CASE("nurbs fit evaluation projection and sampling allocate nothing") {
    REQUIRE(sb::diag::alloc_hook_active());
    Fixture f;
    FitOptions opt;
    opt.smoothing = 0.01;
    double sink = 0.0;

    sb::diag::AllocCounterScope scope;
    bool all_ok = true;
    {
        sb::NoHeapScope no_heap;
        all_ok = all_ok && f.fitter->fit(f.pts, opt, *f.curve).has_value();
        opt.parametrization = Parametrization::centripetal;
        all_ok = all_ok && f.fitter->fit(f.pts, opt, *f.curve).has_value();
        all_ok = all_ok && f.fitter->fit_with_parameters(f.pts, f.fitter->parameters(), opt, *f.curve).has_value();
    }
    const auto after_fit = scope.thread_allocations();
    {
        sb::NoHeapScope no_heap;
        sink += f.curve->point(0.3).sum();
        sink += f.curve->derivatives<3>(0.7)[2].sum();
        all_ok = all_ok && sample_uniform_u(*f.curve, std::span(f.out), std::span(f.params)).has_value();
    }
    const auto after_eval = scope.thread_allocations();
    {
        sb::NoHeapScope no_heap;
        all_ok = all_ok && f.projector->build(*f.curve).has_value();
        for (const auto& p : f.out) sink += f.projector->project(*f.curve, p + Eigen::Vector3d(1e-3, 0, 0)).distance;
        sink += closest_point(*f.curve, f.pts[17]).distance;
    }
    const auto after_projection = scope.thread_allocations();
    {
        sb::NoHeapScope no_heap;
        all_ok = all_ok && f.table->build(*f.curve).has_value();
        all_ok = all_ok && sample_uniform_arclength(*f.curve, *f.table, std::span(f.out)).has_value();
        sink += f.table->point_at_arclength(*f.curve, 0.25).sum();
        sink += arc_length(*f.curve);
    }
    const auto after_arclength = scope.thread_allocations();
    {
        // Error paths allocate nothing either.
        sb::NoHeapScope no_heap;
        opt.num_control_points = 64;
        all_ok = all_ok && !f.fitter->fit(f.pts, opt, *f.curve).has_value();
        opt.num_control_points = 32;
        std::array<Eigen::Vector3d, 40> same;
        same.fill(Eigen::Vector3d(1, 2, 3));
        all_ok = all_ok && !f.fitter->fit(same, opt, *f.curve).has_value();
    }
    const auto total = scope.thread_allocations();

    CHECK(all_ok);
    CHECK(std::isfinite(sink));
    CHECK(after_fit == 0);
    CHECK(after_eval == 0);
    CHECK(after_projection == 0);
    CHECK(after_arclength == 0);
    CHECK(total == 0);
}
