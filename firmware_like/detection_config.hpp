#pragma once
// Configuration of module 1's tools, loaded and checked at start-up: the LUV
// label extraction (config/uv-labels.yml) and the detectors
// (config/detector.yml). A bad value stops the command with a message that
// names the file, the key and the problem.
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/detection/hsv_threshold.hpp"
#include "suturebox/detection/uv_labeler.hpp"

namespace sb::app {

LoadResult<detect::UvLabelConfig> load_uv_label_config(const std::string& path);

struct DetectorSettings {
    std::string source_path;
    std::string model_path;     ///< the network's sidecar yml, resolved against the config file's folder
    int threads = 2;            ///< OpenCV's worker threads for the network
    int tracking_tiles = 32;    ///< tiles per image in tracking mode
    int full_pass_rows = 0;     ///< rows of the full pass's strips (0: the model's tile grid)
    detect::HsvRange threshold; ///< the colour-threshold baseline's box
};

LoadResult<DetectorSettings> load_detector_settings(const std::string& path);

} // namespace sb::app
