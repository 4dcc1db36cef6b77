#pragma once
// Benchmarks of modules 2 and 3 after detection (issue 5) at the rig's
// 1280 x 720: the 2D thread tracer (sb::trace::ThreadTracer) on a
// pathological probability map and on a simulated frame, and the whole 3D
// tracing of a stereo pair (sb::recon::StereoThreadTracing: both traces,
// 2D NURBS, matching, triangulation, 3D NURBS, rejection checks), with the
// default TracerParams and ReconstructionParams (the headers' defaults
// mirror firmware_like/config/tracer.yml). Sources: tracing_bench.cpp;
// links sb::tracing, sb::reconstruction, sb::sim_scenario and
// sb::alloc_counter.
//
// The harness reports median/max; each case's note adds the mean (timed
// inside the call, so a little below the harness's per-run figure) and the
// tracer's stats. A trace that fails, or a stereo pair whose model is not
// accepted, fails its case (runs = 0): a bench that times an early error
// would report a figure for work that was never done.
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases: tracer_worst_case_1280x720, tracer_sim_frame_1280x720,
/// stereo_tracing_pair_1280x720.
std::vector<CaseResult> run_tracing_benchmarks();

} // namespace sb::bench
