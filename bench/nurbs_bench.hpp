#pragma once
// Benchmarks of sb::nurbs at the paper's sizes (32 control points, 500
// fitted points, 200 evaluated / projected points). Sources: nurbs_bench.cpp;
// links sb::nurbs and sb::alloc_counter (through bench_harness.hpp).
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases: nurbs_fit_3d_32cp_500pts, nurbs_eval_200pts,
/// nurbs_closest_point_200pts, nurbs_arclength_table_build,
/// nurbs_sample_arclength_200pts, nurbs_fit_2d_32cp_500pts.
std::vector<CaseResult> run_nurbs_benchmarks();

} // namespace sb::bench
