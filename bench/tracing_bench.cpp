// See tracing_bench.hpp. The tracer, the 3D tracing, the probability maps
// and the model are made outside the timed lambdas; each lambda runs one
// ThreadTracer::trace(), or one StereoThreadTracing::trace() on a pair.
//
//  - tracer_worst_case_1280x720: kWorstMaps seeded maps, each a tangle of
//    40-120 short random anti-aliased strokes crossing each other over the
//    middle of the image, blobs just above the component area, single-pixel
//    speckle and sub-threshold noise everywhere; the densest has as many
//    mask pixels as the default max_mask_pixels allows with 10% margin. The
//    sparser maps drive the segment cap, the denser the probe budget. The
//    runs cycle through the maps, so the max is over all of them.
//  - tracer_sim_frame_1280x720: frames 0-3 of the simulated rig's `tiers`
//    scenario, seed 1 (one per tier), cycled; the renderer's exact
//    ground-truth left mask (0/255) is the probability map.
//  - stereo_tracing_pair_1280x720: frame 3 of the same (tier 4, the facing-up
//    phantom, the thread crossing itself in the left image: the hardest
//    tier); both cameras' gt masks, the sim rig's rectified pair (zero
//    disparity, no distortion) as `suturebox sim generate` writes it, the
//    camera's pose in the world for the head end.
#include "tracing_bench.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "suturebox/core/image.hpp"
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/reconstruction/stereo_tracing.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

namespace sb::bench {

namespace {

constexpr int kW = 1280, kH = 720;
constexpr int kWorstMaps = 6;
/// Strokes of each worst-case map: the sparser ones drive the segment cap,
/// the denser ones the probe budget.
constexpr int kWorstStrokes[kWorstMaps] = {40, 60, 80, 100, 110, 120};
constexpr int kSimFrames = 4;  ///< tiers frames 0-3: tiers 1, 2, 3, 4
constexpr std::size_t kPairFrame = 3; ///< the stereo case's pair: tier 4, the hardest tier

/// splitmix64: a fixed, platform-independent stream (std's distributions
/// are not), so a seed names the same maps everywhere.
struct Rng {
    std::uint64_t s;
    std::uint64_t next() noexcept {
        std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * static_cast<double>(next() >> 11) * 0x1.0p-53; }
    int below(int n) noexcept { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }
};

/// Max-blends an anti-aliased segment (a-b, full width `width`, peak value
/// `peak`) into a gray8 image: coverage falls off linearly over the pixel
/// at the stroke's edge.
void draw_segment(ImageView img, Eigen::Vector2d a, Eigen::Vector2d b, double width, double peak) {
    const double r = 0.5 * width + 0.5;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)));
    const int x1 = std::min(img.width - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)));
    const int y1 = std::min(img.height - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r)));
    const Eigen::Vector2d ab = b - a;
    const double len2 = std::max(ab.squaredNorm(), 1e-12);
    for (int y = y0; y <= y1; ++y) {
        std::uint8_t* row = img.row(y);
        for (int x = x0; x <= x1; ++x) {
            const Eigen::Vector2d p(x, y);
            const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
            const double d = (p - (a + t * ab)).norm();
            const double cover = std::clamp(0.5 * width + 0.5 - d, 0.0, 1.0);
            const auto v = static_cast<std::uint8_t>(std::lround(peak * cover));
            row[x] = std::max(row[x], v);
        }
    }
}

/// A smooth polyline of `length` px from `p` with heading `theta`, turning
/// at a constant `curvature` (1/px), drawn in pieces of 3 px.
void draw_stroke(ImageView img, Eigen::Vector2d p, double theta, double curvature, double length, double width,
                 double peak) {
    constexpr double kPiece = 3.0;
    for (double s = 0.0; s < length; s += kPiece) {
        const Eigen::Vector2d q = p + kPiece * Eigen::Vector2d(std::cos(theta), std::sin(theta));
        draw_segment(img, p, q, width, peak);
        p = q;
        theta += curvature * kPiece;
    }
}

