// See tracking_bench.hpp.
#include "tracking_bench.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "suturebox/core/image.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/tracking/fixed_parameter_fit.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::bench {

namespace {

constexpr int kW = 1280, kH = 720;
constexpr int kFrames = 10; ///< frame 0 initialises, 1-9 are tracked

CaseResult failed_case(const char* name, const std::string& why) {
    std::fprintf(stderr, "suturebox bench: %s FAILED: %s\n", name, why.c_str());
    CaseResult r;
    r.name = name;
    r.note = "FAILED: " + why;
    return r;
}

} // namespace

std::vector<CaseResult> run_tracking_benchmarks() {
    std::vector<CaseResult> results;
    const track::TrackingParams params{};

    // The least-squares update alone.
    {
        const char* name = "tracking_update_200pts";
        auto fit = track::FixedParameterFit::create(params.control_points, params.correction_points, params.smoothing);
        if (!fit) {
            results.push_back(failed_case(name, fit.error().reason));
        } else {
            std::vector<Eigen::Vector3d> targets(static_cast<std::size_t>(params.correction_points));
            for (int i = 0; i < params.correction_points; ++i) {
                const double t = (*fit)->parameter(i);
                targets[static_cast<std::size_t>(i)] = {-60.0 + 120.0 * t, 40.0 * std::sin(5.0 * t), 270.0 + 20.0 * t};
            }
            recon::ThreadCurve3d curve;
            int failures = 0;
            CaseResult r = time_case(name, "", 20, 500, [&] { failures += (*fit)->update(targets, curve) ? 0 : 1; });
            if (failures > 0) {
                results.push_back(failed_case(name, "update failed"));
            } else {
                r.note = "32 control points from 200 points at fixed parameters: one 32 x 200 product per coordinate";
                results.push_back(r);
            }
        }
    }

    // The tracker on simulated pairs.
    const char* update_name = "tracking_update_pair_1280x720";
    const char* step_name = "tracking_step_pair_1280x720";
    const auto fail_both = [&](const std::string& why) {
        results.push_back(failed_case(update_name, why));
        results.push_back(failed_case(step_name, why));
        return results;
    };
    sim::ScenarioOptions options;
    options.seed = 1;
    options.frames = kFrames;
    auto gen = sim::ScenarioGenerator::create(sim::ScenarioKind::tracking_oneloop, options);
    if (!gen) return fail_both(std::string("ScenarioGenerator::create: ") + gen.error().reason);
    const sim::StereoCameraRig cam = (*gen)->camera();
    if (cam.width != kW || cam.height != kH) return fail_both("the sim rig's images are not 1280x720");
    std::vector<ImageBuffer> masks_l, masks_r;
    for (int f = 0; f < kFrames; ++f) {
        masks_l.emplace_back(kW, kH, PixelFormat::gray8);
        masks_r.emplace_back(kW, kH, PixelFormat::gray8);
        sim::RenderTargets targets;
        targets.mask_left = masks_l.back().view();
        targets.mask_right = masks_r.back().view();
        sim::ScenarioFrame meta;
        if (auto st = (*gen)->next(targets, meta); !st) return fail_both("frame " + std::to_string(f) + ": " + st.error().reason);
    }
    auto stereo = sim::rectified_stereo(cam);
    if (!stereo) return fail_both(std::string("the sim rig's projections: ") + stereo.error().reason);
    auto tracker = track::ThreadTracker::create(*stereo, trace::TracerParams{}, recon::ReconstructionParams{}, params, kW, kH,
                                                Eigen::Matrix4d(cam.T_world_left.matrix()));
    if (!tracker) return fail_both(std::string("ThreadTracker::create: ") + tracker.error().reason);
    auto model = std::make_unique<recon::ThreadModel>();

    // Frames 1..9..1: always an adjacent frame, as in a run.
    int call = 0;
    const auto next_frame = [&] {
        constexpr int kPeriod = 2 * (kFrames - 2);
        const int k = call++ % kPeriod;
        return 1 + (k < kFrames - 1 ? k : kPeriod - k);
    };
    int lost = 0;
    std::string lost_reason;
    const auto check = [&](const track::TrackingReport& r) {
        if (r.state == track::TrackState::tracked) return;
        ++lost;
        lost_reason = std::string(track::to_string(r.state)) + ": " + r.reason_text();
    };
    for (int mode = 0; mode < 2; ++mode) {
        const char* name = mode == 0 ? update_name : step_name;
        (*tracker)->reset();
        const auto init = (*tracker)->step(masks_l[0].view(), masks_r[0].view(), *model);
        if (init.state != track::TrackState::init) {
            results.push_back(failed_case(name, std::string("frame 0 did not initialise: ") + init.reason_text()));
            continue;
        }
        call = 0;
        lost = 0;
        CaseResult r;
        if (mode == 0) {
            r = time_case(name, "", 8, 160, [&] {
                const auto f = static_cast<std::size_t>(next_frame());
                (*tracker)->observe(masks_l[f].view(), masks_r[f].view());
            }, [&] { check((*tracker)->update(*model)); });
        } else {
            r = time_case(name, "", 8, 160, [&] {
                const auto f = static_cast<std::size_t>(next_frame());
                check((*tracker)->step(masks_l[f].view(), masks_r[f].view(), *model));
            });
        }
        if (lost > 0) {
            results.push_back(failed_case(name, std::to_string(lost) + " steps lost the model, e.g. " + lost_reason));
            continue;
        }
        r.note = std::string("tracking-oneloop seed 1, frames 1-9 forwards and back, gt masks as probability; ") +
                 std::to_string(params.correction_points) + " correction points, " + std::to_string(params.iterations) +
                 " iterations, mode full";
        results.push_back(r);
    }
    return results;
}

} // namespace sb::bench
