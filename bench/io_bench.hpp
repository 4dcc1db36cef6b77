#pragma once
// Benchmarks of the per-frame I/O the replay camera does in the cycle, at the
// ZED Mini's 1280x720: reading one recorded stereo frame (images, detections,
// ground-truth masks) into preallocated buffers, and rectifying one raw RGB
// image. Sources: bench/io_bench.cpp; links sb::io.
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases "sequence_read_frame_1280x720" and "rectify_1280x720_rgb". Writes a
/// two-frame sequence under `scratch_dir` first (removed afterwards).
std::vector<CaseResult> run_io_benchmarks(const std::string& scratch_dir);

} // namespace sb::bench