/// The pathological map of `seed` (see the file comment).
void fill_worst_case(ImageView img, std::uint64_t seed, int strokes) {
    Rng rng{seed};
    for (int y = 0; y < img.height; ++y) {
        std::uint8_t* row = img.row(y);
        for (int x = 0; x < img.width; ++x) row[x] = static_cast<std::uint8_t>(rng.below(60)); // below the 77 threshold
    }
    // The tangle: a few hundred short strokes crossing each other in the
    // middle 1000 x 560 px.
    for (int k = 0; k < strokes; ++k) {
        const Eigen::Vector2d p(rng.uniform(140.0, 1140.0), rng.uniform(80.0, 640.0));
        draw_stroke(img, p, rng.uniform(0.0, 2.0 * M_PI), rng.uniform(-0.03, 0.03), rng.uniform(20.0, 90.0),
                    rng.uniform(1.0, 2.0), rng.uniform(140.0, 255.0));
    }
    // Blobs just above the component area (kept, but nothing to trace
    // along), then single-pixel speckle (removed as small components).
    for (int k = 0; k < 150; ++k) {
        const int bx = rng.below(img.width - 4), by = rng.below(img.height - 4);
        const auto v = static_cast<std::uint8_t>(100 + rng.below(156));
        for (int y = by; y < by + 3; ++y)
            for (int x = bx; x < bx + 4; ++x) img.row(y)[x] = std::max(img.row(y)[x], v);
    }
    for (int k = 0; k < 4000; ++k) {
        const int x = rng.below(img.width), y = rng.below(img.height);
        img.row(y)[x] = std::max(img.row(y)[x], static_cast<std::uint8_t>(80 + rng.below(176)));
    }
}

int mask_pixels(ImageView img, int threshold) {
    int n = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) n += img.row(y)[x] >= threshold;
    return n;
}

CaseResult failed_case(const char* name, const std::string& why) {
    std::fprintf(stderr, "suturebox bench: %s FAILED: %s\n", name, why.c_str());
    CaseResult r;
    r.name = name;
    r.note = "FAILED: " + why;
    return r; // runs = 0: the report counts it as a failure
}

/// Times taken inside the measured call, for the mean the harness does not
/// report. Sized before timing, so recording does not allocate.
class InnerTimes {
public:
    InnerTimes(int warmup, int runs) : warmup_(warmup), us_(static_cast<std::size_t>(warmup + runs), 0.0) {}
    template <class Fn>
    void time(Fn&& fn) {
        const auto t0 = std::chrono::steady_clock::now();
        fn();
        const auto t1 = std::chrono::steady_clock::now();
        if (n_ < us_.size()) us_[n_++] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    }
    double mean_us() const {
        double sum = 0.0;
        std::size_t k = 0;
        for (std::size_t i = static_cast<std::size_t>(warmup_); i < n_; ++i, ++k) sum += us_[i];
        return k > 0 ? sum / static_cast<double>(k) : 0.0;
    }

private:
    int warmup_;
    std::vector<double> us_;
    std::size_t n_ = 0;
};

std::string fmt(const char* f, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, v);
    return buf;
}

std::string caps_string(std::uint32_t caps) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%" PRIx32, caps);
    std::string s = buf;
    const char* names[] = {"segments", "steps", "probes", "trace_points"};
    std::string which;
    for (int b = 0; b < 4; ++b) {
        if (!(caps & (1u << b))) continue;
        if (!which.empty()) which += '+';
        which += names[b];
    }
    return which.empty() ? s + " (none)" : s + " (" + which + ")";
}

std::string stats_string(const trace::TraceStats& s) {
    return "mask " + std::to_string(s.mask_pixels) + " px (" + std::to_string(s.removed_small_pixels) + " removed), " +
           std::to_string(s.components) + " components, " + std::to_string(s.segments) + " segments, " +
           std::to_string(s.merges) + " merges, " + std::to_string(s.steps) + " steps, " + std::to_string(s.probes) +
           " probes, caps_hit " + caps_string(s.caps_hit) + ", trace " + fmt("%.0f", s.length_px) + " px";
}

