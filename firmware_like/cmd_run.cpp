// `suturebox run`: the control box's loop in lockstep against the simulated
// rig (docs/runtime.md):
//
//   run [--seconds N] [--scenario tailshorten|tracking-noloop|tracking-oneloop]
//       [--seed N] [--period-ms MS] [--full-batches K] [--config RIG.yml]
//       [--tracer TRACER.yml] [--tracking TRACKING.yml] [--detector DETECTOR.yml]
//       [--wall-times] [--json FILE]
//
// Start-up: the named scenario's first scene (hal/sim), its rig handed
// over at its first frame; the U-Net, the tracker, the supervisor, the
// fast group (link, command, supervise on the SimPsm, a simulated
// watchdog) and the perception group (PerceptionTask on the SimStereoCamera
// at one frame per perception period); the loop's table checked. Then
// N seconds of 1 ms ticks: before each tick the simulated world (arm and
// thread physics) is advanced to it, then the loop runs the tick. There is
// no command source yet (the tail-shortening state machine is to come): the
// arm is not enabled and holds.
//
// Output: one JSON object: per group and per task the loop's statistics
// (on the lockstep clock: simulated time, so the same run gives the same
// bytes), the perception counters, the tracking result (the last model
// against the simulated thread's true centre line) and the supervisor's
// state (with --json FILE: into FILE, and a one-line summary on stdout).
// --wall-times adds each task's wall-clock run time (measured with
// the HAL's monotonic clock; not reproducible by nature). Exit code 1 when
// the supervisor latched a stop.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "cli_args.hpp"
#include "commands.hpp"
#include "detection_config.hpp"
#include "detector_run.hpp"
#include "rig_config.hpp"
#include "tracer_config.hpp"
#include "tracking_config.hpp"
#include "suturebox/geometry/segment_distance.hpp"
#include "suturebox/hal/fakes.hpp"
#include "suturebox/perception/perception_task.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"

namespace sb::app {

namespace {

constexpr const char* kWho = "suturebox run";
constexpr std::int64_t kTickNs = 1'000'000;

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox run [--seconds N] [--scenario tailshorten|tracking-noloop|tracking-oneloop]\n"
                 "                     [--seed N] [--period-ms MS] [--full-batches K] [--config RIG.yml]\n"
                 "                     [--tracer TRACER.yml] [--tracking TRACKING.yml] [--detector DETECTOR.yml]\n"
                 "                     [--wall-times] [--json FILE]\n"
                 "  Runs the control loop in lockstep against the simulated rig for N seconds (default 5):\n"
                 "  the fast group (1 kHz: link, command, supervise) on the simulated arm and the perception\n"
                 "  group (the U-Net and the tracker, one camera frame every MS ms, default 200) on the\n"
                 "  simulated camera; prints the loop's statistics, the perception counters and the tracking\n"
                 "  result as JSON (the same run gives the same bytes). --full-batches: a full-frame pass\n"
                 "  spread over activations, K forwards each (default 0: whole). --wall-times adds each\n"
                 "  task's wall-clock run time (not reproducible). Defaults: scenario tailshorten, seed 1,\n"
                 "  %s, %s, %s, %s.\n",
                 kDefaultRigConfig, kDefaultTracerConfig, kDefaultTrackingConfig, kDefaultDetectorConfig);
    return kExitBadInput;
}

/// Wall-clock run time of a task, on the HAL's monotonic clock (--wall-times).
class WallTimedTask final : public rt::Task {
public:
    WallTimedTask(rt::Task& inner, const hal::Clock& wall) noexcept : inner_(inner), wall_(wall) {}
    Status run(const rt::CycleContext& cycle) noexcept override {
        const hal::Timestamp t0 = wall_.now();
        Status s = inner_.run(cycle);
        stats.add(wall_.now() - t0);
        return s;
    }
    rt::TimingStats stats;

private:
    rt::Task& inner_;
    const hal::Clock& wall_;
};

void print_timing(std::FILE* out, const rt::TimingStats& t) {
    std::fprintf(out, "{\"count\": %llu, \"min\": %lld, \"mean\": %.0f, \"max\": %lld}",
                 static_cast<unsigned long long>(t.count), static_cast<long long>(t.count ? t.min_ns : 0), t.mean_ns(),
                 static_cast<long long>(t.max_ns));
}

