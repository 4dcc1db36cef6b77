#pragma once
// Benchmarks of module 1's network detector (sb::detection) at the rig's
// 1280 x 720: a full-frame detect_full (initialisation) and the tracking
// mode's fixed tile budget for a stereo pair (two detect_along). Sources:
// detector_bench.cpp; links sb::detection and sb::alloc_counter.
//
// The model and settings are the product's (firmware_like/config/detector.yml:
// threads, tracking tiles, the full pass's strips); when the model is missing,
// the tiny test fixture tests/data/detector/thread-unet.yml stands in (its
// figures then say nothing about the real network's speed); every case's
// note names the model and the settings.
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

/// How the product runs the network (firmware_like/config/detector.yml,
/// read by the caller): the bench measures that, not settings of its own.
struct DetectorBenchSettings {
    std::string config_path;  ///< where these came from (named in the notes)
    std::string model_path;   ///< the sidecar yml the config names
    int threads = 2;
    int tracking_tiles = 16;  ///< per image
    int full_pass_rows = 0;   ///< 0: the full pass runs the tile grid
};

/// Cases: detector_full_1280x720, detector_along_stereo_1280x720, with the
/// product's settings. When the model they name does not exist, the tiny test
/// fixture under `source_dir` (by default the tree this binary was built
/// from) stands in, and the notes say so.
std::vector<CaseResult> run_detector_benchmarks(const DetectorBenchSettings& settings,
                                                const std::string& source_dir = SB_SOURCE_DIR);

} // namespace sb::bench
