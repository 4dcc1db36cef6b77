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
#include "perception_run.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/result_from_curve.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/reconstruction/stereo_tracing.hpp"

namespace sb::app {

namespace {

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
                 kDefaultRigConfig, kDefaultTracerConfig, kDefaultDetectorConfig);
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
    std::optional<std::string> traces_dir;
    PerceptionOptions options = take_perception_options(args, bad, "suturebox reconstruct", traces_dir);
    if (bad || args.size() != 1 || !out_path) return usage();

    // ---- start-up: configuration, sequence, calibration, buffers ----
    PerceptionRun run;
    options.sequence = args[0];
    if (int rc = open_perception_run(options, run); rc != kExitOk) return rc;
    SequenceReader& seq = *run.seq;
    // Before the work: --out SEQ/sequence.yml used to replace the recording.
    if (auto ok = check_result_output(*out_path, {seq.sequence_file(), (std::filesystem::path(seq.directory()) / seq.description().calibration).string()}); !ok) {
        std::fprintf(stderr, "%s: --out: %s\n", "suturebox reconstruct", ok.error().message().c_str());
        return kExitBadInput;
    }
    const std::string& detections = run.detections;
    auto tracing = recon::StereoThreadTracing::create(*run.stereo, run.tracer, reconstruction_params(run.rig), seq.width(),
                                                      seq.height(), seq.description().T_world_camera);
    if (!tracing) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", tracing.error().reason);
        return kExitBadInput;
    }
    if (traces_dir)
        if (int rc = make_traces_dir(run.who, *traces_dir); rc != kExitOk) return rc;
    auto model = std::make_unique<recon::ThreadModel>();

    // ---- the frames ----
    std::printf("reconstruct: %s (%zu frames, detections: %s)\n", seq.sequence_file().c_str(), seq.frame_count(),
                detections.c_str());
    std::printf("%6s  %-4s  %4s  %9s %8s %9s  %18s  %8s  %s\n", "frame", "tier", "ok", "segs-drop", "gaps px",
                "probes k", "match-out+row+fill", "reproj", "note");
    ResultFile result;
    result.units = seq.description().units;
    int accepted = 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i) {
        const SequenceFrame& f = seq.frame(i);
        ImageView left_p, right_p;
        if (int rc = run.frame_maps(i, left_p, right_p); rc != kExitOk) return rc;
        const recon::StereoTracingReport rep = (*tracing)->trace(left_p, right_p, *model);
        if (traces_dir)
            if (int rc = write_traces(run.who, *traces_dir, f.index, (*tracing)->left_trace(), (*tracing)->right_trace()); rc != kExitOk)
                return rc;
        ResultFrame rf;
        rf.index = f.index;
        const bool ok = rep.failed_stage[0] == '\0' && rep.model.accepted;
        char segs[32], gaps[32], reproj[32], matches[32], probes[48];
        std::snprintf(probes, sizeof probes, "%lld/%lld", rep.left.probes / 1000, rep.right.probes / 1000);
        std::snprintf(segs, sizeof segs, "%d-%d/%d-%d", rep.left.segments, rep.left.dropped_segments, rep.right.segments,
                      rep.right.dropped_segments);
        std::snprintf(gaps, sizeof gaps, "%.0f/%.0f", rep.left.gap_px, rep.right.gap_px);
        std::snprintf(matches, sizeof matches, "%d-%d+%d+%d", rep.model.matches, rep.model.disparity_outliers, rep.model.completed, rep.model.filled);
        std::snprintf(reproj, sizeof reproj, "%.3f", rep.model.mean_reprojection_error_px);
        std::string note;
        if (rep.failed_stage[0] != '\0') note = std::string(rep.failed_stage) + ": " + rep.error.reason;
        else if (!rep.model.accepted) note = std::string("rejected: ") + rep.model.rejection;
        if ((rep.left.caps_hit | rep.right.caps_hit) != 0) note += (note.empty() ? "" : "; ") + std::string("tracer cap hit");
        if (ok && rep.model.right_based) note += (note.empty() ? "" : "; ") + std::string("along the right trace");
        std::printf("%6d  %-4s  %4s  %9s %8s %9s  %18s  %8s  %s\n", f.index, f.tier > 0 ? std::to_string(f.tier).c_str() : "-",
                    ok ? "yes" : "no", segs, gaps, probes, matches, reproj, note.c_str());
        if (!ok) {
            result.frames.push_back(rf);
            continue;
        }
        auto exported = result_frame_from_curve(*out_path, i, f.index, model->curve, model->arc_length, run.rig.result_samples);
        if (!exported) {
            std::fprintf(stderr, "suturebox reconstruct: %s\n", exported.error().message().c_str());
            return kExitInternal;
        }
        result.frames.push_back(std::move(*exported));
        ++accepted;
    }
    if (auto s = write_result_file(*out_path, result); !s) {
        std::fprintf(stderr, "suturebox reconstruct: %s\n", s.error().message().c_str());
        return kExitFailed;
    }
    std::printf("reconstruct: %d of %zu frames reconstructed -> %s\n", accepted, seq.frame_count(), out_path->c_str());
    return kExitOk;
}

} // namespace sb::app