/// Length in pixels of `centre_line` (left rectified camera frame) projected
/// into the left image of `cam`.
double projected_length(const sim::StereoCameraRig& cam, const std::vector<Eigen::Vector3d>& centre_line) {
    double len = 0.0;
    for (std::size_t i = 1; i < centre_line.size(); ++i) {
        const auto px = [&](const Eigen::Vector3d& p) {
            return Eigen::Vector2d(cam.fx * p.x() / p.z() + cam.cx, cam.fy * p.y() / p.z() + cam.cy);
        };
        len += (px(centre_line[i]) - px(centre_line[i - 1])).norm();
    }
    return len;
}

double polyline_length(const std::vector<Eigen::Vector3d>& pts) {
    double len = 0.0;
    for (std::size_t i = 1; i < pts.size(); ++i) len += (pts[i] - pts[i - 1]).norm();
    return len;
}

CaseResult run_worst_case(trace::ThreadTracer& tracer) {
    const char* name = "tracer_worst_case_1280x720";
    std::vector<ImageBuffer> maps;
    int max_mask = 0;
    for (int m = 0; m < kWorstMaps; ++m) {
        maps.emplace_back(kW, kH, PixelFormat::gray8);
        fill_worst_case(maps.back().view(), 1000 + static_cast<std::uint64_t>(m), kWorstStrokes[m]);
        max_mask = std::max(max_mask, mask_pixels(maps.back().view(), tracer.params().probability_threshold));
    }
    trace::TraceStats stats[kWorstMaps];
    for (int m = 0; m < kWorstMaps; ++m) {
        auto r = tracer.trace(maps[static_cast<std::size_t>(m)].view());
        if (!r) return failed_case(name, "map " + std::to_string(m) + ": trace failed: " + r.error().reason);
        stats[m] = r->stats;
    }

    constexpr int kWarmup = kWorstMaps, kRuns = 10 * kWorstMaps;
    double sum_us[kWorstMaps] = {}, max_us[kWorstMaps] = {};
    int call = 0, failures = 0;
    CaseResult res = time_case(name, "", kWarmup, kRuns, [&] {
        const int m = call % kWorstMaps;
        const auto t0 = std::chrono::steady_clock::now();
        auto r = tracer.trace(maps[static_cast<std::size_t>(m)].view());
        const auto t1 = std::chrono::steady_clock::now();
        if (r) stats[m] = r->stats;
        else ++failures;
        if (call++ >= kWarmup) {
            const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
            sum_us[m] += us;
            max_us[m] = std::max(max_us[m], us);
        }
    });
    if (failures > 0) return failed_case(name, std::to_string(failures) + " timed traces failed");

    std::uint32_t caps = 0;
    long long probes_min = stats[0].probes, probes_max = 0;
    int seg_min = stats[0].segments, seg_max = 0, steps_max = 0;
    for (const auto& s : stats) {
        caps |= s.caps_hit;
        probes_min = std::min(probes_min, s.probes);
        probes_max = std::max(probes_max, s.probes);
        seg_min = std::min(seg_min, s.segments);
        seg_max = std::max(seg_max, s.segments);
        steps_max = std::max(steps_max, s.steps);
    }
    double total = 0.0;
    for (double v : sum_us) total += v;
    const auto& p = tracer.params();
    res.note = std::to_string(kWorstMaps) + " seeded maps (120-500 random anti-aliased strokes of 20-90 px, 150 blobs, 4000 "
               "speckles, sub-threshold noise; up to " + std::to_string(max_mask) + " mask px of max_mask_pixels " +
               std::to_string(p.max_mask_pixels) + "), cycled; default TracerParams; mean " +
               fmt("%.1f", total / kRuns) + " us; over the maps: probes " + std::to_string(probes_min) + ".." +
               std::to_string(probes_max) + " of max_step_probes " + std::to_string(p.max_step_probes) + ", segments " +
               std::to_string(seg_min) + ".." + std::to_string(seg_max) + " of max_segments " +
               std::to_string(p.max_segments) + ", steps up to " + std::to_string(steps_max) + ", caps_hit (OR) " +
               caps_string(caps);
    for (int m = 0; m < kWorstMaps; ++m)
        res.note += "; map " + std::to_string(m) + " (" + std::to_string(kWorstStrokes[m]) + " strokes): mean " +
                    fmt("%.1f", sum_us[m] / (kRuns / kWorstMaps)) + " us max " + fmt("%.1f", max_us[m]) + " us, " +
                    stats_string(stats[m]);
    return res;
}

} // namespace

