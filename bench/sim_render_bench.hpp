#pragma once
// Benchmarks of the simulated stereo renderer (sb::sim_render) at the rig's
// 1280 x 720: the visible pair, the UV pair, and preparing a scene. Sources:
// sim_render_bench.cpp; links sb::sim_render and sb::alloc_counter.
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases: sim_render_visible_pair_1280x720, sim_render_uv_pair_1280x720,
/// sim_render_prepare_scene.
std::vector<CaseResult> run_sim_render_benchmarks();

} // namespace sb::bench
