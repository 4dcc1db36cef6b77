// `suturebox reconstruct`: modules 2 and 3 over a recorded sequence, every
// frame on its own (no tracking):
//
//   reconstruct SEQ --out RESULT.yml [--detections recorded|network|threshold]
//               [--config RIG.yml] [--tracer TRACER.yml] [--detector DETECTOR.yml]
//               [--traces DIR]
//
// For each frame: the thread probability maps (the recorded det_left /
// det_right, or a detector run on the frame's rectified images) go through
// the 2D tracer and the 3D reconstruction (sb::recon::StereoThreadTracing),
// and the accepted models are written to RESULT.yml in the shared result
// format (head end first, M samples of the curve plus the NURBS itself).
// Frames without a model are written with ok: 0 and their reason printed.
// --traces DIR also writes each frame's ordered 2D traces, one "u v" pixel
// pair per line (DIR/<index>_L.txt, DIR/<index>_R.txt), for inspection.
// The same sequence and configuration give the same file bit for bit.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cli_args.hpp"
#include "commands.hpp"
#include "detection_config.hpp"
#include "detector_run.hpp"
#include "rig_config.hpp"
#include "tracer_config.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/result_from_curve.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/reconstruction/stereo_tracing.hpp"

namespace sb::app {

namespace {

constexpr const char* kDefaultRig = "firmware_like/config/rig.yml";
constexpr const char* kDefaultTracer = "firmware_like/config/tracer.yml";
constexpr const char* kDefaultDetector = "firmware_like/config/detector.yml";

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox reconstruct SEQ --out RESULT.yml [--detections recorded|network|threshold]\n"
                 "                             [--config RIG.yml] [--tracer TRACER.yml] [--detector DETECTOR.yml]\n"
                 "                             [--traces DIR]\n"
                 "  Reconstructs the thread of every frame on its own (2D tracer + 3D NURBS, no tracking)\n"
                 "  and writes the result format. --detections: recorded (det_left/det_right of SEQ, the\n"
                 "  default when the sequence has them), network (the U-Net, default otherwise) or\n"
                 "  threshold (the HSV baseline). --traces: also write the ordered 2D traces of every frame\n"
                 "  as text (DIR/<index>_L.txt, _R.txt: one \"u v\" per line). Defaults: %s, %s, %s.\n",
                 kDefaultRig, kDefaultTracer, kDefaultDetector);
    return kExitBadInput;
}

} // namespace

