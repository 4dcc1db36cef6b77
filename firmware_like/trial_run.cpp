// One simulated tail-shortening trial in lockstep; see trial_run.hpp.
#include "trial_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <span>

#include "detector_run.hpp"
#include "suturebox/hal/fakes.hpp"
#include "suturebox/perception/perception_task.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/tailshorten/tail_shortening_task.hpp"

namespace sb::app {

namespace {

constexpr std::int64_t kTickNs = 1'000'000;

/// The perception task's newest model, for the machine.
class PerceptionFeed final : public tail::ModelFeed {
public:
    explicit PerceptionFeed(const perception::PerceptionTask& p) noexcept : p_(p) {}
    const recon::ThreadCurve3d* latest(hal::Timestamp& capture, std::uint64_t& count) const noexcept override {
        if (!p_.has_model()) return nullptr;
        capture = p_.counters().last_capture;
        count = p_.counters().models_delivered;
        if (blind_) return nullptr; // fault injection: occluded
        return &p_.model().curve;
    }
    bool blind_ = false;

private:
    const perception::PerceptionTask& p_;
};

/// A task that can be stalled (fault injection: a perception stall).
class StallableTask final : public rt::Task {
public:
    explicit StallableTask(rt::Task& inner) noexcept : inner_(inner) {}
    Status run(const rt::CycleContext& c) noexcept override { return stalled_ ? Status{} : inner_.run(c); }
    bool stalled_ = false;

private:
    rt::Task& inner_;
};

/// The region of the world the simulated camera sees well enough to keep
/// the needle side in view (world frame, mm), for the pull direction.
Eigen::AlignedBox3d simulated_needle_region() {
    return Eigen::AlignedBox3d(Eigen::Vector3d(-140.0, -100.0, 0.0), Eigen::Vector3d(140.0, 40.0, 140.0));
}

/// How far the model is from the true centre line, for the run log (off
/// the loop's path; the machine never sees it): the mean and largest
/// distance of the model's samples from the true polyline, and the
/// fraction of the true thread within 3 mm of the model.
struct ModelVersusTruth {
    double mean_mm = std::nan("");
    double max_mm = std::nan("");
    double covered = std::nan("");
};

double point_to_polyline(const Eigen::Vector3d& p, std::span<const Eigen::Vector3d> line) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i + 1 < line.size(); ++i) {
        const Eigen::Vector3d d = line[i + 1] - line[i];
        const double l2 = d.squaredNorm();
        const double u = l2 > 0.0 ? std::clamp((p - line[i]).dot(d) / l2, 0.0, 1.0) : 0.0;
        best = std::min(best, (line[i] + u * d - p).norm());
    }
    return best;
}

ModelVersusTruth compare_with_truth(const tail::ModelSamples& m, std::span<const Eigen::Vector3d> truth) {
    ModelVersusTruth r;
    if (!m.finite || truth.size() < 2) return r;
    double sum = 0.0, mx = 0.0;
    for (const Eigen::Vector3d& p : m.point) {
        const double d = point_to_polyline(p, truth);
        sum += d;
        mx = std::max(mx, d);
    }
    r.mean_mm = sum / static_cast<double>(m.point.size());
    r.max_mm = mx;
    const std::span<const Eigen::Vector3d> model(m.point.data(), m.point.size());
    std::size_t near = 0;
    for (const Eigen::Vector3d& q : truth) near += point_to_polyline(q, model) <= 3.0 ? 1 : 0;
    r.covered = static_cast<double>(near) / static_cast<double>(truth.size());
    return r;
}

std::string fmt(const char* f, double a) {
    char b[64];
    std::snprintf(b, sizeof b, f, a);
    return b;
}

void json_escape(std::string& out, const std::string& s) {
    for (char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            out += ' ';
        } else {
            out += c;
        }
    }
}

} // namespace

