// One simulated tail-shortening trial in lockstep; see trial_run.hpp.
#include "trial_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <span>

#include "control_box.hpp"
#include "sequence_recording.hpp"
#include "sim_calibration.hpp"
#include "suturebox/camera/recording_camera.hpp"
#include "suturebox/hal/fakes.hpp"
#include "suturebox/runtime/realtime.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/sim/wall_time_rig.hpp"

namespace sb::app {

namespace {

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

/// The simulated rig's part of a session: the world advanced before each
/// tick, the faults injected, its truth for the run log and the outcome.
class SimulatedRigHooks final : public SessionHooks {
public:
    SimulatedRigHooks(const TrialSetup& setup, ControlBox& box, sim::SimRig& rig, sim::SimStereoCamera& camera,
                      TrialOutcome& o) noexcept
        : setup_(setup), box_(box), rig_(rig), camera_(camera), o_(o) {}

    bool before_tick(std::uint64_t, hal::Timestamp t, std::string& why) override {
        if (t > rig_.now())
            if (auto a = rig_.advance_to(t); !a) {
                why = std::string("the simulated rig: ") + a.error().reason;
                return false;
            }
        // Fault injection: 0.3 s into the first pull.
        const tail::TailShorteningMachine& machine = box_.machine();
        if (machine.state() == tail::State::pull && pull_seen_ns_ < 0) pull_seen_ns_ = t.ns;
        if (setup_.fault != "none" && fault_at_ns_ < 0 && pull_seen_ns_ >= 0 && t.ns - pull_seen_ns_ >= 300'000'000) {
            fault_at_ns_ = t.ns;
            if (setup_.fault == "heartbeat") rig_.arm().inject_drop_next(sim::LinkDirection::to_host, 1u << 30);
            if (setup_.fault == "camera-drop") camera_.inject_drop_next(static_cast<std::uint32_t>(1000 / setup_.period_ms));
            if (setup_.fault == "needle-slip") rig_.inject_needle_slip();
            if (setup_.fault == "occlusion") box_.feed().blind_ = true;
            if (setup_.fault == "perception-stall") box_.perception_slot().stalled_ = true;
        }
        if (fault_at_ns_ >= 0 && t.ns - fault_at_ns_ >= 1'000'000'000) {
            box_.feed().blind_ = false;             // the tool moved away
            box_.perception_slot().stalled_ = false; // a one-second stall
        }
        return true;
    }

    void after_tick(hal::Timestamp) override {
        o_.true_tail_min_mm = std::min(o_.true_tail_min_mm, rig_.thread().tail_length());
    }

    BoardTruth truth(const tail::ModelSamples* model) override {
        BoardTruth b;
        b.true_tail_mm = rig_.thread().tail_length();
        b.true_length_mm = rig_.thread().total_length();
        if (model) {
            const ModelVersusTruth vs = compare_with_truth(*model, rig_.thread().nodes());
            b.model_err_mean_mm = vs.mean_mm;
            b.model_err_max_mm = vs.max_mm;
            b.truth_covered = vs.covered;
        }
        const tail::WoundFix& fix = box_.machine().last_fix();
        b.fix_to_true_wound_mm = fix.found ? (fix.wound - rig_.thread().wound_point()).norm() : std::nan("");
        // the straight distance from the needle end to the wound over the needle side's length: 1 when taut
        b.true_needle_side_taut = (rig_.thread().nodes()[0] - rig_.thread().wound_point()).norm() /
                                  std::max(1e-9, rig_.thread().wound_coordinate());
        return b;
    }

