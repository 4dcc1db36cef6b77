#pragma once
// Benchmarks of sb::sim::ThreadPhysics: one simulated second of a 40 cm
// thread at 0.8 mm spacing (501 nodes), draped from a raised gripper into
// the wound with the tail on the pad, at rest and while the gripper pulls
// it through the wound. Sources: sim_physics_bench.cpp; links
// sb::sim_physics and sb::alloc_counter (through bench_harness.hpp).
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases: sim_thread_40cm_rest_1s, sim_thread_40cm_pull_1s. The note
/// carries the real-time factor (simulated s / wall s at the median run)
/// and, from one untimed run of the same case, the worst length error over
/// its frames (requirement: within 1 %), the Gauss-Seidel fallbacks of the
/// stretch solve, the pair-list rebuilds and how far the tail shortened,
/// e.g. "rt_factor=23.1 length_err=0.07% fallbacks=3 rebuilds=141 tail_shortened=20.01mm".
std::vector<CaseResult> run_sim_physics_benchmarks();

} // namespace sb::bench
