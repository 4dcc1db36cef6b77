#pragma once
// Benchmarks of module 1's network detector (sb::detection) at the rig's
// 1280 x 720: a full-frame detect_full (initialisation) and the tracking
// mode's fixed tile budget for a stereo pair (two detect_along). Sources:
// detector_bench.cpp; links sb::detection and sb::alloc_counter.
//
// The model is <source>/models/thread-unet.yml when it exists, else the tiny
// test fixture tests/data/detector/thread-unet.yml (its figures then say
// nothing about the real network's speed); every case's note names it.
//
// OpenCV 4.6's dnn forward allocates a fixed number of times per call (see
// network_detector.hpp). Each case measures that count with
// NetworkDetector::forward_allocation_probe() and reports it apart, in
// CaseResult::opencv_dnn_allocations; `allocations` keeps what the detector
// itself allocated beyond it (zero, or the case fails the allocation check).
#include <string>
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// Cases: detector_full_1280x720, detector_along_stereo_1280x720.
/// `source_dir`: the source tree (where models/ and tests/data/ live); by
/// default the one this binary was built from.
std::vector<CaseResult> run_detector_benchmarks(const std::string& source_dir = SB_SOURCE_DIR);

} // namespace sb::bench
