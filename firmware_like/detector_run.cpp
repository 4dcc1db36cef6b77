#include "detector_run.hpp"

#include "suturebox/detection/network_detector.hpp"
#include "suturebox/detection/threshold_detector.hpp"

namespace sb::app {

LoadResult<DetectorRun> make_detector(const std::string& kind, const DetectorSettings& settings, int width, int height) {
    DetectorRun run;
    if (kind == "network") {
        detect::NetworkDetectorConfig c;
        c.model_path = settings.model_path;
        c.width = width;
        c.height = height;
        c.threads = settings.threads;
        c.tracking_tiles = settings.tracking_tiles;
        c.full_pass_rows = settings.full_pass_rows;
        auto d = detect::NetworkDetector::create(c);
        if (!d) return Unexpected<LoadError>{d.error()};
        run.detector = std::move(*d);
    } else if (kind == "threshold") {
        auto d = detect::ThresholdDetector::create(width, height, settings.threshold);
        if (!d) return load_fail(settings.source_path, "threshold", d.error().reason);
        run.detector = std::make_unique<detect::ThresholdDetector>(std::move(*d));
    } else {
        return load_fail("--detector", "", "unknown detector '" + kind + "' (network or threshold)");
    }
    run.probability = ImageBuffer(width, height, PixelFormat::gray8);
    run.observed = ImageBuffer(width, height, PixelFormat::gray8);
    return run;
}

} // namespace sb::app
