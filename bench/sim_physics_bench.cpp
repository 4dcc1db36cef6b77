// See sim_physics_bench.hpp. Each timed run restores the same settled
// state (a plain copy of the object, no heap) and simulates one second in
// 30 frames, so every run measures the same work.
#include "sim_physics_bench.hpp"

#include <cstdio>
#include <memory>
#include <string>

#include "suturebox/sim/random.hpp"
#include "suturebox/sim/thread_layout.hpp"
#include "suturebox/sim/thread_physics.hpp"

namespace sb::bench {

namespace {

volatile double g_sink = 0.0;

std::string rt_note(const char* what, double median_us) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "rt_factor=%.1f; %s", 1e6 / median_us, what);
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

    auto rest = time_case("sim_thread_40cm_rest_1s", "", 1, 5, [&] {
        *t = *settled;
        for (int f = 0; f < 30; ++f) (void)t->step(1.0 / 30.0, a0);
        g_sink = t->nodes()[250].z();
    });
    rest.note = rt_note("40 cm, 501 nodes, draped, 1 ms substeps, 30 frames", rest.median_us);
    results.push_back(rest);

    // 20 mm/s away from the wound: taut after ~1 mm, then pulling through.
    auto pull = time_case("sim_thread_40cm_pull_1s", "", 1, 5, [&] {
        *t = *settled;
        for (int f = 1; f <= 30; ++f) (void)t->step(1.0 / 30.0, a0 + (20.0 * f / 30.0) * away);
        g_sink = t->tail_length();
    });
    pull.note = rt_note("40 cm, 501 nodes, gripper pulling at 20 mm/s, 1 ms substeps", pull.median_us);
    results.push_back(pull);
    return results;
}

} // namespace sb::bench
