#pragma once
// One detector of module 1 with the buffers it writes into, built at
// start-up from config/detector.yml: the commands that run a detector over
// a sequence (detect, eval detection, reconstruct) share it.
#include <memory>
#include <string>

#include "detection_config.hpp"
#include "suturebox/core/image.hpp"
#include "suturebox/core/load_error.hpp"
#include "suturebox/detection/detector.hpp"

namespace sb::app {

struct DetectorRun {
    std::unique_ptr<detect::ThreadDetector> detector;
    ImageBuffer probability;
    ImageBuffer observed;
    detect::DetectionView view() { return {probability.view(), observed.view()}; }
};

/// `kind`: network (the U-Net) or threshold (the HSV baseline).
LoadResult<DetectorRun> make_detector(const std::string& kind, const DetectorSettings& settings, int width, int height);

} // namespace sb::app