int run_reconstruct(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    const auto out_path = take_option(args, "--out", bad);
    const auto detections_opt = take_option(args, "--detections", bad);
    const std::string rig_path = take_option(args, "--config", bad).value_or(kDefaultRig);
    const std::string tracer_path = take_option(args, "--tracer", bad).value_or(kDefaultTracer);
    const std::string detector_path = take_option(args, "--detector", bad).value_or(kDefaultDetector);
    const auto traces_dir = take_option(args, "--traces", bad);
    if (bad || args.size() != 1 || !out_path) return usage();
    if (detections_opt && *detections_opt != "recorded" && *detections_opt != "network" && *detections_opt != "threshold") {
        std::fprintf(stderr, "suturebox reconstruct: --detections must be recorded, network or threshold\n");
        return kExitBadInput;
    }

    // ---- start-up: configuration, sequence, calibration, buffers ----
    auto rig = load_rig_config(rig_path);
    if (!rig) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", rig.error().message().c_str());
        return kExitBadInput;
    }
    auto tracer_params = load_tracer_params(tracer_path);
    if (!tracer_params) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", tracer_params.error().message().c_str());
        return kExitBadInput;
    }
    auto reader = SequenceReader::open(args[0]);
    if (!reader) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", reader.error().message().c_str());
        return kExitBadInput;
    }
    SequenceReader& seq = *reader;
    bool every_frame_recorded = seq.frame_count() > 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i)
        every_frame_recorded = every_frame_recorded && !seq.frame(i).det_left.empty() && !seq.frame(i).det_right.empty();
    const std::string detections = detections_opt.value_or(every_frame_recorded ? "recorded" : "network");
    if (detections == "recorded" && !every_frame_recorded) {
        for (std::size_t i = 0; i < seq.frame_count(); ++i)
            if (seq.frame(i).det_left.empty() || seq.frame(i).det_right.empty()) {
                std::fprintf(stderr, "suturebox reconstruct: %s: frames[%zu] (index %d) has no det_left/det_right; "
                                     "use --detections network or threshold\n",
                             seq.sequence_file().c_str(), i, seq.frame(i).index);
                return kExitBadInput;
            }
    }
    DetectorRun detector;
    if (detections != "recorded") {
        if (seq.image_format() != PixelFormat::rgb8) {
            std::fprintf(stderr, "suturebox reconstruct: %s: the detectors need colour (P6) images\n",
                         seq.sequence_file().c_str());
            return kExitBadInput;
        }
        auto settings = load_detector_settings(detector_path);
        if (!settings) {
            std::fprintf(stderr, "suturebox reconstruct: %s\n", settings.error().message().c_str());
            return kExitBadInput;
        }
        auto made = make_detector(detections, *settings, seq.width(), seq.height());
        if (!made) {
            std::fprintf(stderr, "suturebox reconstruct: %s\n", made.error().message().c_str());
            return kExitBadInput;
        }
        detector = std::move(*made);
    }
    const StereoRectification& rect = seq.calibration().rectification;
    auto stereo = RectifiedStereo::from_projections(rect.P1, rect.P2);
    if (!stereo) {
        std::fprintf(stderr, "suturebox reconstruct: %s: the rectified projections are unusable: %s\n",
                     seq.sequence_file().c_str(), stereo.error().reason);
        return kExitBadInput;
    }
    auto tracing = recon::StereoThreadTracing::create(*stereo, *tracer_params, reconstruction_params(*rig), seq.width(),
                                                      seq.height(), seq.description().T_world_camera);
    if (!tracing) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", tracing.error().reason);
        return kExitBadInput;
    }
    if (traces_dir) {
        std::error_code ec;
        std::filesystem::create_directories(*traces_dir, ec);
        if (ec) {
            std::fprintf(stderr, "suturebox reconstruct: cannot create %s: %s\n", traces_dir->c_str(), ec.message().c_str());
            return kExitBadInput;
        }
    }
    SequenceFrameBuffers buffers = seq.make_buffers();
    auto model = std::make_unique<recon::ThreadModel>();
    ImageBuffer det_right_buffer;
    if (detections != "recorded") det_right_buffer = ImageBuffer(seq.width(), seq.height(), PixelFormat::gray8);

    // ---- the frames ----
    std::printf("reconstruct: %s (%zu frames, detections: %s)\n", seq.sequence_file().c_str(), seq.frame_count(),
                detections.c_str());
    std::printf("%6s  %-4s  %4s  %9s %8s %9s  %7s  %8s  %s\n", "frame", "tier", "ok", "segs-drop", "gaps px",
                "probes k", "matches", "reproj", "note");
    ResultFile result;
    result.units = seq.description().units;
    int accepted = 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i) {
        const SequenceFrame& f = seq.frame(i);
        if (auto r = seq.read_frame(i, buffers); !r) {
            std::fprintf(stderr, "suturebox reconstruct: %s\n", r.error().message().c_str());
            return kExitBadInput;
        }
        ImageView left_p, right_p;
        if (detections == "recorded") {
            left_p = buffers.det_left.view();
            right_p = buffers.det_right.view();
        } else {
            if (auto s = detector.detector->detect_full(buffers.left.view(), detector.view()); !s) {
                std::fprintf(stderr, "suturebox reconstruct: frame %d: left: %s\n", f.index, s.error().reason);
                return kExitFailed;
            }
            // The detector writes into one buffer; keep the left map there
            // and copy the right one out.
            if (auto s = detector.detector->detect_full(buffers.right.view(), {det_right_buffer.view(), detector.observed.view()}); !s) {
                std::fprintf(stderr, "suturebox reconstruct: frame %d: right: %s\n", f.index, s.error().reason);
                return kExitFailed;
            }
            left_p = detector.probability.view();
            right_p = det_right_buffer.view();
        }
        const recon::StereoTracingReport rep = (*tracing)->trace(left_p, right_p, *model);
        if (traces_dir) {
            for (int c = 0; c < 2; ++c) {
                char name[32];
                std::snprintf(name, sizeof name, "%06d_%c.txt", f.index, c == 0 ? 'L' : 'R');
                const std::string path = (std::filesystem::path(*traces_dir) / name).string();
                std::FILE* out = std::fopen(path.c_str(), "w");
                if (!out) {
                    std::fprintf(stderr, "suturebox reconstruct: cannot write %s\n", path.c_str());
                    return kExitBadInput;
                }
                for (const Eigen::Vector2d& q : c == 0 ? (*tracing)->left_trace() : (*tracing)->right_trace())
                    std::fprintf(out, "%.3f %.3f\n", q.x(), q.y());
                std::fclose(out);
            }
        }
        ResultFrame rf;
        rf.index = f.index;
        const bool ok = rep.failed_stage[0] == '\0' && rep.model.accepted;
        char segs[32], gaps[32], reproj[32], matches[32], probes[48];
        std::snprintf(probes, sizeof probes, "%lld/%lld", rep.left.probes / 1000, rep.right.probes / 1000);
        std::snprintf(segs, sizeof segs, "%d-%d/%d-%d", rep.left.segments, rep.left.dropped_segments, rep.right.segments,
                      rep.right.dropped_segments);
        std::snprintf(gaps, sizeof gaps, "%.0f/%.0f", rep.left.gap_px, rep.right.gap_px);
        std::snprintf(matches, sizeof matches, "%d", rep.model.matches);
        std::snprintf(reproj, sizeof reproj, "%.3f", rep.model.mean_reprojection_error_px);
        std::string note;
        if (rep.failed_stage[0] != '\0') note = std::string(rep.failed_stage) + ": " + rep.error.reason;
        else if (!rep.model.accepted) note = std::string("rejected: ") + rep.model.rejection;
        if ((rep.left.caps_hit | rep.right.caps_hit) != 0) note += (note.empty() ? "" : "; ") + std::string("tracer cap hit");
        std::printf("%6d  %-4s  %4s  %9s %8s %9s  %7s  %8s  %s\n", f.index, f.tier > 0 ? std::to_string(f.tier).c_str() : "-",
                    ok ? "yes" : "no", segs, gaps, probes, matches, reproj, note.c_str());
        if (!ok) {
            result.frames.push_back(rf);
            continue;
        }
        auto exported = result_frame_from_curve(*out_path, i, f.index, model->curve, model->arc_length, rig->result_samples);
        if (!exported) {
            std::fprintf(stderr, "suturebox reconstruct: %s\n", exported.error().message().c_str());
            return kExitInternal;
        }
        result.frames.push_back(std::move(*exported));
        ++accepted;
    }
    if (auto s = write_result_file(*out_path, result); !s) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", s.error().message().c_str());
        return kExitBadInput;
    }
    std::printf("reconstruct: %d of %zu frames reconstructed -> %s\n", accepted, seq.frame_count(), out_path->c_str());
    return kExitOk;
}

} // namespace sb::app