    bool exhausted(std::string&) override { return false; }

private:
    const TrialSetup& setup_;
    ControlBox& box_;
    sim::SimRig& rig_;
    sim::SimStereoCamera& camera_;
    TrialOutcome& o_;
    std::int64_t fault_at_ns_ = -1;  // when the injected fault began
    std::int64_t pull_seen_ns_ = -1; // when the machine first pulled
};

/// The simulated rig's part of a real-time session: the world runs on its
/// own thread, so everything read of it here is read under its lock, and
/// the machine's own fields (the wound fix) are left to the outcome, after
/// the loop stopped.
class RealtimeRigHooks final : public SessionHooks {
public:
    explicit RealtimeRigHooks(sim::WallTimeRig& world) noexcept : world_(world) {}
    bool before_tick(std::uint64_t, hal::Timestamp, std::string& why) override {
        if (*world_.failure() == '\0') return true;
        why = std::string("the simulated world: ") + world_.failure();
        return false;
    }
    void after_tick(hal::Timestamp) override {} // the world thread keeps the lowest tail
    std::optional<bool> arm_enabled() override {
        return world_.last_link_state().operating_state == hal::OperatingState::enabled;
    }
    BoardTruth truth(const tail::ModelSamples*) override {
        BoardTruth b;
        world_.inspect([&](const sim::SimRig& rig) {
            b.true_tail_mm = rig.thread().tail_length();
            b.true_length_mm = rig.thread().total_length();
        });
        return b;
    }
    bool exhausted(std::string&) override { return false; }

private:
    sim::WallTimeRig& world_;
};

} // namespace

TrialOutcome run_trial(const TrialSetup& setup) {
    TrialOutcome o;
    o.seed = setup.seed;
    o.held = setup.held;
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
    auto stereo = sim::rectified_stereo(cam);
    if (!stereo) return failed(stereo.error().reason);

    // The simulated board: its clock, camera, arm and watchdog.
    const std::int64_t period_ns = static_cast<std::int64_t>(setup.period_ms) * kTickNs;
    hal::LockstepClock clock(rig->now());
    sim::SimStereoCamera sim_camera(*rig, period_ns);
    // Real time: the wall clock on the rig's time line, the world on its
    // thread just below the fast group, the camera free-running at its own
    // frame rate (the camera rig's) as a real one does.
    hal::OffsetMonotonicClock wall_clock(rig->now());
    std::unique_ptr<sim::WallTimeRig> world;
    if (setup.realtime) {
        if (!setup.record_dir.empty() || setup.fault != "none" || setup.run_log)
            return failed("real time runs without --record, --fault and --log (they act between lockstep ticks)");
        sim::WallTimeRigConfig wc;
        wc.priority = kFastGroupPriority - 10;
        world = std::make_unique<sim::WallTimeRig>(*rig, wall_clock, wc);
    }
    hal::FakeWatchdog watchdog; // the simulated rig's watchdog: it records its kicks
    std::unique_ptr<camera::RecordingStereoCamera> recorder;
    std::unique_ptr<SequenceRecording> recording;
    if (!setup.record_dir.empty()) {
        // A few frames of room: in lockstep the ring is emptied after every tick.
        auto r = camera::RecordingStereoCamera::create(sim_camera, 4);
        if (!r) return failed(std::string("--record: ") + r.error().reason);
        recorder = std::move(*r);
        std::string why;
        recording = SequenceRecording::create(setup.record_dir, sim_calibration(cam), Eigen::Matrix4d(cam.T_world_left.matrix()),
                                              *recorder, why);
        if (!recording) return failed("--record: " + why);
    }
    Board board;
    if (world) {
        board.clock = &wall_clock;
        board.camera = &world->camera();
        board.link = &world->link();
    } else {
        board.clock = &clock;
        board.lockstep = &clock;
        board.camera = recorder ? static_cast<hal::StereoCamera*>(recorder.get()) : &sim_camera;
        board.link = &rig->arm();
    }
    board.watchdog = &watchdog;
    board.stereo = *stereo;
    board.width = cam.width;
    board.height = cam.height;
    board.T_world_left = cam.T_world_left;
    const auto& ws = rig->arm().config().workspace;
    board.workspace = Eigen::AlignedBox3d(ws.min, ws.max);
    board.needle_region = default_needle_region();
    ControlBoxSettings cs;
    cs.period_ms = setup.period_ms;
    cs.full_batches = setup.full_batches;
    // Real time here runs on whatever kernel this computer has; in lockstep
    // every task takes no time and the window never matters.
    rt::WakeupCalibration calibration;
    if (setup.realtime) {
        // The window from the arm's own watchdog (the simulated arm's
        // heartbeat timeout); the computer's measured wake-up latency must
        // fit it, or the arm is never enabled (docs/runtime.md).
        cs.checkpoint_window_ns = rt::realtime_checkpoint_window_ns(rig->arm().config().heartbeat_timeout_ns, kTickNs);
        calibration = rt::measure_wakeup_latency(kFastGroupPriority, kTickNs, kWakeupCalibrationNs);
        if (const std::string unfit = rt::realtime_unfit(calibration, cs.checkpoint_window_ns, kTickNs); !unfit.empty())
            return failed("real time refused before the arm is enabled: " + unfit);
        cs.perception_timeout_ns = kSlowComputerPerceptionTimeoutNs;
    }
    cs.rig = setup.rig;
    cs.tracer = setup.tracer;
    cs.tracking = setup.tracking;
    cs.detector = setup.detector;
    std::string why;
    std::unique_ptr<ControlBox> box = ControlBox::create(board, cs, why);
    if (!box) return failed(why);

    o.ran = true;
    o.true_tail_start_mm = rig->thread().tail_length();
    o.true_tail_min_mm = o.true_tail_start_mm;
    o.true_needle_side_mm = rig->thread().total_length() - o.true_tail_start_mm;
    SessionSetup ss;
    ss.max_seconds = setup.max_seconds;
    ss.start_at_once = setup.start_at_once;
    ss.held = setup.held;
    ss.console = setup.console;
    ss.recording = recording.get();
    ss.progress = setup.progress;
    ss.run_log = setup.run_log;
    SessionEnd end;
    if (world) {
        // After all allocation: memory locked where permitted; the time line
        // starts with the world's and the loop's threads.
        const rt::ProcessRealtime process = rt::ProcessRealtime::acquire(true, -1);
        RealtimeRigHooks hooks(*world);
        wall_clock.rebase(rig->now());
        if (auto s = world->start(); !s) return failed(std::string("the simulated world: ") + s.error().reason);
        RealtimeFigures figures;
        figures.calibration = calibration;
        figures.checkpoint_window_ns = cs.checkpoint_window_ns;
        figures.arm_watchdog_ns = rig->arm().config().heartbeat_timeout_ns;
        end = run_realtime_session(*box, hooks, ss, RealtimeSetup{}, figures);
        world->stop();
        const sim::WallTimeRigStats world_stats = world->stats();
        WorldFigures wf;
        wf.frames_exposed = world_stats.frames_exposed;
        wf.frame_period_ms = static_cast<double>(world->camera().info().nominal_period_ns) * 1e-6;
        wf.max_lag_ns = world_stats.max_lag_ns;
        wf.late_wakeups = world_stats.late_wakeups;
        wf.wakeups = world_stats.wakeups;
        wf.warnings = world->warnings();
        for (const std::string& w : process.warnings()) wf.warnings.push_back("process: " + w);
        o.true_tail_min_mm = std::min(o.true_tail_min_mm, world_stats.min_true_tail_mm);
        o.realtime = std::move(figures);
        o.world = std::move(wf);
    } else {
        SimulatedRigHooks hooks(setup, *box, *rig, sim_camera, o);
        end = run_session(*box, hooks, ss);
    }
    o.started = end.started;
    o.cycle_heap_allocations = end.cycle_heap_allocations;
    o.first_allocating_tick_s = static_cast<double>(end.first_allocating_tick_ns) * 1e-9;
    o.ended_because = end.ended_because;
    o.cause = end.failure;

    const tail::TailShorteningMachine& machine = box->machine();
    const rt::SafetySupervisor& supervisor = box->supervisor();
    const perception::PerceptionCounters& pk = box->perception().counters();
    o.final_state = tail::to_string(machine.state());
    o.true_tail_final_mm = rig->thread().tail_length();
    o.estimated_tail_mm = machine.state() == tail::State::done ? machine.final_tail_mm() : machine.estimate().tail_mm;
    const hal::Timestamp from = machine.started_at().ns > 0 ? machine.started_at() : end.loop_start;
    const hal::Timestamp to = machine.finished_at().ns > 0 ? machine.finished_at() : board.clock->now();
    o.time_s = static_cast<double>(to.ns - from.ns) * 1e-9;
    o.re_pulls = machine.re_pulls();
    o.over_pulled = o.true_tail_min_mm < 20.0;
    o.safety_fault = rt::to_string(supervisor.latched().fault);
    o.arm_state = hal::to_string(rig->arm().controller_state());
    o.safety_reaction = rt::to_string(supervisor.reaction());
    o.holds_streamed = box->fast().held;
    o.hold_requests = box->fast().hold_requests;
    o.disable_requests = box->fast().disable_requests;
    o.heartbeats_withheld = box->fast().heartbeats_withheld;
    o.frames = pk.activations;
    o.models = pk.models_delivered;
    o.lost = pk.lost;
    o.reinit = pk.reinit;
    o.frames_grabbed_ok = pk.frames_ok;
    o.commands_sent = box->fast().sent;
    o.commands_refused = box->fast().refused;
    for (int i = 0; i < box->loop().task_count(); ++i) o.overruns += box->loop().task_stats(i).overruns;
    for (int i = 0; i < machine.transition_count(); ++i) {
        const tail::Transition& tr = machine.transition(i);
        char line[320];
        std::snprintf(line, sizeof line, "%.2f s %s -> %s: %s", static_cast<double>(tr.at.ns - end.loop_start.ns) * 1e-9,
                      tail::to_string(tr.from), tail::to_string(tr.to), tr.reason);
        o.transitions.emplace_back(line);
    }
    const double err = std::abs(o.true_tail_final_mm - machine.config().target_tail_mm);
    o.success = machine.state() == tail::State::done && err <= 10.0 && !o.over_pulled;
    if (!o.success && o.cause.empty()) {
        if (setup.held)
            o.cause = "not started: held by its run marker, no operator start was taken (" + o.ended_because + ")";
        else if (!o.started)
            o.cause = "the operator never started the task: " + o.ended_because;
        else if (machine.state() == tail::State::aborted)
            o.cause = std::string("aborted: ") + machine.abort_reason() +
                      (supervisor.stopped() ? std::string(" (") + o.safety_fault + ")" : std::string());
        else if (machine.state() == tail::State::done)
            o.cause = "done, but the true tail is " + fmt("%.1f mm", o.true_tail_final_mm);
        else if (end.operator_quit)
            o.cause = std::string("the operator quit in ") + o.final_state;
        else if (machine.state() == tail::State::idle)
            o.cause = "ended in idle: " + o.ended_because;
        else
            o.cause = std::string("not finished within the time limit, in ") + o.final_state;
    }
    if (recording) {
        o.recorded_dropped = recording->dropped();
        o.record_error = end.record_error;
        if (o.record_error.empty()) (void)recording->finish(o.record_error);
        o.recorded_frames = recording->written();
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