TrialOutcome run_trial(const TrialSetup& setup) {
    TrialOutcome o;
    o.seed = setup.seed;
    o.held = !setup.operator_start;
    const auto wall0 = std::chrono::steady_clock::now();
    const auto failed = [&](const std::string& why) {
        o.cause = why;
        o.final_state = "set-up";
        return o;
    };
    auto gen = sim::ScenarioGenerator::create(sim::ScenarioKind::trial, sim::ScenarioOptions{setup.seed, 1, 0.0});
    if (!gen) return failed(gen.error().reason);
    const sim::StereoCameraRig cam = (*gen)->camera(); // the calibration
    {
        ImageBuffer l(cam.width, cam.height, PixelFormat::rgb8), r(cam.width, cam.height, PixelFormat::rgb8);
        sim::ScenarioFrame first;
        if (auto s = (*gen)->next(sim::RenderTargets{l.view(), r.view(), {}, {}, {}, {}}, first); !s)
            return failed(std::string("the trial scene: ") + s.error().reason);
    }
    o.camera_moved = (*gen)->camera_moved();
    std::unique_ptr<sim::SimRig> rig = (*gen)->take_rig();
    if (!rig) return failed("the scenario handed over no rig");
    auto made = make_detector("network", *setup.detector, cam.width, cam.height);
    if (!made) return failed(made.error().message());
    auto stereo = sim::rectified_stereo(cam);
    if (!stereo) return failed(stereo.error().reason);
    auto tracker = track::ThreadTracker::create(*stereo, *setup.tracer, reconstruction_params(*setup.rig), *setup.tracking,
                                                cam.width, cam.height, Eigen::Matrix4d(cam.T_world_left.matrix()));
    if (!tracker) return failed(tracker.error().reason);

    const std::int64_t period_ns = static_cast<std::int64_t>(setup.period_ms) * kTickNs;
    hal::LockstepClock clock(rig->now());
    sim::SimStereoCamera camera(*rig, period_ns);
    hal::FakeWatchdog watchdog; // the simulated rig's watchdog: it records its kicks
    rt::SafetyLimits limits;
    limits.checkpoints = rt::kFastCheckpoints;
    const auto& ws = rig->arm().config().workspace;
    limits.workspace = Eigen::AlignedBox3d(ws.min, ws.max);
    rt::SafetySupervisor supervisor(limits);
    rt::FastGroupContext fast{&clock, &rig->arm(), &supervisor, &watchdog, nullptr};
    tail::TaskSlots slots;
    tail::ArmFollower follower(fast, slots, static_cast<double>(kTickNs) * 1e-9, 0.5 * limits.max_step,
                               0.8 * limits.max_speed);
    fast.commands = &follower;
    rt::LinkTask link_task(fast);
    rt::CommandTask command_task(fast);
    rt::SuperviseTask supervise_task(fast);
    perception::PerceptionTaskConfig pc;
    pc.full_batches_per_activation = setup.full_batches;
    auto perception = perception::PerceptionTask::create(clock, camera, *made->detector, **tracker, supervisor, pc);
    if (!perception) return failed(perception.error().reason);
    StallableTask perception_slot(**perception);
    PerceptionFeed feed(**perception);
    tail::TailShorteningConfig tc;
    tc.workspace = limits.workspace;
    tc.T_world_camera = cam.T_world_left;
    tc.needle_region = simulated_needle_region();
    tail::TailShorteningMachine machine(tc);
    tail::TailShorteningTask task(machine, feed, clock, supervisor, slots);
    if (auto s = watchdog.arm(100'000'000); !s) return failed(s.error().reason);
    if (auto s = camera.start(); !s) return failed(s.error().reason);

    const rt::RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", setup.period_ms, 0, -1}};
    const rt::TaskSpec tasks[] = {{"link", 0, 300'000},
                                  {"command", 0, 200'000},
                                  {"supervise", 0, 200'000},
                                  {"perception", 1, period_ns - 2 * kTickNs},
                                  {"tailshorten", 1, kTickNs}};
    rt::Task* task_ptrs[] = {&link_task, &command_task, &supervise_task, &perception_slot, &task};
    rt::ScheduleSpec spec;
    spec.tick_ns = kTickNs;
    spec.groups = groups;
    spec.tasks = tasks;
    rt::ScheduleProblem problem;
    auto loop = rt::FixedRateLoop::create(spec, task_ptrs, &supervisor, problem);
    if (!loop) return failed(std::string("schedule: ") + problem.reason);

    // The operator's start, at once, unless the run is held (after a crash):
    // the arm is enabled and the machine started.
    if (setup.operator_start) {
        if (auto s = rig->arm().enable(); !s) return failed(std::string("enable: ") + s.error().reason);
        task.command(tail::OperatorCommand::start);
    }

    o.ran = true;
    o.true_tail_start_mm = rig->thread().tail_length();
    o.true_tail_min_mm = o.true_tail_start_mm;
    o.true_needle_side_mm = rig->thread().total_length() - o.true_tail_start_mm;
    if (setup.run_log)
        std::fprintf(setup.run_log, "t_s,state,tail_estimate_mm,pulled_mm,arm_x,arm_y,arm_z,models,model_length_mm,tracking,true_tail_mm,true_length_mm,fix_taut_mm,fix_tail_mm,fix_angle_deg,localize_note,model_err_mean_mm,model_err_max_mm,truth_covered,tracking_reason,mask_distance_px,mask_support,trace_agreement,traced,fix_to_true_wound_mm,true_needle_side_taut\n");
    const hal::Timestamp start = clock.now();
    const auto ticks = static_cast<std::uint64_t>(setup.max_seconds * 1000.0);
    std::int64_t fault_at_ns = -1;  // when the injected fault began
    std::int64_t pull_seen_ns = -1; // when the machine first pulled
    tail::State last_logged = tail::State::idle;
    static tail::ModelSamples log_samples; // the run log's model length (off the loop's path)
    for (std::uint64_t k = 0; k < ticks; ++k) {
        const hal::Timestamp t = start + static_cast<std::int64_t>(k) * kTickNs;
        if (t > rig->now())
            if (auto a = rig->advance_to(t); !a) {
                o.cause = std::string("the simulated rig: ") + a.error().reason;
                break;
            }
        // Fault injection: 0.3 s into the first pull.
        if (machine.state() == tail::State::pull && pull_seen_ns < 0) pull_seen_ns = t.ns;
        if (setup.fault != "none" && fault_at_ns < 0 && pull_seen_ns >= 0 && t.ns - pull_seen_ns >= 300'000'000) {
            fault_at_ns = t.ns;
            if (setup.fault == "heartbeat") rig->arm().inject_drop_next(sim::LinkDirection::to_host, 1u << 30);
            if (setup.fault == "camera-drop") camera.inject_drop_next(static_cast<std::uint32_t>(1000 / setup.period_ms));
            if (setup.fault == "needle-slip") rig->inject_needle_slip();
            if (setup.fault == "occlusion") feed.blind_ = true;
            if (setup.fault == "perception-stall") perception_slot.stalled_ = true;
        }
        if (fault_at_ns >= 0 && t.ns - fault_at_ns >= 1'000'000'000) {
            feed.blind_ = false;             // the tool moved away
            perception_slot.stalled_ = false; // a one-second stall
        }
        if (auto s = (*loop)->run_lockstep(clock, 1); !s) {
            o.cause = std::string("loop: ") + s.error().reason;
            break;
        }
        const double true_tail = rig->thread().tail_length();
        o.true_tail_min_mm = std::min(o.true_tail_min_mm, true_tail);
        const bool perception_tick = k % static_cast<std::uint64_t>(setup.period_ms) == 0;
        if (setup.run_log && perception_tick) {
            const hal::Pose p = rig->arm().measured_cp().pose;
            const tail::TailEstimate& e = machine.estimate();
            double model_length = std::nan("");
            ModelVersusTruth vs;
            if ((*perception)->has_model()) {
                tail::sample_model((*perception)->model().curve, cam.T_world_left, log_samples);
                model_length = log_samples.length;
                vs = compare_with_truth(log_samples, rig->thread().nodes());
            }
            std::fprintf(setup.run_log, "%.3f,%s,%.2f,%.2f,%.2f,%.2f,%.2f,%llu,%.2f,%s,%.2f,%.2f,%.1f,%.1f,%.1f,%s,%.2f,%.2f,%.3f,\"%s\",%.2f,%.3f,%.3f,%d,%.1f,%.3f\n",
                         static_cast<double>(t.ns - start.ns) * 1e-9, tail::to_string(machine.state()),
                         e.valid ? e.tail_mm : std::nan(""), e.pulled_mm, p.position.x(), p.position.y(), p.position.z(),
                         static_cast<unsigned long long>((*perception)->counters().models_delivered), model_length,
                         track::to_string((*perception)->last_report().state), true_tail, rig->thread().total_length(),
                         machine.last_fix().taut_mm, machine.last_fix().tail_mm,
                         machine.last_fix().angle_rad * 180.0 / M_PI, machine.localize_note(), vs.mean_mm, vs.max_mm,
                         vs.covered, (*perception)->last_report().reason.data(), (*perception)->last_report().mean_mask_distance_px,
                         (*perception)->last_report().mask_support, (*perception)->last_report().trace_agreement,
                         (*perception)->last_report().traced ? 1 : 0,
                         machine.last_fix().found ? (machine.last_fix().wound - rig->thread().wound_point()).norm() : std::nan(""),
                         // the straight distance from the needle end to the wound over the needle side's length: 1 when taut
                         (rig->thread().nodes()[0] - rig->thread().wound_point()).norm() /
                             std::max(1e-9, rig->thread().wound_coordinate()));
        }
        if (setup.progress && (k % 1000 == 0 || machine.state() != last_logged)) {
            const tail::TailEstimate& e = machine.estimate();
            const rt::GroupStats& pg = (*loop)->group_stats(1);
            std::fprintf(setup.progress, "  %6.2f s  %-9s  tail %s  pulled %5.1f mm  frames %llu  slips %llu  true tail %.1f mm\n",
                         static_cast<double>(t.ns - start.ns) * 1e-9, tail::to_string(machine.state()),
                         e.valid ? fmt("%5.1f mm", e.tail_mm).c_str() : "   --   ", e.pulled_mm,
                         static_cast<unsigned long long>((*perception)->counters().activations),
                         static_cast<unsigned long long>(pg.slips), true_tail);
            last_logged = machine.state();
        }
        if (machine.state() == tail::State::done || machine.state() == tail::State::aborted) {
            // A few more ticks so the arm stands still on the last command,
            // then the outcome.
            if (machine.finished_at().ns + 500'000'000 <= t.ns) break;
        }
    }
    const perception::PerceptionCounters& pk = (*perception)->counters();
    o.final_state = tail::to_string(machine.state());
    o.true_tail_final_mm = rig->thread().tail_length();
    o.estimated_tail_mm = machine.state() == tail::State::done ? machine.final_tail_mm() : machine.estimate().tail_mm;
    const hal::Timestamp end = machine.finished_at().ns > 0 ? machine.finished_at() : clock.now();
    o.time_s = static_cast<double>(end.ns - start.ns) * 1e-9;
    o.re_pulls = machine.re_pulls();
    o.over_pulled = o.true_tail_min_mm < 20.0;
    o.safety_fault = rt::to_string(supervisor.latched().fault);
    o.arm_state = hal::to_string(rig->arm().controller_state());
    o.frames = pk.activations;
    o.models = pk.models_delivered;
    o.lost = pk.lost;
    o.reinit = pk.reinit;
    o.commands_sent = fast.sent;
    o.commands_refused = fast.refused;
    for (int i = 0; i < (*loop)->task_count(); ++i) o.overruns += (*loop)->task_stats(i).overruns;
    for (int i = 0; i < machine.transition_count(); ++i) {
        const tail::Transition& tr = machine.transition(i);
        char line[320];
        std::snprintf(line, sizeof line, "%.2f s %s -> %s: %s", static_cast<double>(tr.at.ns - start.ns) * 1e-9,
                      tail::to_string(tr.from), tail::to_string(tr.to), tr.reason);
        o.transitions.emplace_back(line);
    }
    const double err = std::abs(o.true_tail_final_mm - tc.target_tail_mm);
    o.success = machine.state() == tail::State::done && err <= 10.0 && !o.over_pulled;
    if (!o.success && o.cause.empty()) {
        if (!setup.operator_start)
            o.cause = "not started: no operator start was given";
        else if (machine.state() == tail::State::aborted)
            o.cause = std::string("aborted: ") + machine.abort_reason() +
                      (supervisor.stopped() ? std::string(" (") + o.safety_fault + ")" : std::string());
        else if (machine.state() == tail::State::done)
            o.cause = "done, but the true tail is " + fmt("%.1f mm", o.true_tail_final_mm);
        else
            o.cause = std::string("not finished within the time limit, in ") + o.final_state;
    }
    o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    return o;
}

std::string trial_json(const TrialOutcome& o) {
    std::string j = "{\"seed\": " + std::to_string(o.seed) + ", \"ran\": " + (o.ran ? "true" : "false") +
                    ", \"success\": " + (o.success ? "true" : "false") +
                    ", \"over_pulled\": " + (o.over_pulled ? "true" : "false") + ", \"final_state\": \"";
    json_escape(j, o.final_state);
    j += "\", \"cause\": \"";
    json_escape(j, o.cause);
    j += "\", \"true_tail_start_mm\": " + fmt("%.3f", o.true_tail_start_mm) +
         ", \"true_tail_final_mm\": " + fmt("%.3f", o.true_tail_final_mm) +
         ", \"true_tail_min_mm\": " + fmt("%.3f", o.true_tail_min_mm) +
         ", \"estimated_tail_mm\": " + fmt("%.3f", o.estimated_tail_mm) + ", \"time_s\": " + fmt("%.3f", o.time_s) +
         ", \"camera_moved\": " + (o.camera_moved ? "true" : "false") +
         ", \"re_pulls\": " + std::to_string(o.re_pulls) +
         ", \"true_needle_side_mm\": " + fmt("%.1f", o.true_needle_side_mm) + ", \"safety_fault\": \"" + o.safety_fault +
         "\", \"frames\": " + std::to_string(o.frames) + ", \"models\": " + std::to_string(o.models) +
         ", \"lost\": " + std::to_string(o.lost) + ", \"reinit\": " + std::to_string(o.reinit) +
         ", \"commands_sent\": " + std::to_string(o.commands_sent) +
         ", \"commands_refused\": " + std::to_string(o.commands_refused) +
         ", \"overruns\": " + std::to_string(o.overruns) + ", \"transitions\": [";
    for (std::size_t i = 0; i < o.transitions.size(); ++i) {
        j += i ? ", \"" : "\"";
        json_escape(j, o.transitions[i]);
        j += "\"";
    }
    j += "]}";
    return j;
}

} // namespace sb::app
