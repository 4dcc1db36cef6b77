// `suturebox label SEQ --out DIR [--config FILE] [--json FILE] [--no-uv]`:
// LUV labels (the paper's "Labels from UltraViolet"). Every frame's UV-light
// images (uv_left, uv_right) become training labels (label_left,
// label_right) by the rule in the label config (detection/uv_labeler.hpp).
// The output is a copy of SEQ with the labels added; SEQ is not modified.
// Where the sequence has ground-truth masks (the simulator's), the labels'
// IoU, precision and recall against them are reported per tier and overall,
// since a label tool whose labels nobody measured cannot be trusted.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "cli_args.hpp"
#include "suturebox/io/file_access.hpp"
#include "commands.hpp"
#include "derived_sequence.hpp"
#include "detection_config.hpp"
#include "tier_scores.hpp"
#include "suturebox/detection/mask_metrics.hpp"
#include "suturebox/detection/uv_labeler.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

namespace {

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox label SEQ --out DIR [--config FILE] [--json FILE] [--no-uv]\n"
                 "  Makes training labels from the UV images of SEQ (uv_left/uv_right) and writes a copy of\n"
                 "  SEQ with label_left/label_right to DIR. --config: default firmware_like/config/uv-labels.yml.\n"
                 "  --json: label quality against gt_mask_* (when present). --no-uv: leave the UV images out.\n");
    return kExitBadInput;
}

void print_counts(std::FILE* out, const char* name, const detect::MaskCounts& c, int images) {
    std::fprintf(out, "  %-8s images %5d  IoU %.3f  precision %.3f  recall %.3f\n", name, images, c.iou(), c.precision(),
                 c.recall());
}

} // namespace

int run_label(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    const auto out_dir = take_option(args, "--out", bad);
    const std::string config_path = take_option(args, "--config", bad).value_or("firmware_like/config/uv-labels.yml");
    const auto json_path = take_option(args, "--json", bad);
    const bool keep_uv = !take_flag(args, "--no-uv");
    if (bad || args.size() != 1 || !out_dir) return usage();

    auto config = load_uv_label_config(config_path);
    if (!config) {
        std::fprintf(stderr, "suturebox label: %s\n", config.error().message().c_str());
        return kExitBadInput;
    }
    auto reader = SequenceReader::open(args[0]);
    if (!reader) {
        std::fprintf(stderr, "suturebox label: %s\n", reader.error().message().c_str());
        return kExitBadInput;
    }
    const SequenceReader& seq = *reader;
    auto labeler = detect::UvLabeler::create(seq.width(), seq.height(), *config);
    if (!labeler) {
        std::fprintf(stderr, "suturebox label: %s\n", labeler.error().reason);
        return kExitBadInput;
    }
    auto derived = DerivedSequence::create(seq, *out_dir, keep_uv);
    if (!derived) {
        std::fprintf(stderr, "suturebox label: %s\n", derived.error().message().c_str());
        return kExitBadInput;
    }

    namespace fs = std::filesystem;
    ImageBuffer label(seq.width(), seq.height(), PixelFormat::gray8);
    TierScores quality;
    int labelled = 0;
    for (std::size_t i = 0; i < seq.frame_count(); ++i) {
        const SequenceFrame& f = seq.frame(i);
        if (auto r = derived->copy_frame(i); !r) {
            std::fprintf(stderr, "suturebox label: %s\n", r.error().message().c_str());
            return kExitBadInput;
        }
        const std::array<std::array<const std::string*, 2>, 2> cams = {{{&f.uv_left, &f.gt_mask_left}, {&f.uv_right, &f.gt_mask_right}}};
        for (int c = 0; c < 2; ++c) {
            const std::string& uv_rel = *cams[static_cast<std::size_t>(c)][0];
            const std::string& gt_rel = *cams[static_cast<std::size_t>(c)][1];
            if (uv_rel.empty()) continue;
            // The stored UV image, unrectified: labels live in the stored
            // images' geometry, like every other map of the sequence.
            auto uv = read_pnm((fs::path(seq.directory()) / uv_rel).string());
            if (!uv) {
                std::fprintf(stderr, "suturebox label: frame %d: %s\n", f.index, uv.error().message().c_str());
                return kExitBadInput;
            }
            auto view = uv->view();
            if (auto s = labeler->label(view, label.view()); !s) {
                std::fprintf(stderr, "suturebox label: frame %d: %s: %s\n", f.index, uv_rel.c_str(), s.error().reason);
                return kExitBadInput;
            }
            if (auto w = derived->set_map(i, c == 0 ? "label_left" : "label_right", c == 0 ? "label_L" : "label_R",
                                          label.view());
                !w) {
                std::fprintf(stderr, "suturebox label: %s\n", w.error().message().c_str());
                return kExitBadInput;
            }
            ++labelled;
            if (gt_rel.empty()) continue;
            auto gt = read_pnm((fs::path(seq.directory()) / gt_rel).string(), PnmAccept::gray_only);
            if (!gt) {
                std::fprintf(stderr, "suturebox label: frame %d: %s\n", f.index, gt.error().message().c_str());
                return kExitBadInput;
            }
            auto m = detect::compare_masks(label.view(), gt->view());
            if (!m) {
                std::fprintf(stderr, "suturebox label: frame %d: %s\n", f.index, m.error().reason);
                return kExitBadInput;
            }
            quality.add(f.tier, *m);
        }
    }
    if (auto r = derived->finish(); !r) {
        std::fprintf(stderr, "suturebox label: %s\n", r.error().message().c_str());
        return kExitBadInput;
    }
    if (labelled == 0) {
        std::fprintf(stderr, "suturebox label: %s has no uv_left/uv_right images to label\n", seq.sequence_file().c_str());
        return kExitBadInput;
    }
    std::printf("labelled %d images of %zu frames -> %s\n", labelled, seq.frame_count(), out_dir->c_str());
    if (quality.images[0] > 0) {
        std::printf("label quality against gt masks:\n");
        for (std::size_t k = 0; k < quality.counts.size(); ++k)
            if (quality.images[k] > 0)
                print_counts(stdout, TierScores::kGroups[k], quality.counts[k], quality.images[k]);
    }
    if (json_path) {
        std::ostringstream js;
        js << "{\n  \"images_labelled\": " << labelled << ",\n  \"images_with_gt\": " << quality.images[0];
        for (std::size_t k = 0; k < quality.counts.size(); ++k)
            if (quality.images[k] > 0) js << ",\n  " << quality.json_group(k);
        js << "\n}\n";
        if (auto w = write_output_file(*json_path, js.str(), "{"); !w) {
            std::fprintf(stderr, "suturebox label: %s\n", w.error().message().c_str());
            return kExitFailed;
        }
    }
    return kExitOk;
}

} // namespace sb::app