struct TruthError {
    double mean = 0.0, max = 0.0, coverage = 0.0;
};

/// The model against the simulated thread's centre line now (left camera
/// frame, mm): mean and max distance of 200 model points to it, and the
/// fraction of the true centre line's nodes within 3 mm of the model.
TruthError truth_error(const recon::ThreadModel& model, const sim::SimRig& rig) {
    std::vector<Eigen::Vector3d> truth;
    for (const auto& p : rig.thread().nodes()) truth.push_back(rig.to_left_camera(p));
    constexpr int kSamples = 200;
    std::vector<Eigen::Vector3d> pts;
    const double u0 = model.curve.u_min(), u1 = model.curve.u_max();
    for (int i = 0; i < kSamples; ++i) pts.push_back(model.curve.point(u0 + (u1 - u0) * i / (kSamples - 1)));
    TruthError e;
    for (const auto& p : pts) {
        double d = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j + 1 < truth.size(); ++j) d = std::min(d, geo::segment_distance(p, truth[j], truth[j + 1]));
        e.mean += d / kSamples;
        e.max = std::max(e.max, d);
    }
    int near = 0;
    for (const auto& q : truth) {
        double d = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j + 1 < pts.size(); ++j) d = std::min(d, geo::segment_distance(q, pts[j], pts[j + 1]));
        near += d <= 3.0 ? 1 : 0;
    }
    e.coverage = truth.empty() ? 0.0 : static_cast<double>(near) / static_cast<double>(truth.size());
    return e;
}

/// Whether a start-up file loaded; if not, its error is printed.
template <class Loaded>
bool loaded(const Loaded& file) {
    if (file) return true;
    std::fprintf(stderr, "%s: %s\n", kWho, file.error().message().c_str());
    return false;
}

} // namespace

