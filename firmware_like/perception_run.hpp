#pragma once
// What `suturebox reconstruct` and `suturebox track` share: the sequence,
// the rig and tracer configuration and the source of the probability maps
// (recorded det_left/det_right, or a detector of module 1), opened and
// checked at start-up, and the per-frame step that turns a recorded frame
// into two probability maps.
#include <cstddef>
#include <optional>
#include <span>
#include <string>

#include "cli_args.hpp"
#include "detector_run.hpp"
#include "rig_config.hpp"
#include "suturebox/detection/detector.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

namespace sb::app {

struct PerceptionOptions {
    const char* who = "";            ///< prefix of every message, e.g. "suturebox track"
    std::string sequence;
    std::string rig_path;
    std::string tracer_path;
    std::string detector_path;
    std::optional<std::string> detections; ///< recorded|network|threshold; default: recorded when every frame has them, else network
};

/// Takes the options reconstruct and track share from `args`: --detections,
/// --config, --tracer, --detector and --traces DIR (into `traces_dir`);
/// `bad` is set on an option without its value. The sequence is left empty.
PerceptionOptions take_perception_options(Args& args, bool& bad, const char* who, std::optional<std::string>& traces_dir);

struct PerceptionRun {
    const char* who = "";
    RigConfig rig;
    trace::TracerParams tracer;
    std::optional<SequenceReader> seq;
    std::string detections;
    DetectorRun detector;
    std::optional<RectifiedStereo> stereo;
    SequenceFrameBuffers buffers;
    ImageBuffer det_right; ///< the detector's right map (it writes into one buffer)

    /// Reads frame `i` and produces its probability maps in `left`, `right`
    /// (views of this run's buffers). With a detector: the full frame, or
    /// only along the predicted polylines when both are given (tracking).
    /// Returns kExitOk, or the exit code after printing the reason.
    int frame_maps(std::size_t i, ImageView& left, ImageView& right, const detect::PixelPolyline* predicted_left = nullptr,
                   const detect::PixelPolyline* predicted_right = nullptr);
};

/// --traces DIR of reconstruct and track: creates DIR, and writes one
/// frame's ordered 2D traces as DIR/<index>_L.txt and _R.txt, one "u v"
/// pixel pair per line. Return kExitOk, or the exit code after printing why.
int make_traces_dir(const char* who, const std::string& dir);
int write_traces(const char* who, const std::string& dir, int index, std::span<const Eigen::Vector2d> left,
                 std::span<const Eigen::Vector2d> right);

/// Opens everything; returns kExitOk, or the exit code after printing why.
int open_perception_run(const PerceptionOptions& options, PerceptionRun& run);

} // namespace sb::app
