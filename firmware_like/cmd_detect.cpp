// `suturebox detect` and `suturebox eval detection`: module 1 over recorded
// sequences. `run_eval` also dispatches `eval reconstruction` and `eval
// tracking` (cmd_eval_reconstruction.cpp).
//
//   detect SEQ --out DIR [--detector network|threshold] [--config FILE]
//       runs a detector on every image of SEQ (a full-frame pass) and writes
//       a copy of SEQ whose frames carry the probability maps as
//       det_left/det_right (the recording format's recorded detections), so
//       detections can be inspected, replayed and scored by anyone.
//   eval detection SEQ... --json FILE [--config FILE]
//       scores the learned detector and the colour-threshold baseline
//       against the ground-truth masks (probability > 0.5 is thread), per
//       tier and overall, in the layout of the paper's Table I. It also
//       reports the best any HSV box could do on these very images (an
//       oracle tuning: an upper bound of the baseline, not a detector).
//
// Detectors run on the images as stored (like `label`), so the maps share
// the stored images' geometry in raw and rectified sequences alike.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include "cli_args.hpp"
#include "suturebox/io/file_access.hpp"
#include "commands.hpp"
#include "derived_sequence.hpp"
#include "detection_config.hpp"
#include "detector_run.hpp"
#include "tier_scores.hpp"
#include "suturebox/detection/hsv_threshold.hpp"
#include "suturebox/detection/mask_metrics.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

namespace {

namespace fs = std::filesystem;


int detect_usage() {
    std::fprintf(stderr,
                 "usage: suturebox detect SEQ --out DIR [--detector network|threshold] [--config FILE]\n"
                 "  Writes a copy of SEQ with det_left/det_right probability maps (p x 255).\n"
                 "  --detector: default network. --config: default %s.\n",
                 kDefaultDetectorConfig);
    return kExitBadInput;
}

int eval_usage() {
    std::fprintf(stderr,
                 "usage: suturebox eval detection SEQ... --json FILE [--config FILE]\n"
                 "  Recall, precision and IoU (p > 0.5 against gt_mask_*) per tier and overall for the\n"
                 "  network and the colour-threshold baseline. --config: default %s.\n",
                 kDefaultDetectorConfig);
    return kExitBadInput;
}

} // namespace

int run_detect(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        detect_usage();
        return kExitOk;
    }
    bool bad = false;
    const auto out_dir = take_option(args, "--out", bad);
    const std::string kind = take_option(args, "--detector", bad).value_or("network");
    const std::string config_path = take_option(args, "--config", bad).value_or(kDefaultDetectorConfig);
    if (bad || args.size() != 1 || !out_dir) return detect_usage();

    auto settings = load_detector_settings(config_path);
    if (!settings) {
        std::fprintf(stderr, "suturebox detect: %s\n", settings.error().message().c_str());
        return kExitBadInput;
    }
    auto reader = SequenceReader::open(args[0]);
    if (!reader) {
        std::fprintf(stderr, "suturebox detect: %s\n", reader.error().message().c_str());
        return kExitBadInput;
    }
    const SequenceReader& seq = *reader;
    if (seq.image_format() != PixelFormat::rgb8) {
        std::fprintf(stderr, "suturebox detect: %s: the detectors need colour (P6) images\n", seq.sequence_file().c_str());
        return kExitBadInput;
    }
    auto run = make_detector(kind, *settings, seq.width(), seq.height());
    if (!run) {
        std::fprintf(stderr, "suturebox detect: %s\n", run.error().message().c_str());
        return kExitBadInput;
    }
    auto derived = DerivedSequence::create(seq, *out_dir, true);
    if (!derived) {
        std::fprintf(stderr, "suturebox detect: %s\n", derived.error().message().c_str());
        return kExitBadInput;
    }
    ImageBuffer image(seq.width(), seq.height(), PixelFormat::rgb8);
    for (std::size_t i = 0; i < seq.frame_count(); ++i) {
        const SequenceFrame& f = seq.frame(i);
        if (auto r = derived->copy_frame(i); !r) {
            std::fprintf(stderr, "suturebox detect: %s\n", r.error().message().c_str());
            return kExitBadInput;
        }
        for (int c = 0; c < 2; ++c) {
            const std::string& rel = c == 0 ? f.left : f.right;
            if (auto r = read_pnm_into((fs::path(seq.directory()) / rel).string(), image.view()); !r) {
                std::fprintf(stderr, "suturebox detect: frame %d: %s\n", f.index, r.error().message().c_str());
                return kExitBadInput;
            }
            if (auto s = run->detector->detect_full(image.view(), run->view()); !s) {
                std::fprintf(stderr, "suturebox detect: frame %d: %s: %s\n", f.index, rel.c_str(), s.error().reason);
                return kExitFailed;
            }
            if (auto w = derived->set_map(i, c == 0 ? "det_left" : "det_right", c == 0 ? "det_L" : "det_R",
                                          run->probability.view());
                !w) {
                std::fprintf(stderr, "suturebox detect: %s\n", w.error().message().c_str());
                return kExitBadInput;
            }
        }
        std::printf("  frame %6d  detected (%s)\n", f.index, run->detector->name());
    }
    if (auto r = derived->finish(); !r) {
        std::fprintf(stderr, "suturebox detect: %s\n", r.error().message().c_str());
        return kExitBadInput;
    }
    std::printf("detect: %zu frames -> %s\n", seq.frame_count(), out_dir->c_str());
    return kExitOk;
}