int run_run(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    const bool wall_times = take_flag(args, "--wall-times");
    const auto seconds_opt = take_option(args, "--seconds", bad);
    const std::string scenario_name = take_option(args, "--scenario", bad).value_or("tailshorten");
    const auto seed_opt = take_option(args, "--seed", bad);
    const auto period_opt = take_option(args, "--period-ms", bad);
    const auto batches_opt = take_option(args, "--full-batches", bad);
    const std::string rig_path = take_option(args, "--config", bad).value_or(kDefaultRigConfig);
    const std::string tracer_path = take_option(args, "--tracer", bad).value_or(kDefaultTracerConfig);
    const std::string tracking_path = take_option(args, "--tracking", bad).value_or(kDefaultTrackingConfig);
    const std::string detector_path = take_option(args, "--detector", bad).value_or(kDefaultDetectorConfig);
    const auto json_path = take_option(args, "--json", bad);
    if (bad || !args.empty()) return usage();

    const auto seconds = seconds_opt ? parse_integer(*seconds_opt) : std::optional<long long>(5);
    if (!seconds || *seconds < 1 || *seconds > 3600) {
        std::fprintf(stderr, "%s: --seconds must be a whole number in [1, 3600]\n", kWho);
        return kExitBadInput;
    }
    const auto seed = seed_opt ? parse_integer(*seed_opt) : std::optional<long long>(1);
    if (!seed || *seed < 0) {
        std::fprintf(stderr, "%s: --seed must be a whole number >= 0\n", kWho);
        return kExitBadInput;
    }
    const auto period_ms = period_opt ? parse_integer(*period_opt) : std::optional<long long>(200);
    if (!period_ms || *period_ms < 10 || *period_ms > 1000) {
        std::fprintf(stderr, "%s: --period-ms must be a whole number in [10, 1000]\n", kWho);
        return kExitBadInput;
    }
    const auto full_batches = batches_opt ? parse_integer(*batches_opt) : std::optional<long long>(0);
    if (!full_batches || *full_batches < 0 || *full_batches > 10000) {
        std::fprintf(stderr, "%s: --full-batches must be a whole number in [0, 10000]\n", kWho);
        return kExitBadInput;
    }
    const auto kind = sim::parse_scenario_kind(scenario_name);
    if (!kind || *kind == sim::ScenarioKind::tiers) {
        std::fprintf(stderr, "%s: --scenario must be tailshorten, tracking-noloop or tracking-oneloop\n", kWho);
        return kExitBadInput;
    }

    // ---- start-up: configuration, the simulated rig, the modules, the loop ----
    auto rig_config = load_rig_config(rig_path);
    auto tracer = load_tracer_params(tracer_path);
    auto tracking = load_tracking_params(tracking_path);
    auto detector_settings = load_detector_settings(detector_path);
    // Every bad start-up file is reported, not only the first.
    const bool files_ok = loaded(rig_config) & loaded(tracer) & loaded(tracking) & loaded(detector_settings);
    if (!files_ok) return kExitBadInput;
    auto gen = sim::ScenarioGenerator::create(*kind, sim::ScenarioOptions{static_cast<std::uint64_t>(*seed), 1, 0.0});
    if (!gen) {
        std::fprintf(stderr, "%s: %s\n", kWho, gen.error().reason);
        return kExitBadInput;
    }
    const sim::StereoCameraRig cam = (*gen)->camera();
    {
        ImageBuffer l(cam.width, cam.height, PixelFormat::rgb8), r(cam.width, cam.height, PixelFormat::rgb8);
        sim::ScenarioFrame first;
        if (auto s = (*gen)->next(sim::RenderTargets{l.view(), r.view(), {}, {}, {}, {}}, first); !s) {
            std::fprintf(stderr, "%s: scenario %s, seed %lld: %s\n", kWho, scenario_name.c_str(), *seed, s.error().reason);
            return kExitFailed;
        }
    }
    std::unique_ptr<sim::SimRig> rig = (*gen)->take_rig();
    if (!rig) {
        std::fprintf(stderr, "%s: the scenario handed over no rig\n", kWho);
        return kExitInternal;
    }
    auto made = make_detector("network", *detector_settings, cam.width, cam.height);
    if (!made) {
        std::fprintf(stderr, "%s: %s\n", kWho, made.error().message().c_str());
        return kExitBadInput;
    }
    auto stereo = sim::rectified_stereo(cam);
    if (!stereo) {
        std::fprintf(stderr, "%s: the simulated camera's projections are unusable: %s\n", kWho, stereo.error().reason);
        return kExitInternal;
    }
    auto tracker = track::ThreadTracker::create(*stereo, *tracer, reconstruction_params(*rig_config), *tracking, cam.width,
                                                cam.height, Eigen::Matrix4d(cam.T_world_left.matrix()));
    if (!tracker) {
        std::fprintf(stderr, "%s: %s: %s\n", kWho, tracking_path.c_str(), tracker.error().reason);
        return kExitBadInput;
    }

    const std::int64_t period_ns = *period_ms * kTickNs;
    hal::LockstepClock clock(rig->now());
    sim::SimStereoCamera camera(*rig, period_ns);
    hal::FakeWatchdog watchdog; // the simulated rig's watchdog: it records its kicks
    rt::SafetyLimits limits;
    limits.checkpoints = rt::kFastCheckpoints;
    const auto& ws = rig->arm().config().workspace;
    limits.workspace = Eigen::AlignedBox3d(ws.min, ws.max);
    rt::SafetySupervisor supervisor(limits);
    rt::FastGroupContext fast{&clock, &rig->arm(), &supervisor, &watchdog, nullptr};
    rt::LinkTask link_task(fast);
    rt::CommandTask command_task(fast);
    rt::SuperviseTask supervise_task(fast);
    perception::PerceptionTaskConfig pc;
    pc.full_batches_per_activation = static_cast<int>(*full_batches);
    auto perception =
        perception::PerceptionTask::create(clock, camera, *made->detector, **tracker, supervisor, pc);
    if (!perception) {
        std::fprintf(stderr, "%s: %s\n", kWho, perception.error().reason);
        return kExitBadInput;
    }
    if (auto s = watchdog.arm(100'000'000); !s) {
        std::fprintf(stderr, "%s: %s\n", kWho, s.error().reason);
        return kExitInternal;
    }
    if (auto s = camera.start(); !s) {
        std::fprintf(stderr, "%s: camera: %s\n", kWho, s.error().reason);
        return kExitInternal;
    }

    const rt::RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", static_cast<int>(*period_ms), 0, -1}};
    const rt::TaskSpec tasks[] = {{"link", 0, 300'000},
                                  {"command", 0, 200'000},
                                  {"supervise", 0, 200'000},
                                  {"perception", 1, period_ns - kTickNs}};
    hal::MonotonicClock wall;
    std::vector<std::unique_ptr<WallTimedTask>> timed;
    std::vector<rt::Task*> task_ptrs = {&link_task, &command_task, &supervise_task, perception->get()};
    if (wall_times)
        for (rt::Task*& t : task_ptrs) {
            timed.push_back(std::make_unique<WallTimedTask>(*t, wall));
            t = timed.back().get();
        }
    rt::ScheduleSpec spec;
    spec.tick_ns = kTickNs;
    spec.groups = groups;
    spec.tasks = tasks;
    rt::ScheduleProblem problem;
    auto loop = rt::FixedRateLoop::create(spec, task_ptrs, &supervisor, problem);
    if (!loop) {
        std::fprintf(stderr, "%s: schedule: %s (%s)\n", kWho, problem.reason, problem.name);
        return kExitInternal;
    }

    // ---- the run: the world to each tick, then the loop's tick ----
    const hal::Timestamp start = clock.now();
    const std::uint64_t ticks = static_cast<std::uint64_t>(*seconds) * 1000u;
    for (std::uint64_t k = 0; k < ticks; ++k) {
        const hal::Timestamp t = start + static_cast<std::int64_t>(k) * kTickNs;
        if (t > rig->now())
            if (auto a = rig->advance_to(t); !a) {
                std::fprintf(stderr, "%s: the simulated rig at %.3f s: %s\n", kWho, static_cast<double>(t - start) * 1e-9,
                             a.error().reason);
                return kExitFailed;
            }
        if (auto s = (*loop)->run_lockstep(clock, 1); !s) {
            std::fprintf(stderr, "%s: loop: %s\n", kWho, s.error().reason);
            return kExitInternal;
        }
    }

    // ---- the report ----
    std::FILE* out = stdout;
    if (json_path) {
        out = std::fopen(json_path->c_str(), "w");
        if (!out) {
            std::fprintf(stderr, "%s: cannot write %s\n", kWho, json_path->c_str());
            return kExitBadInput;
        }
    }
    const rt::FixedRateLoop& L = **loop;
    const perception::PerceptionTask& P = **perception;
    const perception::PerceptionCounters& k = P.counters();
    std::fprintf(out, "{\n  \"command\": \"run\",\n  \"mode\": \"lockstep\",\n  \"scenario\": \"%s\",\n  \"seed\": %lld,\n",
                 scenario_name.c_str(), *seed);
    std::fprintf(out, "  \"seconds\": %lld,\n  \"tick_ns\": %lld,\n  \"detector\": \"%s\",\n", *seconds,
                 static_cast<long long>(kTickNs), made->detector->name());
    std::fprintf(out, "  \"groups\": [\n");
    for (int g = 0; g < L.group_count(); ++g) {
        const rt::GroupStats& s = L.group_stats(g);
        std::fprintf(out, "    {\"name\": \"%s\", \"period_ns\": %lld, \"activations\": %llu, \"slips\": %llu, \"wake_latency_ns\": ",
                     L.group_spec(g).name, static_cast<long long>(L.period_ns(g)),
                     static_cast<unsigned long long>(s.activations), static_cast<unsigned long long>(s.slips));
        print_timing(out, s.wake_latency);
        std::fprintf(out, ", \"duration_ns\": ");
        print_timing(out, s.duration);
        std::fprintf(out, "}%s\n", g + 1 < L.group_count() ? "," : "");
    }
    std::fprintf(out, "  ],\n  \"tasks\": [\n");
    for (int t = 0; t < L.task_count(); ++t) {
        const rt::TaskStats& s = L.task_stats(t);
        const rt::TaskSpec& ts = L.task_spec(t);
        std::fprintf(out,
                     "    {\"name\": \"%s\", \"group\": \"%s\", \"budget_ns\": %lld, \"runs\": %llu, \"overruns\": %llu, "
                     "\"errors\": %llu, \"last_error\": \"%s\", \"duration_ns\": ",
                     ts.name, L.group_spec(ts.group).name, static_cast<long long>(ts.budget_ns),
                     static_cast<unsigned long long>(s.runs), static_cast<unsigned long long>(s.overruns),
                     static_cast<unsigned long long>(s.errors), s.last_error);
        print_timing(out, s.duration);
        if (wall_times) {
            std::fprintf(out, ", \"wall_ns\": ");
            print_timing(out, timed[static_cast<std::size_t>(t)]->stats);
        }
        std::fprintf(out, "}%s\n", t + 1 < L.task_count() ? "," : "");
    }
    const auto u = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
    std::fprintf(out, "  ],\n  \"perception\": {\"activations\": %llu, \"frames_ok\": %llu, \"frames_timeout\": %llu, "
                      "\"frames_dropped\": %llu, \"frames_corrupt\": %llu, \"frames_end_of_stream\": %llu, "
                      "\"frames_device_fault\": %llu, \"frames_lost\": %llu, \"frames_unused\": %llu, \"full_passes\": %llu, "
                      "\"along_passes\": %llu, \"init\": %llu, \"tracked\": %llu, \"reinit\": %llu, \"lost\": %llu, "
                      "\"models_delivered\": %llu},\n",
                 u(k.activations), u(k.frames_ok), u(k.frames_timeout), u(k.frames_dropped), u(k.frames_corrupt),
                 u(k.frames_end_of_stream), u(k.frames_device_fault), u(k.frames_lost), u(k.frames_unused),
                 u(k.full_passes), u(k.along_passes), u(k.init), u(k.tracked), u(k.reinit), u(k.lost),
                 u(k.models_delivered));
    std::fprintf(out, "  \"tracking\": {\"has_model\": %s, \"last_state\": \"%s\"", P.has_model() ? "true" : "false",
                 track::to_string(P.last_report().state));
    if (P.has_model()) {
        const recon::ThreadModel& m = P.model();
        const TruthError e = truth_error(m, *rig);
        const Eigen::Vector3d head = m.curve.point(m.curve.u_min()), tail = m.curve.point(m.curve.u_max());
        std::fprintf(out,
                     ", \"frame_number\": %llu, \"capture_ns\": %lld, \"head_mm\": [%.3f, %.3f, %.3f], "
                     "\"tail_mm\": [%.3f, %.3f, %.3f], \"vs_truth_mm\": {\"mean\": %.3f, \"max\": %.3f, \"coverage\": %.3f}",
                     u(k.last_frame_number), static_cast<long long>(k.last_capture.ns), head.x(), head.y(), head.z(),
                     tail.x(), tail.y(), tail.z(), e.mean, e.max, e.coverage);
    }
    const rt::LatchedFault f = supervisor.latched();
    std::fprintf(out, "},\n  \"fast\": {\"sent\": %llu, \"held\": %llu, \"refused\": %llu, \"kicks\": %llu},\n", u(fast.sent),
                 u(fast.held), u(fast.refused), u(fast.kicks));
    std::fprintf(out, "  \"safety\": {\"stopped\": %s, \"fault\": \"%s\", \"detail\": \"%s\", \"at_ns\": %lld}\n}\n",
                 supervisor.stopped() ? "true" : "false", rt::to_string(f.fault), f.detail,
                 static_cast<long long>(f.at.ns));
    if (json_path) {
        if (std::fclose(out) != 0) {
            std::fprintf(stderr, "%s: cannot write %s\n", kWho, json_path->c_str());
            return kExitBadInput;
        }
        std::printf("run: %lld s in lockstep, %llu frames, %llu models (init %llu, tracked %llu, reinit %llu, lost %llu), "
                    "safety: %s -> %s\n",
                    *seconds, u(k.activations), u(k.models_delivered), u(k.init), u(k.tracked), u(k.reinit), u(k.lost),
                    supervisor.stopped() ? rt::to_string(f.fault) : "none", json_path->c_str());
    }
    return supervisor.stopped() ? kExitFailed : kExitOk;
}

} // namespace sb::app
