#include "perception_run.hpp"
#include "suturebox/io/file_access.hpp"

#include <cstdio>
#include <filesystem>

#include "commands.hpp"
#include "detection_config.hpp"
#include "tracer_config.hpp"

namespace sb::app {

PerceptionOptions take_perception_options(Args& args, bool& bad, const char* who, std::optional<std::string>& traces_dir) {
    PerceptionOptions o;
    o.who = who;
    o.detections = take_option(args, "--detections", bad);
    o.rig_path = take_option(args, "--config", bad).value_or(kDefaultRigConfig);
    o.tracer_path = take_option(args, "--tracer", bad).value_or(kDefaultTracerConfig);
    o.detector_path = take_option(args, "--detector", bad).value_or(kDefaultDetectorConfig);
    traces_dir = take_option(args, "--traces", bad);
    return o;
}

int open_perception_run(const PerceptionOptions& o, PerceptionRun& run) {
    const char* who = o.who;
    run.who = who;
    if (o.detections && *o.detections != "recorded" && *o.detections != "network" && *o.detections != "threshold") {
        std::fprintf(stderr, "%s: --detections must be recorded, network or threshold\n", who);
        return kExitBadInput;
    }
    auto rig = load_rig_config(o.rig_path);
    if (!rig) {
        std::fprintf(stderr, "%s: %s\n", who, rig.error().message().c_str());
        return kExitBadInput;
    }
    run.rig = *rig;
    auto tracer = load_tracer_params(o.tracer_path);
    if (!tracer) {
        std::fprintf(stderr, "%s: %s\n", who, tracer.error().message().c_str());
        return kExitBadInput;
    }
    run.tracer = *tracer;
    auto reader = SequenceReader::open(o.sequence);
    if (!reader) {
        std::fprintf(stderr, "%s: %s\n", who, reader.error().message().c_str());
        return kExitBadInput;
    }
    run.seq.emplace(std::move(*reader));
    SequenceReader& seq = *run.seq;
    bool every_frame_recorded = seq.frame_count() > 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i)
        every_frame_recorded = every_frame_recorded && !seq.frame(i).det_left.empty() && !seq.frame(i).det_right.empty();
    run.detections = o.detections.value_or(every_frame_recorded ? "recorded" : "network");
    if (run.detections == "recorded" && !every_frame_recorded) {
        for (std::size_t i = 0; i < seq.frame_count(); ++i)
            if (seq.frame(i).det_left.empty() || seq.frame(i).det_right.empty()) {
                std::fprintf(stderr, "%s: %s: frames[%zu] (index %d) has no det_left/det_right; "
                                     "use --detections network or threshold\n",
                             who, seq.sequence_file().c_str(), i, seq.frame(i).index);
                return kExitBadInput;
            }
    }
    if (run.detections != "recorded") {
        if (seq.image_format() != PixelFormat::rgb8) {
            std::fprintf(stderr, "%s: %s: the detectors need colour (P6) images\n", who, seq.sequence_file().c_str());
            return kExitBadInput;
        }
        auto settings = load_detector_settings(o.detector_path);
        if (!settings) {
            std::fprintf(stderr, "%s: %s\n", who, settings.error().message().c_str());
            return kExitBadInput;
        }
        auto made = make_detector(run.detections, *settings, seq.width(), seq.height());
        if (!made) {
            std::fprintf(stderr, "%s: %s\n", who, made.error().message().c_str());
            return kExitBadInput;
        }
        run.detector = std::move(*made);
        run.det_right = ImageBuffer(seq.width(), seq.height(), PixelFormat::gray8);
    }
    const StereoRectification& rect = seq.calibration().rectification;
    auto stereo = RectifiedStereo::from_projections(rect.P1, rect.P2);
    if (!stereo) {
        std::fprintf(stderr, "%s: %s: the rectified projections are unusable: %s\n", who, seq.sequence_file().c_str(),
                     stereo.error().reason);
        return kExitBadInput;
    }
    run.stereo = *stereo;
    run.buffers = seq.make_buffers();
    return kExitOk;
}

int PerceptionRun::frame_maps(std::size_t i, ImageView& left, ImageView& right, const detect::PixelPolyline* predicted_left,
                              const detect::PixelPolyline* predicted_right) {
    const SequenceFrame& f = seq->frame(i);
    if (auto r = seq->read_frame(i, buffers); !r) {
        std::fprintf(stderr, "%s: %s\n", who, r.error().message().c_str());
        return kExitBadInput;
    }
    if (detections == "recorded") {
        left = buffers.det_left.view();
        right = buffers.det_right.view();
        return kExitOk;
    }
    const bool along = predicted_left != nullptr && predicted_right != nullptr;
    const detect::DetectionView right_out{det_right.view(), detector.observed.view()};
    for (int c = 0; c < 2; ++c) {
        const ImageView& rgb = c == 0 ? buffers.left.view() : buffers.right.view();
        const detect::DetectionView out = c == 0 ? detector.view() : right_out;
        const Status s = along ? detector.detector->detect_along(rgb, c == 0 ? *predicted_left : *predicted_right, out)
                               : detector.detector->detect_full(rgb, out);
        if (!s) {
            std::fprintf(stderr, "%s: frame %d: %s: %s\n", who, f.index, c == 0 ? "left" : "right", s.error().reason);
            return kExitFailed;
        }
    }
    left = detector.probability.view();
    right = det_right.view();
    return kExitOk;
}

int make_traces_dir(const char* who, const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) {
        std::fprintf(stderr, "%s: cannot create %s: %s\n", who, dir.c_str(), ec.message().c_str());
        return kExitBadInput;
    }
    return kExitOk;
}

int write_traces(const char* who, const std::string& dir, int index, std::span<const Eigen::Vector2d> left,
                 std::span<const Eigen::Vector2d> right) {
    for (int c = 0; c < 2; ++c) {
        char name[32];
        std::snprintf(name, sizeof name, "%06d_%c.txt", index, c == 0 ? 'L' : 'R');
        const std::string path = (std::filesystem::path(dir) / name).string();
        std::string text;
        char line[64];
        for (const Eigen::Vector2d& q : c == 0 ? left : right) {
            std::snprintf(line, sizeof line, "%.3f %.3f\n", q.x(), q.y());
            text += line;
        }
        // A trace is plain numbers: any regular file of its name is replaced
        // (never a folder, a FIFO or a device), and a write error is an error.
        if (auto w = write_output_file(path, text, ""); !w) {
            std::fprintf(stderr, "%s: %s\n", who, w.error().message().c_str());
            return kExitFailed;
        }
    }
    return kExitOk;
}

} // namespace sb::app