std::vector<CaseResult> run_tracing_benchmarks() {
    std::vector<CaseResult> results;
    const trace::TracerParams tracer_params{};
    const recon::ReconstructionParams recon_params{};

    auto tracer = trace::ThreadTracer::create(tracer_params, kW, kH);
    if (!tracer) {
        const std::string why = std::string("ThreadTracer::create: ") + tracer.error().reason;
        results.push_back(failed_case("tracer_worst_case_1280x720", why));
        results.push_back(failed_case("tracer_sim_frame_1280x720", why));
    } else {
        results.push_back(run_worst_case(**tracer));
    }

    // The simulated frames: tiers, seed 1, frames 0-3 (one per tier).
    sim::ScenarioOptions options;
    options.seed = 1;
    options.frames = kSimFrames;
    auto gen = sim::ScenarioGenerator::create(sim::ScenarioKind::tiers, options);
    const sim::StereoCameraRig cam = gen ? (*gen)->camera() : sim::default_camera_rig();
    std::vector<ImageBuffer> masks_l, masks_r;
    std::vector<sim::ScenarioFrame> metas(kSimFrames);
    std::string sim_error;
    if (!gen) {
        sim_error = std::string("ScenarioGenerator::create: ") + gen.error().reason;
    } else if (cam.width != kW || cam.height != kH) {
        sim_error = "the sim rig's images are not 1280x720";
    } else {
        for (int f = 0; f < kSimFrames && sim_error.empty(); ++f) {
            masks_l.emplace_back(kW, kH, PixelFormat::gray8);
            masks_r.emplace_back(kW, kH, PixelFormat::gray8);
            sim::RenderTargets targets;
            targets.mask_left = masks_l.back().view();
            targets.mask_right = masks_r.back().view();
            if (auto st = (*gen)->next(targets, metas[static_cast<std::size_t>(f)]); !st)
                sim_error = "tiers frame " + std::to_string(f) + ": " + st.error().reason;
        }
    }
    const auto frame_name = [&](int f) {
        const auto& m = metas[static_cast<std::size_t>(f)];
        return "frame " + std::to_string(f) + " (tier " + std::to_string(m.tier) + ", " + std::to_string(m.crossings_left) +
               " crossing(s) left)";
    };

    if (tracer) {
        const char* name = "tracer_sim_frame_1280x720";
        trace::TraceStats stats[kSimFrames];
        std::string error = sim_error;
        for (int f = 0; f < kSimFrames && error.empty(); ++f) {
            auto r = (*tracer)->trace(masks_l[static_cast<std::size_t>(f)].view());
            if (!r) error = "trace of the left gt mask of " + frame_name(f) + " failed: " + r.error().reason;
            else stats[f] = r->stats;
        }
        if (!error.empty()) {
            results.push_back(failed_case(name, error));
        } else {
            constexpr int kWarmup = kSimFrames, kRuns = 15 * kSimFrames;
            double sum_us[kSimFrames] = {}, max_us[kSimFrames] = {};
            int call = 0, failures = 0;
            CaseResult res = time_case(name, "", kWarmup, kRuns, [&] {
                const int f = call % kSimFrames;
                const auto t0 = std::chrono::steady_clock::now();
                auto r = (*tracer)->trace(masks_l[static_cast<std::size_t>(f)].view());
                const auto t1 = std::chrono::steady_clock::now();
                if (r) stats[f] = r->stats;
                else ++failures;
                if (call++ >= kWarmup) {
                    const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
                    sum_us[f] += us;
                    max_us[f] = std::max(max_us[f], us);
                }
            });
            if (failures > 0) {
                results.push_back(failed_case(name, std::to_string(failures) + " timed traces failed"));
            } else {
                double total = 0.0;
                for (double v : sum_us) total += v;
                res.note = "tiers seed 1, one frame per tier, the left gt mask (0/255) as probability, cycled; default "
                           "TracerParams; mean " + fmt("%.1f", total / kRuns) + " us";
                for (int f = 0; f < kSimFrames; ++f)
                    res.note += "; " + frame_name(f) + ": mean " + fmt("%.1f", sum_us[f] / (kRuns / kSimFrames)) +
                                " us max " + fmt("%.1f", max_us[f]) + " us, " + stats_string(stats[f]) +
                                " (projected gt centre line " +
                                fmt("%.0f", projected_length(cam, metas[static_cast<std::size_t>(f)].centre_line_camera)) +
                                " px)";
                results.push_back(res);
            }
        }
    }

    // The whole 3D tracing of the pair.
    const char* name = "stereo_tracing_pair_1280x720";
    if (!sim_error.empty()) {
        results.push_back(failed_case(name, sim_error));
        return results;
    }
    auto stereo = sim::rectified_stereo(cam);
    if (!stereo) {
        results.push_back(failed_case(name, std::string("the sim rig's projections: ") + stereo.error().reason));
        return results;
    }
    auto tracing = recon::StereoThreadTracing::create(*stereo, tracer_params, recon_params, kW, kH,
                                                      Eigen::Matrix4d(cam.T_world_left.matrix()));
    if (!tracing) {
        results.push_back(failed_case(name, std::string("StereoThreadTracing::create: ") + tracing.error().reason));
        return results;
    }
    auto model = std::make_unique<recon::ThreadModel>();
    const auto usable = [](const recon::StereoTracingReport& r) { return r.failed_stage[0] == '\0' && r.model.accepted; };
    const auto why = [](const recon::StereoTracingReport& r) {
        return r.failed_stage[0] != '\0'
                   ? std::string("stage ") + r.failed_stage + " failed: " + (r.error.reason ? r.error.reason : "?")
                   : std::string("model rejected: ") + r.model.rejection + " (" + std::to_string(r.model.matches) +
                         " matches, fraction " + fmt("%.2f", r.model.match_fraction) + ", reprojection mean " +
                         fmt("%.2f", r.model.mean_reprojection_error_px) + " px); left: " + stats_string(r.left) +
                         "; right: " + stats_string(r.right);
    };
    ImageView pair_l = masks_l[kPairFrame].view(), pair_r = masks_r[kPairFrame].view();
    const sim::ScenarioFrame& meta = metas[kPairFrame];
    recon::StereoTracingReport report = (*tracing)->trace(pair_l, pair_r, *model);
    if (!usable(report)) {
        results.push_back(failed_case(name, why(report)));
        return results;
    }
    constexpr int kWarmup = 3, kRuns = 30;
    InnerTimes inner(kWarmup, kRuns);
    int failures = 0;
    CaseResult res = time_case(name, "", kWarmup, kRuns, [&] {
        inner.time([&] {
            report = (*tracing)->trace(pair_l, pair_r, *model);
            if (!usable(report)) ++failures;
        });
    });
    if (failures > 0) {
        results.push_back(failed_case(name, std::to_string(failures) + " timed pairs failed: " + why(report)));
        return results;
    }
    const auto& m = report.model;
    res.note = "tiers seed 1 " + frame_name(kPairFrame) + ", the gt masks of both cameras, the sim rig's rectified pair; default TracerParams and ReconstructionParams; "
               "both traces + 2D NURBS, matching, triangulation, 3D NURBS, checks; mean " +
               fmt("%.1f", inner.mean_us()) + " us; model accepted, " + std::to_string(m.matches) + " matches (" +
               fmt("%.2f", m.match_fraction) + "), reprojection mean " + fmt("%.2f", m.mean_reprojection_error_px) +
               " px max " + fmt("%.2f", m.max_reprojection_error_px) + " px, length " +
               fmt("%.1f", nurbs::arc_length(model->curve)) + " mm (gt " +
               fmt("%.1f", polyline_length(meta.centre_line_camera)) + " mm); left: " + stats_string(report.left) +
               "; right: " + stats_string(report.right);
    results.push_back(res);
    return results;
}

} // namespace sb::bench
