#pragma once
// Geometry benchmarks: rectified-stereo triangulation and projection of a
// frame's worth of thread points (the paper's tracker uses 200 correction
// vectors per frame). Sources: bench/geometry_bench.cpp; links sb::geometry
// (and the harness's sb::alloc_counter).
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases "triangulate_200_correspondences" and "project_200_points".
std::vector<CaseResult> run_geometry_benchmarks();

} // namespace sb::bench
