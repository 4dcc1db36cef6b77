// `suturebox track`: module 4 over a recorded sequence, the 3D thread model
// kept from frame to frame (docs/tracking.md):
//
//   track SEQ --out RESULT.yml [--mode full|mask|trace|none]
//         [--detections recorded|network|threshold] [--config RIG.yml]
//         [--tracer TRACER.yml] [--tracking TRACKING.yml]
//         [--detector DETECTOR.yml] [--traces DIR]
//
// The first frame (and any frame after a lost one) is traced afresh in 3D
// (module 3); every later frame updates the model with 200 correction
// vectors (sb::track::ThreadTracker). `--mode none` traces every frame
// afresh, `mask` and `trace` use one correction term only (the ablation).
// With a detector, a frame that updates a model runs the detector only on
// its tiles along the model's projection (the rig's bounded-time mode); a
// frame that initialises runs it on the full frame. Each frame of
// RESULT.yml records the tracker's state (`tracking`: init, tracked,
// reinit, lost) and, for reinit and lost, why (`tracking_reason`).
// The same sequence and configuration give the same file bit for bit.
#include <array>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cli_args.hpp"
#include "commands.hpp"
#include "perception_run.hpp"
#include "tracking_config.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/result_from_curve.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::app {

namespace {

constexpr const char* kWho = "suturebox track";

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox track SEQ --out RESULT.yml [--mode full|mask|trace|none]\n"
                 "                       [--detections recorded|network|threshold] [--config RIG.yml]\n"
                 "                       [--tracer TRACER.yml] [--tracking TRACKING.yml] [--detector DETECTOR.yml]\n"
                 "                       [--traces DIR]\n"
                 "  Tracks the thread's 3D model through the sequence (module 4: 200 correction vectors per\n"
                 "  frame, a fresh 3D tracing to start and whenever tracking is lost) and writes the result\n"
                 "  format with each frame's tracking state. --mode: the correction terms (default: the\n"
                 "  tracking file's correction.mode; none = every frame on its own). --detections: as in\n"
                 "  reconstruct; a detector runs on tiles along the model while tracking. Defaults: %s,\n"
                 "  %s, %s, %s.\n",
                 kDefaultRigConfig, kDefaultTracerConfig, kDefaultTrackingConfig, kDefaultDetectorConfig);
    return kExitBadInput;
}

} // namespace