namespace {

void json_scores(std::ostream& js, const char* name, const TierScores& s, const std::string& extra) {
    js << "  \"" << name << "\": {";
    bool first = true;
    for (std::size_t k = 0; k < s.counts.size(); ++k) {
        if (s.images[k] == 0 && k != 0) continue;
        js << (first ? "" : ",") << "\n    " << s.json_group(k);
        first = false;
    }
    js << extra << "\n  }";
}

void print_row(const char* name, const TierScores& s) {
    std::printf("%-22s", name);
    for (std::size_t k : {1u, 2u, 3u, 4u, 0u}) {
        if (s.images[k] == 0) std::printf(" | -     -     -   ");
        else std::printf(" | %.2f  %.2f  %.2f ", s.counts[k].recall(), s.counts[k].precision(), s.counts[k].iou());
    }
    std::printf("\n");
}

} // namespace

static int run_eval_detection(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        eval_usage();
        return kExitOk;
    }
    bool bad = false;
    const auto json_path = take_option(args, "--json", bad);
    const std::string config_path = take_option(args, "--config", bad).value_or(kDefaultDetectorConfig);
    if (bad || args.empty() || !json_path) return eval_usage();
    auto settings = load_detector_settings(config_path);
    if (!settings) {
        std::fprintf(stderr, "suturebox eval detection: %s\n", settings.error().message().c_str());
        return kExitBadInput;
    }
    // Open every sequence first: a bad one stops the run before any work.
    std::vector<SequenceReader> seqs;
    for (const std::string& dir : args) {
        auto r = SequenceReader::open(dir);
        if (!r) {
            std::fprintf(stderr, "suturebox eval detection: %s\n", r.error().message().c_str());
            return kExitBadInput;
        }
        seqs.push_back(std::move(*r));
    }
    const int width = seqs.front().width(), height = seqs.front().height();
    for (const SequenceReader& s : seqs)
        if (s.width() != width || s.height() != height || s.image_format() != PixelFormat::rgb8) {
            std::fprintf(stderr, "suturebox eval detection: %s: every sequence must have %dx%d colour images\n",
                         s.sequence_file().c_str(), width, height);
            return kExitBadInput;
        }
    auto network = make_detector("network", *settings, width, height);
    if (!network) {
        std::fprintf(stderr, "suturebox eval detection: %s\n", network.error().message().c_str());
        return kExitBadInput;
    }
    auto threshold = make_detector("threshold", *settings, width, height);
    if (!threshold) {
        std::fprintf(stderr, "suturebox eval detection: %s\n", threshold.error().message().c_str());
        return kExitBadInput;
    }
    std::array<detect::HsvThresholdTuner, 5> oracle;
    TierScores net_scores, thr_scores;
    ImageBuffer image(width, height, PixelFormat::rgb8);
    ImageBuffer truth(width, height, PixelFormat::gray8);
    int images = 0;
    for (const SequenceReader& seq : seqs) {
        for (std::size_t i = 0; i < seq.frame_count(); ++i) {
            const SequenceFrame& f = seq.frame(i);
            for (int c = 0; c < 2; ++c) {
                const std::string& rel = c == 0 ? f.left : f.right;
                const std::string& gt = c == 0 ? f.gt_mask_left : f.gt_mask_right;
                if (gt.empty()) continue;
                const std::string where = seq.directory() + " frame " + std::to_string(f.index);
                if (auto r = read_pnm_into((fs::path(seq.directory()) / rel).string(), image.view()); !r) {
                    std::fprintf(stderr, "suturebox eval detection: %s: %s\n", where.c_str(), r.error().message().c_str());
                    return kExitBadInput;
                }
                if (auto r = read_pnm_into((fs::path(seq.directory()) / gt).string(), truth.view()); !r) {
                    std::fprintf(stderr, "suturebox eval detection: %s: %s\n", where.c_str(), r.error().message().c_str());
                    return kExitBadInput;
                }
                for (auto [run, scores] : {std::pair{&*network, &net_scores}, std::pair{&*threshold, &thr_scores}}) {
                    if (auto s = run->detector->detect_full(image.view(), run->view()); !s) {
                        std::fprintf(stderr, "suturebox eval detection: %s: %s\n", where.c_str(), s.error().reason);
                        return kExitFailed;
                    }
                    // compare_masks reads > 127 (p > 0.5) as thread in both maps.
                    auto m = detect::compare_masks(run->probability.view(), truth.view());
                    if (!m) {
                        std::fprintf(stderr, "suturebox eval detection: %s: %s\n", where.c_str(), m.error().reason);
                        return kExitFailed;
                    }
                    scores->add(f.tier, *m);
                }
                (void)oracle[0].add(image.view(), truth.view());
                if (f.tier >= 1 && f.tier <= 4) (void)oracle[static_cast<std::size_t>(f.tier)].add(image.view(), truth.view());
                ++images;
            }
        }
    }
    if (images == 0) {
        std::fprintf(stderr, "suturebox eval detection: no frame has ground-truth masks (gt_mask_left/right)\n");
        return kExitBadInput;
    }
    TierScores oracle_scores;
    detect::HsvRange oracle_box;
    for (std::size_t k = 0; k < oracle.size(); ++k) {
        auto b = oracle[k].best();
        if (!b) continue;
        oracle_scores.counts[k] = b->counts;
        oracle_scores.images[k] = net_scores.images[k];
        if (k == 0) oracle_box = b->range;
    }

    std::printf("detection on %d images of %zu sequences (p > 0.5 against gt masks)\n", images, seqs.size());
    std::printf("%-22s | Tier 1           | Tier 2           | Tier 3           | Tier 4           | Overall\n", "");
    std::printf("%-22s | R     P     IoU  | R     P     IoU  | R     P     IoU  | R     P     IoU  | R     P     IoU\n", "");
    print_row("U-Net (network)", net_scores);
    print_row("HSV threshold", thr_scores);
    print_row("HSV oracle (bound)", oracle_scores);
    std::printf("best threshold box on these images: h %d..%d s %d..%d v %d..%d\n", oracle_box.h_min, oracle_box.h_max,
                oracle_box.s_min, oracle_box.s_max, oracle_box.v_min, oracle_box.v_max);

    std::ostringstream js;
    js << "{\n  \"images\": " << images << ",\n  \"threshold_probability\": 0.5,\n  \"model\": \"" << settings->model_path
       << "\",\n";
    json_scores(js, "network", net_scores, "");
    js << ",\n";
    char box[160];
    std::snprintf(box, sizeof box, ",\n    \"box\": {\"h_min\": %d, \"h_max\": %d, \"s_min\": %d, \"s_max\": %d, \"v_min\": %d, \"v_max\": %d}",
                  settings->threshold.h_min, settings->threshold.h_max, settings->threshold.s_min, settings->threshold.s_max,
                  settings->threshold.v_min, settings->threshold.v_max);
    json_scores(js, "threshold", thr_scores, box);
    js << ",\n";
    std::snprintf(box, sizeof box, ",\n    \"box\": {\"h_min\": %d, \"h_max\": %d, \"s_min\": %d, \"s_max\": %d, \"v_min\": %d, \"v_max\": %d}",
                  oracle_box.h_min, oracle_box.h_max, oracle_box.s_min, oracle_box.s_max, oracle_box.v_min, oracle_box.v_max);
    json_scores(js, "threshold_oracle", oracle_scores, box);
    js << "\n}\n";
    if (auto w = write_output_file(*json_path, js.str(), "{"); !w) {
        std::fprintf(stderr, "suturebox eval detection: %s\n", w.error().message().c_str());
        return kExitFailed;
    }
    return kExitOk;
}

int run_eval(const Args& args) {
    if (!args.empty() && args[0] == "detection") return run_eval_detection(Args(args.begin() + 1, args.end()));
    if (!args.empty() && args[0] == "reconstruction") return run_eval_reconstruction(Args(args.begin() + 1, args.end()));
    if (!args.empty() && args[0] == "tracking") return run_eval_tracking(Args(args.begin() + 1, args.end()));
    std::fprintf(stderr, "usage: suturebox eval detection SEQ... --json FILE [--config FILE]\n"
                         "       suturebox eval reconstruction SEQ --result RESULT.yml [SEQ --result RESULT.yml ...] "
                         "--json FILE [--overlays DIR]\n"
                         "       suturebox eval tracking SEQ --result RESULT.yml [SEQ --result RESULT.yml ...] "
                         "--json FILE [--overlays DIR]\n"
                         "  suturebox eval detection|reconstruction|tracking --help: their options\n");
    return args.size() == 1 && args[0] == "--help" ? kExitOk : kExitBadInput;
}

} // namespace sb::app
