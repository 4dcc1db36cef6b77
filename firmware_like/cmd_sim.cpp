// `suturebox sim ...`: the simulated rig's offline tools.
//
//   sim generate --scenario NAME --seed N --out DIR [--frames N] [--fps F] [--no-uv]
//       records a scenario (hal/sim scenarios.hpp) as a sequence in the
//       interchange format: rectified left/right images, ground-truth masks
//       (gt_mask_*), centre line (gt_curve), tail length (gt_tail_length),
//       tier, and the UV-light images (uv_left, uv_right). Prints one line
//       per frame and a digest of every file written, so two runs can be
//       compared at a glance.
//   sim hardness [--seed N] [--per-tier K]
//       the hardness check of the simulated scenes: the paper's HSV
//       colour-threshold baseline against the exact masks, per tier, with
//       the default thresholds and with the best thresholds for each tier
//       (an oracle tuning). Exit 1 when a facing-up tier (3, 4) lets the
//       tuned baseline reach an IoU above 0.3.
#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli_args.hpp"
#include "commands.hpp"
#include "sim_calibration.hpp"
#include "suturebox/detection/hsv_threshold.hpp"
#include "suturebox/detection/mask_metrics.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/sim/random.hpp"
#include "suturebox/sim/scenarios.hpp"

namespace sb::app {

namespace {

namespace fs = std::filesystem;

/// A file's bytes folded into the FNV-1a digest `h`.
bool digest_file(const fs::path& p, std::uint64_t& h) {
    std::ifstream in(p, std::ios::binary);
    if (!in) return false;
    char buf[1 << 16];
    while (in) {
        in.read(buf, sizeof buf);
        h = sim::fnv1a(h, buf, static_cast<std::size_t>(in.gcount()));
    }
    return true;
}

/// Digest of a sequence folder: every file, in name order, name and bytes.
std::uint64_t digest_sequence(const std::string& dir) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
        // The recording's files; not the output-folder manifest, which only
        // says what suturebox wrote (and would change every digest).
        if (e.is_regular_file() && e.path().filename() != kOutputManifestName) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    std::uint64_t h = sim::kFnvOffset;
    for (const auto& f : files) {
        const std::string name = f.filename().string();
        h = sim::fnv1a(h, name.data(), name.size());
        digest_file(f, h);
    }
    return h;
}

struct FrameImagesBuffers {
    ImageBuffer left, right, uv_left, uv_right, mask_left, mask_right;
    FrameImagesBuffers(int w, int h, bool uv)
        : left(w, h, PixelFormat::rgb8), right(w, h, PixelFormat::rgb8),
          uv_left(uv ? ImageBuffer(w, h, PixelFormat::rgb8) : ImageBuffer()),
          uv_right(uv ? ImageBuffer(w, h, PixelFormat::rgb8) : ImageBuffer()),
          mask_left(w, h, PixelFormat::gray8), mask_right(w, h, PixelFormat::gray8) {}
    sim::RenderTargets targets() {
        return sim::RenderTargets{left.view(),    right.view(),     uv_left.view(),
                                  uv_right.view(), mask_left.view(), mask_right.view()};
    }
};

int generate_usage(std::FILE* to = stderr) {
    std::fprintf(to,
                 "usage: suturebox sim generate --scenario tiers|tracking-noloop|tracking-oneloop|tailshorten\n"
                 "                              --seed N --out DIR [--frames N] [--fps F] [--no-uv]\n"
                 "  F in [0.1, 60] frames per second. An existing DIR is replaced only if suturebox wrote\n"
                 "  everything in it; anything else is refused, never deleted.\n");
    return kExitBadInput;
}

int run_generate(Args args) {
    if (take_flag(args, "--help")) {
        generate_usage(stdout);
        return kExitOk;
    }
    bool bad = false;
    const auto scenario = take_option(args, "--scenario", bad);
    const auto seed_text = take_option(args, "--seed", bad);
    const auto out = take_option(args, "--out", bad);
    const auto frames_text = take_option(args, "--frames", bad);
    const auto fps_text = take_option(args, "--fps", bad);
    const bool no_uv = take_flag(args, "--no-uv");
    if (bad || !args.empty() || !scenario || !seed_text || !out) return generate_usage();
    const auto kind = sim::parse_scenario_kind(*scenario);
    if (!kind) {
        std::fprintf(stderr, "suturebox sim generate: unknown scenario '%s'\n", scenario->c_str());
        return generate_usage();
    }
    const auto seed = parse_integer(*seed_text);
    if (!seed || *seed < 0) {
        std::fprintf(stderr, "suturebox sim generate: --seed must be a non-negative integer\n");
        return kExitBadInput;
    }
    sim::ScenarioOptions options;
    options.seed = static_cast<std::uint64_t>(*seed);
    if (frames_text) {
        const auto n = parse_integer(*frames_text);
        if (!n || *n < 1 || *n > 100000) {
            std::fprintf(stderr, "suturebox sim generate: --frames must be an integer in [1, 100000]\n");
            return kExitBadInput;
        }
        options.frames = static_cast<int>(*n);
    }
    if (fps_text) {
        char* end = nullptr;
        options.fps = std::strtod(fps_text->c_str(), &end);
        // From 0.1: 1e-300 made frame times overflow their int64 nanoseconds.
        if (end == fps_text->c_str() || *end != '\0' || !(options.fps >= 0.1 && options.fps <= 60.0)) {
            std::fprintf(stderr, "suturebox sim generate: --fps must be a number in [0.1, 60]\n");
            return kExitBadInput;
        }
    }
    auto gen = sim::ScenarioGenerator::create(*kind, options);
    if (!gen) {
        std::fprintf(stderr, "suturebox sim generate: %s\n", gen.error().reason);
        return kExitBadInput;
    }
    const sim::StereoCameraRig& cam = (*gen)->camera();
    // The writer builds the recording beside --out and renames it into place
    // at the end; an existing --out is replaced only if suturebox wrote all
    // of it (a stale run of ours), never deleted otherwise.
    auto writer = SequenceWriter::create(*out, sim_calibration(cam), /*rectified=*/true, LengthUnit::mm,
                                         Eigen::Matrix4d(cam.T_world_left.matrix()));
    if (!writer) {
        std::fprintf(stderr, "suturebox sim generate: %s\n", writer.error().message().c_str());
        return kExitBadInput;
    }
    FrameImagesBuffers img(cam.width, cam.height, !no_uv);
    std::printf("scenario %s seed %" PRIu64 ": %d frames -> %s\n", sim::to_string(*kind), options.seed,
                (*gen)->frame_count(), out->c_str());
    for (int i = 0; i < (*gen)->frame_count(); ++i) {
        sim::ScenarioFrame f;
        if (auto s = (*gen)->next(img.targets(), f); !s) {
            std::fprintf(stderr, "suturebox sim generate: frame %d: %s\n", i, s.error().reason);
            return kExitFailed;
        }
        SequenceFrame meta;
        meta.index = f.index;
        meta.t_ns = f.t_ns;
        meta.tier = f.tier;
        if (f.wound_engaged) meta.gt_tail_length = f.tail_length;
        meta.gt_curve.resize(static_cast<Eigen::Index>(f.centre_line_camera.size()), 3);
        for (std::size_t k = 0; k < f.centre_line_camera.size(); ++k)
            meta.gt_curve.row(static_cast<Eigen::Index>(k)) = f.centre_line_camera[k].transpose();
        SequenceWriter::FrameImages fi;
        fi.left = img.left.view();
        fi.right = img.right.view();
        fi.gt_mask_left = img.mask_left.view();
        fi.gt_mask_right = img.mask_right.view();
        fi.uv_left = img.uv_left.view();
        fi.uv_right = img.uv_right.view();
        if (auto w = writer->append(meta, fi); !w) {
            std::fprintf(stderr, "suturebox sim generate: %s\n", w.error().message().c_str());
            return kExitFailed;
        }
        std::printf("  frame %3d  t=%8.3f s  tier %d  %s  crossings %d  tail %6.1f mm  (scene draws: %d)\n", f.index,
                    static_cast<double>(f.t_ns) * 1e-9, f.tier, sim::to_string(f.side), f.crossings_left,
                    f.tail_length, f.scene_attempts);
    }
    if (auto w = writer->finish(); !w) {
        std::fprintf(stderr, "suturebox sim generate: %s\n", w.error().message().c_str());
        return kExitFailed;
    }
    std::printf("digest %016" PRIx64 "\n", digest_sequence(*out));
    return kExitOk;
}

int hardness_usage() {
    std::fprintf(stderr, "usage: suturebox sim hardness [--seed N] [--per-tier K]\n");
    return kExitBadInput;
}

int run_hardness(Args args) {
    bool bad = false;
    const auto seed_text = take_option(args, "--seed", bad);
    const auto per_tier_text = take_option(args, "--per-tier", bad);
    if (bad || !args.empty()) return hardness_usage();
    sim::ScenarioOptions options;
    if (seed_text) {
        const auto s = parse_integer(*seed_text);
        if (!s || *s < 0) return hardness_usage();
        options.seed = static_cast<std::uint64_t>(*s);
    }
    int per_tier = 5;
    if (per_tier_text) {
        const auto k = parse_integer(*per_tier_text);
        if (!k || *k < 1 || *k > 100) return hardness_usage();
        per_tier = static_cast<int>(*k);
    }
    options.frames = 4 * per_tier;
    auto gen = sim::ScenarioGenerator::create(sim::ScenarioKind::tiers, options);
    if (!gen) {
        std::fprintf(stderr, "suturebox sim hardness: %s\n", gen.error().reason);
        return kExitBadInput;
    }
    const sim::StereoCameraRig& cam = (*gen)->camera();
    FrameImagesBuffers img(cam.width, cam.height, false);
    ImageBuffer predicted(cam.width, cam.height, PixelFormat::gray8);
    auto fixed = detect::HsvThresholdDetector::create(cam.width, cam.height, detect::HsvRange{});
    if (!fixed) return kExitInternal;
    std::vector<detect::HsvThresholdTuner> tuners(4);
    detect::MaskCounts fixed_counts[4];
    for (int i = 0; i < (*gen)->frame_count(); ++i) {
        sim::ScenarioFrame f;
        if (auto s = (*gen)->next(img.targets(), f); !s) {
            std::fprintf(stderr, "suturebox sim hardness: frame %d: %s\n", i, s.error().reason);
            return kExitFailed;
        }
        const int t = f.tier - 1;
        for (auto [rgb, mask] : {std::pair{&img.left, &img.mask_left}, std::pair{&img.right, &img.mask_right}}) {
            if (!tuners[t].add(rgb->view(), mask->view()) || !fixed->detect(rgb->view(), predicted.view()))
                return kExitInternal;
            auto c = detect::compare_masks(predicted.view(), mask->view());
            if (!c) return kExitInternal;
            fixed_counts[t] += *c;
        }
    }
    std::printf("HSV colour-threshold baseline on simulated tiers (seed %" PRIu64 ", %d scenes per tier, both images)\n",
                options.seed, per_tier);
    std::printf("tier  side       default HSV: IoU  prec  recall | best HSV for the tier: IoU  prec  recall  (H %s)\n",
                "lo-hi, S max, V min");
    bool hard_enough = true;
    for (int t = 0; t < 4; ++t) {
        auto best = tuners[t].best();
        if (!best) {
            std::fprintf(stderr, "suturebox sim hardness: tier %d: %s\n", t + 1, best.error().reason);
            return kExitFailed;
        }
        const auto& fc = fixed_counts[t];
        const auto& bc = best->counts;
        const auto& r = best->range;
        std::printf("%4d  %-9s  %15.3f %5.3f %6.3f | %26.3f %5.3f %6.3f  (H %d-%d, S<=%d, V>=%d)\n", t + 1,
                    t >= 2 ? "facing_up" : "reversed", fc.iou(), fc.precision(), fc.recall(), bc.iou(), bc.precision(),
                    bc.recall(), r.h_min, r.h_max, r.s_max, r.v_min);
        if (t >= 2 && bc.iou() > 0.3) hard_enough = false;
    }
    std::printf("facing-up tiers %s the hardness check (best-tuned HSV IoU <= 0.3)\n", hard_enough ? "pass" : "FAIL");
    return hard_enough ? kExitOk : kExitFailed;
}

} // namespace

int run_sim(const Args& in) {
    Args args = in;
    if (args.empty() || args[0] == "--help") {
        std::printf("usage: suturebox sim generate --scenario NAME --seed N --out DIR [--frames N] [--fps F] [--no-uv]\n"
                    "       suturebox sim hardness [--seed N] [--per-tier K]\n"
                    "scenarios: tiers, tracking-noloop, tracking-oneloop, tailshorten\n");
        return args.empty() ? kExitBadInput : kExitOk;
    }
    const std::string sub = args[0];
    args.erase(args.begin());
    if (sub == "generate") return run_generate(args);
    if (sub == "hardness") return run_hardness(args);
    std::fprintf(stderr, "suturebox sim: unknown subcommand '%s' (generate, hardness)\n", sub.c_str());
    return kExitBadInput;
}

} // namespace sb::app
