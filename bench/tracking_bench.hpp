#pragma once
// Benchmarks of module 4, 3D thread tracking (issue 6), at the rig's
// 1280 x 720, with the default TrackingParams (the header's defaults mirror
// firmware_like/config/tracking.yml). Sources: tracking_bench.cpp; links
// sb::tracking, sb::sim_scenario and sb::alloc_counter.
//
//  - tracking_update_200pts: FixedParameterFit::update, the least-squares
//    update of the 32 control points from 200 corrected points (the
//    operator prepared once).
//  - tracking_update_pair_1280x720: ThreadTracker::update() on an observed
//    stereo pair: the 200 correction vectors of both terms, the five
//    least-squares updates, the re-spread to arc length and the loss checks
//    (the tracer and the distance transforms ran in observe(), untimed).
//  - tracking_step_pair_1280x720: ThreadTracker::step(), observe() and
//    update() together: the whole tracking of a pair after detection.
// The pairs are frames 1-9 of the simulated `tracking-oneloop` scenario
// (seed 1; the thread crosses itself), both cameras' gt masks as the
// probability maps, visited forwards and back so that every step follows
// an adjacent frame. A step that loses the model fails its case (runs = 0).
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

std::vector<CaseResult> run_tracking_benchmarks();

} // namespace sb::bench
