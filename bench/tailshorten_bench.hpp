#pragma once
// Benchmarks of module 5, the tail-shortening task (issue 22). Sources:
// tailshorten_bench.cpp; links sb::tailshorten and sb::alloc_counter.
//
//  - tailshorten_localize_wound: sample_model (160 samples into the world
//    frame) and localize_wound on a taut model (a 32-control-point NURBS
//    of a needle side 80 mm high and a 60 mm tail).
//  - tailshorten_fsm_step_lift: one TailShorteningMachine::step in the
//    lift state on a new model (the machine copied back into lift before
//    each run, untimed): the model's checks, the localisation, the target.
// Both must be allocation-free (the step runs in the perception group).
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

std::vector<CaseResult> run_tailshorten_benchmarks();

} // namespace sb::bench