int run_track(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    const auto out_path = take_option(args, "--out", bad);
    const auto mode_opt = take_option(args, "--mode", bad);
    const std::string tracking_path = take_option(args, "--tracking", bad).value_or(kDefaultTrackingConfig);
    std::optional<std::string> traces_dir;
    PerceptionOptions options = take_perception_options(args, bad, kWho, traces_dir);
    if (bad || args.size() != 1 || !out_path) return usage();
    if (mode_opt && !track::correction_mode_from(mode_opt->c_str())) {
        std::fprintf(stderr, "%s: --mode must be full, mask, trace or none\n", kWho);
        return kExitBadInput;
    }

    // ---- start-up: configuration, sequence, calibration, buffers ----
    auto tracking_params = load_tracking_params(tracking_path);
    if (!tracking_params) {
        std::fprintf(stderr, "%s: %s\n", kWho, tracking_params.error().message().c_str());
        return kExitBadInput;
    }
    if (mode_opt) tracking_params->mode = *track::correction_mode_from(mode_opt->c_str());
    PerceptionRun run;
    options.sequence = args[0];
    if (int rc = open_perception_run(options, run); rc != kExitOk) return rc;
    SequenceReader& seq = *run.seq;
    // Before the work: --out SEQ/sequence.yml used to replace the recording.
    if (auto ok = check_result_output(*out_path, {seq.sequence_file(), (std::filesystem::path(seq.directory()) / seq.description().calibration).string()}); !ok) {
        std::fprintf(stderr, "%s: --out: %s\n", kWho, ok.error().message().c_str());
        return kExitBadInput;
    }
    auto tracker = track::ThreadTracker::create(*run.stereo, run.tracer, reconstruction_params(run.rig), *tracking_params,
                                                seq.width(), seq.height(), seq.description().T_world_camera);
    if (!tracker) {
        std::fprintf(stderr, "%s: %s: %s\n", kWho, tracking_path.c_str(), tracker.error().reason);
        return kExitBadInput;
    }
    if (traces_dir)
        if (int rc = make_traces_dir(kWho, *traces_dir); rc != kExitOk) return rc;
    auto model = std::make_unique<recon::ThreadModel>();
    const int n = tracking_params->correction_points;
    std::vector<float> predicted_left(static_cast<std::size_t>(2 * n)), predicted_right(static_cast<std::size_t>(2 * n));

    // ---- the frames ----
    std::printf("track: %s (%zu frames, detections: %s, mode: %s)\n", seq.sequence_file().c_str(), seq.frame_count(),
                run.detections.c_str(), track::to_string(tracking_params->mode));
    std::printf("%6s  %-4s  %-7s  %8s  %7s  %7s  %9s  %s\n", "frame", "tier", "state", "mask px", "support", "trace",
                "corr", "note");
    ResultFile result;
    result.units = seq.description().units;
    int with_model = 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i) {
        const SequenceFrame& f = seq.frame(i);
        ImageView left_p, right_p;
        const int predicted = run.detections == "recorded" ? 0 : (*tracker)->predicted(predicted_left, predicted_right);
        const detect::PixelPolyline along_left{predicted_left.data(), predicted};
        const detect::PixelPolyline along_right{predicted_right.data(), predicted};
        if (int rc = predicted > 0 ? run.frame_maps(i, left_p, right_p, &along_left, &along_right)
                                   : run.frame_maps(i, left_p, right_p);
            rc != kExitOk)
            return rc;
        track::TrackingReport rep = (*tracker)->step(left_p, right_p, *model);
        std::string reason = rep.reason_text();
        if (predicted > 0 && (rep.state == track::TrackState::reinit || rep.state == track::TrackState::lost)) {
            // The tiles followed a model that is now lost: the fresh 3D
            // tracing needs the whole frame, as at initialisation.
            if (int rc = run.frame_maps(i, left_p, right_p); rc != kExitOk) return rc;
            (*tracker)->reset();
            rep = (*tracker)->step(left_p, right_p, *model);
            if (rep.state == track::TrackState::init) rep.state = track::TrackState::reinit;
            reason += std::string("; after a full-frame detection: ") + (rep.reason[0] ? rep.reason_text() : "traced afresh");
        }
        if (traces_dir)
            if (int rc = write_traces(kWho, *traces_dir, f.index, (*tracker)->left_trace(), (*tracker)->right_trace()); rc != kExitOk)
                return rc;
        const bool tracked = rep.state == track::TrackState::tracked;
        char dist[32] = "-", support[32] = "-", agreement[32] = "-", correction[32] = "-";
        if (tracked) {
            std::snprintf(dist, sizeof dist, "%.2f", rep.mean_mask_distance_px);
            std::snprintf(support, sizeof support, "%.2f", rep.mask_support);
            std::snprintf(agreement, sizeof agreement, "%.2f", rep.trace_agreement);
            std::snprintf(correction, sizeof correction, "%.3g", rep.mean_correction);
        }
        std::string note = reason;
        if (!rep.traced) note += (note.empty() ? "" : "; ") + std::string("no traces");
        std::printf("%6d  %-4s  %-7s  %8s  %7s  %7s  %9s  %s\n", f.index, f.tier > 0 ? std::to_string(f.tier).c_str() : "-",
                    track::to_string(rep.state), dist, support, agreement, correction, note.c_str());
        ResultFrame rf;
        rf.index = f.index;
        if (rep.has_model()) {
            auto exported = result_frame_from_curve(*out_path, i, f.index, model->curve, model->arc_length, run.rig.result_samples);
            if (!exported) {
                std::fprintf(stderr, "%s: %s\n", kWho, exported.error().message().c_str());
                return kExitInternal;
            }
            rf = std::move(*exported);
            ++with_model;
        }
        rf.tracking = track::to_string(rep.state);
        rf.tracking_reason = reason;
        result.frames.push_back(std::move(rf));
    }
    if (auto s = write_result_file(*out_path, result); !s) {
        std::fprintf(stderr, "%s: %s\n", kWho, s.error().message().c_str());
        return kExitFailed;
    }
    std::printf("track: %d of %zu frames with a model -> %s\n", with_model, seq.frame_count(), out_path->c_str());
    return kExitOk;
}

} // namespace sb::app
