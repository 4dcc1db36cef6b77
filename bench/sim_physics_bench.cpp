// See sim_physics_bench.hpp. Each timed run restores the same settled
// state (a plain copy of the object, no heap) and simulates one second in
// 30 frames, so every run measures the same work.
#include "sim_physics_bench.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "suturebox/sim/random.hpp"
#include "suturebox/sim/thread_layout.hpp"
#include "suturebox/sim/thread_physics.hpp"

namespace sb::bench {

namespace {

volatile double g_sink = 0.0;

// Figures of one untimed run of a case: the worst length error over its
// frames, the solver's Gauss-Seidel fallbacks, pair-list rebuilds and how
// far the tail shortened.
struct RunFigures {
    double length_err = 0.0; // max |polyline length - length| / length over the frames
    std::uint64_t fallbacks = 0;
    std::uint64_t rebuilds = 0;
    double tail_shortening = 0.0;
};

std::string rt_note(const char* what, double median_us, const RunFigures& f) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "rt_factor=%.1f length_err=%.2f%% fallbacks=%llu rebuilds=%llu tail_shortened=%.2fmm; %s",
                  1e6 / median_us, 100.0 * f.length_err, static_cast<unsigned long long>(f.fallbacks),
                  static_cast<unsigned long long>(f.rebuilds), f.tail_shortening, what);
    return buf;
}

} // namespace

std::vector<CaseResult> run_sim_physics_benchmarks() {
    std::vector<CaseResult> results;
    sim::Phantom phantom;
    phantom.wound_local = Eigen::Vector2d(10.0, 0.0);
    sim::ThreadParams params;
    params.length_mm = 400.0;
    auto settled = std::make_unique<sim::ThreadPhysics>();
    if (!settled->configure(params, phantom)) return results;
    sim::Rng rng(7);
    sim::DrapeSpec spec;
    spec.anchor = Eigen::Vector3d(10.0, 5.0, 50.0);
    spec.loop_probability = 1.0; // the tail crosses itself: self contact in play
    auto poly = std::make_unique<sim::ThreadPolyline>();
    if (!sim::make_draped_polyline(phantom, params, spec, rng, *poly)) return results;
    if (!settled->reset(poly->span())) return results;
    if (!settled->settle(2.0)) return results;
    auto t = std::make_unique<sim::ThreadPhysics>();
    const Eigen::Vector3d a0 = settled->anchor();
    const Eigen::Vector3d away = (a0 - settled->wound_point()).normalized();

    // One untimed run of `frames` 1/30 s frames with the anchor at target(f).
    const auto figures = [&](auto target) {
        RunFigures r;
        *t = *settled;
        const double len = t->total_length(), tail0 = t->tail_length();
        const std::uint64_t fb0 = t->stretch_fallbacks(), rb0 = t->pair_list_rebuilds();
        for (int f = 1; f <= 30; ++f) {
            (void)t->step(1.0 / 30.0, target(f));
            r.length_err = std::max(r.length_err, std::abs(t->polyline_length() - len) / len);
        }
        r.fallbacks = t->stretch_fallbacks() - fb0;
        r.rebuilds = t->pair_list_rebuilds() - rb0;
        r.tail_shortening = tail0 - t->tail_length();
        return r;
    };
    const auto rest_target = [&](int) { return a0; };
    const auto pull_target = [&](int f) { return Eigen::Vector3d(a0 + (20.0 * f / 30.0) * away); };
    const RunFigures rest_fig = figures(rest_target), pull_fig = figures(pull_target);

    auto rest = time_case("sim_thread_40cm_rest_1s", "", 1, 5, [&] {
        *t = *settled;
        for (int f = 0; f < 30; ++f) (void)t->step(1.0 / 30.0, a0);
        g_sink = t->nodes()[250].z();
    });
    rest.note = rt_note("40 cm, 501 nodes, draped, default substep, 30 frames", rest.median_us, rest_fig);
    results.push_back(rest);

    // 20 mm/s away from the wound: taut after ~1 mm, then pulling through.
    auto pull = time_case("sim_thread_40cm_pull_1s", "", 1, 5, [&] {
        *t = *settled;
        for (int f = 1; f <= 30; ++f) (void)t->step(1.0 / 30.0, a0 + (20.0 * f / 30.0) * away);
        g_sink = t->tail_length();
    });
    pull.note = rt_note("40 cm, 501 nodes, gripper pulling at 20 mm/s, default substep", pull.median_us, pull_fig);
    results.push_back(pull);
    return results;
}

} // namespace sb::bench
