// The control box's loop for every board, and the session driver; see control_box.hpp.
#include "control_box.hpp"

#include <time.h>

#include <algorithm>

#include "suturebox/detection/network_detector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/operator/operator_console.hpp"

namespace sb::app {

namespace {

std::string fmt(const char* f, double a) {
    char b[64];
    std::snprintf(b, sizeof b, f, a);
    return b;
}

tail::OperatorCommand command_of(op::Request r) noexcept {
    switch (r) {
        case op::Request::start: return tail::OperatorCommand::start;
        case op::Request::pause: return tail::OperatorCommand::pause;
        case op::Request::resume: return tail::OperatorCommand::resume;
        case op::Request::stop:
        case op::Request::quit: return tail::OperatorCommand::stop;
        case op::Request::reset: return tail::OperatorCommand::reset;
        case op::Request::none: break;
    }
    return tail::OperatorCommand::none;
}

/// Sleeps until `wall_start` + `offset_ns` on CLOCK_MONOTONIC: an
/// interactive lockstep run keeps to the operator's time.
void pace(const timespec& wall_start, std::int64_t offset_ns) noexcept {
    const std::int64_t ns = static_cast<std::int64_t>(wall_start.tv_nsec) + offset_ns % 1'000'000'000;
    timespec due{};
    due.tv_sec = wall_start.tv_sec + static_cast<time_t>(offset_ns / 1'000'000'000 + ns / 1'000'000'000);
    due.tv_nsec = static_cast<long>(ns % 1'000'000'000);
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, nullptr) == EINTR) {
    }
}

} // namespace

Eigen::AlignedBox3d default_needle_region() {
    return Eigen::AlignedBox3d(Eigen::Vector3d(-140.0, -100.0, 0.0), Eigen::Vector3d(140.0, 40.0, 140.0));
}

const recon::ThreadCurve3d* PerceptionFeed::latest(hal::Timestamp& capture, std::uint64_t& count) const noexcept {
    if (!p_.has_model()) return nullptr;
    capture = p_.counters().last_capture;
    count = p_.counters().models_delivered;
    if (blind_) return nullptr;
    return &p_.model().curve;
}

std::unique_ptr<ControlBox> ControlBox::create(const Board& board, const ControlBoxSettings& settings, std::string& why) {
    if (!board.clock) {
        why = "the board has no clock";
        return nullptr;
    }
    std::unique_ptr<ControlBox> b(new ControlBox());
    b->board_ = board;
    b->period_ms_ = settings.period_ms;
    auto made = make_detector("network", *settings.detector, board.width, board.height);
    if (!made) {
        why = made.error().message();
        return nullptr;
    }
    b->detector_ = std::move(*made);
    if (!board.stereo) {
        why = "the board has no stereo geometry";
        return nullptr;
    }
    auto tracker = track::ThreadTracker::create(*b->board_.stereo, *settings.tracer, reconstruction_params(*settings.rig),
                                                *settings.tracking, board.width, board.height,
                                                Eigen::Matrix4d(board.T_world_left.matrix()));
    if (!tracker) {
        why = tracker.error().reason;
        return nullptr;
    }
    b->tracker_ = std::move(*tracker);

    const std::int64_t period_ns = static_cast<std::int64_t>(settings.period_ms) * kTickNs;
    rt::SafetyLimits limits;
    limits.checkpoints = rt::kFastCheckpoints;
    limits.checkpoint_window_ns = settings.checkpoint_window_ns;
    limits.perception_timeout_ns = settings.perception_timeout_ns;
    limits.workspace = board.workspace;
    b->supervisor_ = std::make_unique<rt::SafetySupervisor>(limits);
    b->fast_ = rt::FastGroupContext{board.clock, board.link, b->supervisor_.get(), board.watchdog, nullptr};
    b->follower_ = std::make_unique<tail::ArmFollower>(b->fast_, b->slots_, static_cast<double>(kTickNs) * 1e-9,
                                                       0.5 * limits.max_step, 0.8 * limits.max_speed);
    b->fast_.commands = b->follower_.get();
    b->link_task_ = std::make_unique<rt::LinkTask>(b->fast_);
    b->command_task_ = std::make_unique<rt::CommandTask>(b->fast_);
    b->supervise_task_ = std::make_unique<rt::SuperviseTask>(b->fast_);
    perception::PerceptionTaskConfig pc;
    // -1: one image of a full pass per activation. Not the default: on the
    // 2-core machine an image's forwards still take ~210 ms in real time
    // (perception starved by the simulated world), so the spread made
    // overruns consecutive and the soak reached the overrun limit more
    // often (docs/runtime.md).
    int full_batches = settings.full_batches;
    if (full_batches < 0) {
        const auto* network = dynamic_cast<const detect::NetworkDetector*>(b->detector_.detector.get());
        full_batches = network ? network->full_batches() : 0;
    }
    pc.full_batches_per_activation = full_batches;
    auto perception = perception::PerceptionTask::create(*board.clock, *board.camera, *b->detector_.detector, *b->tracker_,
                                                         *b->supervisor_, pc);
    if (!perception) {
        why = perception.error().reason;
        return nullptr;
    }
    b->perception_ = std::move(*perception);
    b->perception_slot_ = std::make_unique<StallableTask>(*b->perception_);
    b->feed_ = std::make_unique<PerceptionFeed>(*b->perception_);
    tail::TailShorteningConfig tc;
    tc.workspace = limits.workspace;
    tc.T_world_camera = board.T_world_left;
    tc.needle_region = board.needle_region;
    b->machine_ = std::make_unique<tail::TailShorteningMachine>(tc);
    b->task_ = std::make_unique<tail::TailShorteningTask>(*b->machine_, *b->feed_, *board.clock, *b->supervisor_, b->slots_);
    b->status_task_ = std::make_unique<StatusPublishingTask>(*b->task_, *b);
    if (auto s = board.watchdog->arm(100'000'000); !s) {
        why = s.error().reason;
        return nullptr;
    }
    if (auto s = board.camera->start(); !s) {
        why = s.error().reason;
        return nullptr;
    }

    // Priorities count in real time only: SCHED_FIFO where permitted, the
    // fast group above the simulated world's thread, perception below both
    // (its slips are tolerated and counted) but above every ordinary
    // process, so that another user's load cannot stretch a full pass past
    // the supervisor's perception timeout.
    b->groups_[0] = {"fast", 1, kFastGroupPriority, -1};
    b->groups_[1] = {"perception", settings.period_ms, kPerceptionGroupPriority, -1};
    b->tasks_[0] = {"link", 0, 300'000};
    b->tasks_[1] = {"command", 0, 200'000};
    b->tasks_[2] = {"supervise", 0, 200'000};
    b->tasks_[3] = {"perception", 1, period_ns - 2 * kTickNs};
    b->tasks_[4] = {"tailshorten", 1, kTickNs};
    rt::Task* task_ptrs[] = {b->link_task_.get(), b->command_task_.get(), b->supervise_task_.get(),
                             b->perception_slot_.get(), b->status_task_.get()};
    rt::ScheduleSpec spec;
    spec.tick_ns = kTickNs;
    spec.groups = b->groups_;
    spec.tasks = b->tasks_;
    rt::ScheduleProblem problem;
    auto loop = rt::FixedRateLoop::create(spec, task_ptrs, b->supervisor_.get(), problem);
    if (!loop) {
        why = std::string("schedule: ") + problem.reason;
        return nullptr;
    }
    b->loop_ = std::move(*loop);
    return b;
}

MachineStatus ControlBox::status_now() const noexcept {
    MachineStatus m;
    const tail::TailShorteningMachine& machine = *machine_;
    m.state = machine.state();
    const tail::TailEstimate& e = machine.estimate();
    m.estimate_valid = e.valid;
    m.tail_mm = e.tail_mm;
    m.pulled_mm = e.pulled_mm;
    m.finished_at_ns = machine.finished_at().ns;
    m.activations = perception_->counters().activations;
    m.models_delivered = perception_->counters().models_delivered;
    m.perception_slips = loop_ ? loop_->group_stats(1).slips : 0;
    return m;
}

Status StatusPublishingTask::run(const rt::CycleContext& c) noexcept {
    const Status s = inner_.run(c);
    MachineStatus m = box_.status_now();
    m.published = ++published_;
    status_.publish(m);
    return s;
}

const char* run_log_header() {
    return "t_s,state,tail_estimate_mm,pulled_mm,arm_x,arm_y,arm_z,models,model_length_mm,tracking,true_tail_mm,"
           "true_length_mm,fix_taut_mm,fix_tail_mm,fix_angle_deg,localize_note,model_err_mean_mm,model_err_max_mm,"
           "truth_covered,tracking_reason,mask_distance_px,mask_support,trace_agreement,traced,fix_to_true_wound_mm,"
           "true_needle_side_taut,cmd_x,cmd_y,cmd_z,commands_sent,holds_sent,kinematic_tail_mm,model_tail_mm,on_surface_mm";
}

namespace {

bool terminal(tail::State s) noexcept { return s == tail::State::done || s == tail::State::aborted; }

/// The operator's side of a session and its end, the same for both drivers:
/// the start, the console's commands, the progress lines and the decision
/// to stop. It sees the machine only through a MachineStatus (read directly
/// between lockstep ticks, published by the perception group in real time).
class SessionOperator {
public:
    SessionOperator(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup, SessionEnd& end, bool realtime)
        : box_(box), hooks_(hooks), setup_(setup), end_(end), console_(setup.console),
          interactive_(console_ && console_->interactive()), progress_(setup.progress), realtime_(realtime) {}

    bool interactive() const noexcept { return interactive_; }

    /// Before the first tick: the held run's, --start's or the console's first words.
    void begin() {
        if (setup_.held) {
            // Nothing below hands a start over: the arm stays disabled, the machine idle.
            if (interactive_)
                say("held: the run marker is in place, so no start is taken (q quits)");
            else if (console_)
                say("held: the run marker is in place, so no start is taken; commands on stdin are refused");
        } else if (setup_.start_at_once) {
            give_start(0);
            box_.task().command(tail::OperatorCommand::start);
            handed();
            if (interactive_) say("started on the command line (--start); p pause, r resume, x stop, R reset, q quit");
        } else if (interactive_) {
            say("press s to start the task (p pause, r resume, x stop, R reset, q quit)");
        } else if (console_) {
            say("waiting for 'start' on stdin (a command a line: start, pause, resume, stop, reset, quit; "
                "'@SECONDS command' applies at that simulated time)");
        }
    }

    /// The limit runs from the operator's start. Before it, a scripted run
    /// waits at most as long; an operator at a terminal as long as they
    /// like, unless the run is held: then no start can come.
    bool limit_reached(std::int64_t since) {
        const auto max_ns = static_cast<std::int64_t>(setup_.max_seconds * 1e9);
        if (start_given_ns_ >= 0 ? since - start_given_ns_ >= max_ns : (!interactive_ || setup_.held) && since >= max_ns) {
            end_.ended_because = start_given_ns_ >= 0 ? "the time limit" : "no operator start within the time limit";
            return true;
        }
        return false;
    }

    /// The console's due commands, handed to the task one at a time.
    void take_commands(std::int64_t since, tail::State state) {
        if (!console_) return;
        report_reset(since);
        console_->poll();
        if (console_->interrupted() && !quitting_) {
            quitting_ = end_.operator_quit = true;
            if (!terminal(state) && state != tail::State::idle) {
                box_.task().command(tail::OperatorCommand::stop);
                handed();
            }
            say("interrupted: the task stops and the run ends");
        }
        op::Request r;
        if (!quitting_ && setup_.held && console_->due(since, r) && r != op::Request::quit) {
            // Held: only a quit is taken; the machine never leaves idle.
            console_->pop();
            if (progress_)
                std::fprintf(progress_, "  %6.2f s  operator: %s refused: the run is held\n",
                             static_cast<double>(since) * 1e-9, op::to_string(r));
        } else if (!quitting_ && console_->due(since, r)) {
            const tail::OperatorCommand c = command_of(r);
            const bool idle_or_done = state == tail::State::idle || terminal(state);
            if (r == op::Request::quit && idle_or_done) {
                console_->pop();
                quitting_ = end_.operator_quit = true;
            } else if (r == op::Request::start && state == tail::State::idle && box_.supervisor().stopped()) {
                // No start into a latched stop: the arm stays as the stop's
                // reaction left it until the operator's reset is taken.
                console_->pop();
                if (progress_)
                    std::fprintf(progress_, "  %6.2f s  operator: start refused: the safety stop is latched (%s); R resets it once its cause is gone\n",
                                 static_cast<double>(since) * 1e-9, rt::to_string(box_.supervisor().latched().fault));
            } else if (box_.task().try_command(c)) {
                console_->pop();
                handed();
                if (r == op::Request::reset && box_.supervisor().stopped()) {
                    // The supervisor's reset too: the fast group takes it at
                    // its next cycle, with its preconditions (docs/safety.md).
                    reset_served_ = box_.supervisor().reset_outcome().served;
                    box_.supervisor().request_reset();
                    reset_pending_ = true;
                }
                if (r == op::Request::start && state == tail::State::idle) give_start(since);
                if (r == op::Request::quit) quitting_ = end_.operator_quit = true;
                if (progress_)
                    std::fprintf(progress_, "  %6.2f s  operator: %s\n", static_cast<double>(since) * 1e-9, op::to_string(r));
            }
            // else: the task has not taken the last command yet; this one waits.
        }
    }

    /// The supervisor's answer to the operator's reset, once the fast group gave it.
    void report_reset(std::int64_t since) {
        if (!reset_pending_) return;
        const rt::SafetySupervisor::ResetOutcome o = box_.supervisor().reset_outcome();
        if (o.served == reset_served_) return;
        reset_pending_ = false;
        if (progress_)
            std::fprintf(progress_, "  %6.2f s  operator: safety stop %s\n", static_cast<double>(since) * 1e-9,
                         o.refused ? o.refused : "reset: s starts the task again");
    }

    /// The operator's quit, once the arm stands.
    bool quit_done(hal::Timestamp t, const MachineStatus& m) {
        if (quitting_ && (m.state == tail::State::idle || terminal(m.state)) &&
            (m.state == tail::State::idle || m.finished_at_ns + 500'000'000 <= t.ns)) {
            end_.ended_because = "the operator's quit";
            return true;
        }
        return false;
    }

    /// A progress line when `due` (a simulated second) or at a state change.
    void progress_line(std::int64_t since, bool due, const MachineStatus& m) {
        if (!progress_ || !(due || m.state != last_logged_)) return;
        const BoardTruth truth = hooks_.truth(nullptr);
        const bool waiting = m.state == tail::State::idle;
        std::fprintf(progress_, "  %6.2f s  %-9s  tail %s  pulled %5.1f mm  frames %llu  slips %llu%s\n",
                     static_cast<double>(since) * 1e-9,
                     waiting ? (setup_.held ? "held, no start taken" : "waiting for operator start") : tail::to_string(m.state),
                     m.estimate_valid ? fmt("%5.1f mm", m.tail_mm).c_str() : "   --   ", m.pulled_mm,
                     static_cast<unsigned long long>(m.activations), static_cast<unsigned long long>(m.perception_slips),
                     std::isfinite(truth.true_tail_mm) ? fmt("  true tail %.1f mm", truth.true_tail_mm).c_str() : "");
        if (interactive_ || realtime_) std::fflush(progress_);
        last_logged_ = m.state;
    }

    /// The end of the task (and 0.5 s more so the arm stands still on its
    /// last command), or an idle machine that no command can reach any more.
    bool end_reached(hal::Timestamp t, const MachineStatus& m) {
        // Whether the operator may still send something: a terminal that is
        // open, or a script's commands not yet due.
        const bool operator_may_act = console_ && ((interactive_ && !console_->closed()) || console_->pending());
        if (terminal(m.state)) {
            if (m.finished_at_ns + 500'000'000 <= t.ns && !operator_may_act) {
                end_.ended_because = std::string("the task ") + tail::to_string(m.state);
                return true;
            }
            if (interactive_ && !said_terminal_ && !quitting_) {
                say("R resets the task (then s starts it again), q quits");
                said_terminal_ = true;
            }
        } else {
            said_terminal_ = false;
        }
        if (m.state == tail::State::idle) {
            if (!idle_) idle_since_ = t;
            idle_ = true;
            // Idle, and nothing more can come: never started, or reset. In
            // real time a command handed over may not have reached the
            // published status yet: it is still under way.
            if (!operator_may_act && (!console_ || console_->closed()) && t.ns - idle_since_.ns >= 500'000'000 &&
                !in_flight(m)) {
                end_.ended_because =
                    end_.started ? "the operator's reset, and no start after it" : "the operator's input ended without a start";
                return true;
            }
        } else {
            idle_ = false;
        }
        return false;
    }

private:
    void say(const char* text) {
        if (progress_) std::fprintf(progress_, "operator: %s\n", text);
        if (progress_) std::fflush(progress_);
    }
    void give_start(std::int64_t at_ns) {
        // The arm is powered at the operator's start, never before.
        const std::optional<bool> board_view = hooks_.arm_enabled();
        const bool enabled =
            board_view ? *board_view : box_.fast().last_state.operating_state == hal::OperatingState::enabled;
        // Through the fast group, which owns the link and asks the
        // supervisor (it was called here, on the session's thread, beside
        // the fast group's own calls on the link in real time).
        if (!enabled) box_.supervisor().request_enable();
        if (start_given_ns_ < 0) start_given_ns_ = at_ns;
        end_.started = true;
    }
    /// A command went to the task: in real time, its effect is certainly in
    /// the published status two machine steps after the newest one now (the
    /// step under way may have read the slot before the command was in it).
    void handed() {
        if (!realtime_) return;
        MachineStatus now;
        handed_at_ = box_.published_status(now) ? now.published : 0;
        handed_any_ = true;
    }
    bool reset_pending_ = false;
    std::uint32_t reset_served_ = 0;
    bool in_flight(const MachineStatus& m) const noexcept { return handed_any_ && m.published < handed_at_ + 2; }

    ControlBox& box_;
    SessionHooks& hooks_;
    const SessionSetup& setup_;
    SessionEnd& end_;
    op::OperatorConsole* console_;
    bool interactive_;
    std::FILE* progress_;
    bool realtime_;
    std::int64_t start_given_ns_ = -1; // when the operator's start was handed to the task
    bool quitting_ = false;            // the operator asked to quit: end once the arm stands
    tail::State last_logged_ = tail::State::idle;
    bool said_terminal_ = false;
    bool idle_ = false;
    hal::Timestamp idle_since_{};
    bool handed_any_ = false;
    std::uint64_t handed_at_ = 0;
};

} // namespace

SessionEnd run_session(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup) {
    SessionEnd end;
    hal::LockstepClock& clock = *box.board().lockstep;
    hal::RobotLink& link = *box.board().link;
    tail::TailShorteningMachine& machine = box.machine();
    perception::PerceptionTask& perception = box.perception();
    SessionOperator op(box, hooks, setup, end, false);

    const hal::Timestamp start = clock.now();
    end.loop_start = start;
    bool recording = setup.recording != nullptr;
    op.begin();

    if (setup.run_log) std::fprintf(setup.run_log, "%s\n", run_log_header());
    static tail::ModelSamples log_samples; // the run log's model length (off the loop's path)
    timespec wall_start{};
    ::clock_gettime(CLOCK_MONOTONIC, &wall_start);
    for (std::uint64_t k = 0;; ++k) {
        const hal::Timestamp t = start + static_cast<std::int64_t>(k) * kTickNs;
        const std::int64_t since = t.ns - start.ns;
        if (op.limit_reached(since)) break;
        if (op.interactive()) pace(wall_start, since);
        op.take_commands(since, machine.state());
        if (op.quit_done(t, box.status_now())) break;

        if (!hooks.before_tick(k, t, end.failure)) break;
        const diag::AllocCounterScope cycle_heap;
        const Status ticked = box.tick();
        const std::uint64_t allocations = cycle_heap.process_allocations();
        end.cycle_heap_allocations += allocations;
        if (allocations > 0 && end.first_allocating_tick_ns < 0) end.first_allocating_tick_ns = since;
        if (!ticked) {
            end.failure = std::string("loop: ") + ticked.error().reason;
            break;
        }
        hooks.after_tick(t);
        if (recording) {
            std::string why;
            if (!setup.recording->drain(why)) {
                end.record_error = why;
                recording = false;
                if (setup.progress) std::fprintf(setup.progress, "recording stopped: %s\n", why.c_str());
            }
        }

        const bool perception_tick = k % static_cast<std::uint64_t>(box.period_ms()) == 0;
        if (setup.run_log && perception_tick) {
            const hal::Pose p = link.measured_cp().pose;
            const tail::TailEstimate& e = machine.estimate();
            // Free text (localize_note, tracking_reason) is quoted: it holds commas.
            double model_length = std::nan("");
            const tail::ModelSamples* samples = nullptr;
            if (perception.has_model()) {
                tail::sample_model(perception.model().curve, box.board().T_world_left, log_samples);
                model_length = log_samples.length;
                samples = &log_samples;
            }
            const BoardTruth truth = hooks.truth(samples);
            const track::TrackingReport& rep = perception.last_report();
            const bool commanding = box.follower().active();
            const Eigen::Vector3d cmd = box.follower().commanded();
            std::fprintf(setup.run_log,
                         "%.3f,%s,%.2f,%.2f,%.2f,%.2f,%.2f,%llu,%.2f,%s,%.2f,%.2f,%.1f,%.1f,%.1f,\"%s\",%.2f,%.2f,%.3f,\"%s\","
                         "%.2f,%.3f,%.3f,%d,%.1f,%.3f,%.2f,%.2f,%.2f,%llu,%llu,%.2f,%.2f,%.2f\n",
                         static_cast<double>(since) * 1e-9, tail::to_string(machine.state()),
                         e.valid ? e.tail_mm : std::nan(""), e.pulled_mm, p.position.x(), p.position.y(), p.position.z(),
                         static_cast<unsigned long long>(perception.counters().models_delivered), model_length,
                         track::to_string(rep.state), truth.true_tail_mm, truth.true_length_mm,
                         machine.last_fix().taut_mm, machine.last_fix().tail_mm,
                         machine.last_fix().angle_rad * 180.0 / M_PI, machine.localize_note(), truth.model_err_mean_mm,
                         truth.model_err_max_mm, truth.truth_covered, rep.reason.data(), rep.mean_mask_distance_px,
                         rep.mask_support, rep.trace_agreement, rep.traced ? 1 : 0, truth.fix_to_true_wound_mm,
                         truth.true_needle_side_taut, commanding ? cmd.x() : std::nan(""),
                         commanding ? cmd.y() : std::nan(""), commanding ? cmd.z() : std::nan(""),
                         static_cast<unsigned long long>(box.fast().sent),
                         static_cast<unsigned long long>(box.fast().held), e.kinematic_mm, e.model_mm, e.on_surface_mm);
        }
        const MachineStatus m = box.status_now();
        op.progress_line(since, k % 1000 == 0, m);

        std::string why;
        if (hooks.exhausted(why)) {
            end.ended_because = why;
            break;
        }
        if (op.end_reached(t, m)) break;
    }
    if (recording) {
        std::string why;
        if (!setup.recording->drain(why)) end.record_error = why;
    }
    return end;
}

SessionEnd run_realtime_session(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup,
                                const RealtimeSetup& realtime, RealtimeFigures& figures) {
    SessionEnd end;
    if (setup.run_log || setup.recording) {
        end.failure = "the run log and the recording are written between lockstep ticks: not in real time";
        return end;
    }
    hal::Clock& clock = *box.board().clock;
    SessionOperator op(box, hooks, setup, end, true);
    const hal::Timestamp start = clock.now();
    end.loop_start = start;
    op.begin(); // --start's command waits in the task's slot for its first run

    // Heap allocations of the loop's threads (and the board's, e.g. the
    // simulated world's): the process's count while they run, less this
    // thread's own (its progress lines and the operator's console).
    if (Status s = box.start(); !s) {
        end.failure = std::string("loop: ") + s.error().reason;
        return end;
    }
    const std::uint64_t process0 = diag::process_allocation_count();
    const std::uint64_t mine0 = diag::thread_allocation_count();
    std::uint64_t allocations_seen = 0;

    // The perception rate while tracking: from the first model to the end of the task.
    std::int64_t first_model_ns = -1, last_model_ns = -1;
    std::uint64_t first_models = 0, last_models = 0;
    std::int64_t last_second = -1;
    for (std::int64_t i = 1;; ++i) {
        (void)clock.sleep_until(start + i * realtime.poll_ns);
        const hal::Timestamp t = clock.now();
        const std::int64_t since = t.ns - start.ns;
        MachineStatus m;
        if (!box.published_status(m)) m = MachineStatus{};
        if (m.models_delivered > 0 && !(m.state == tail::State::done || m.state == tail::State::aborted)) {
            if (first_model_ns < 0) {
                first_model_ns = since;
                first_models = m.models_delivered;
            }
            last_model_ns = since;
            last_models = m.models_delivered;
        }
        const std::uint64_t allocations =
            (diag::process_allocation_count() - process0) - (diag::thread_allocation_count() - mine0);
        if (allocations > allocations_seen && end.first_allocating_tick_ns < 0) end.first_allocating_tick_ns = since;
        allocations_seen = allocations;

        if (op.limit_reached(since)) break;
        op.take_commands(since, m.state);
        if (op.quit_done(t, m)) break;
        if (!hooks.before_tick(static_cast<std::uint64_t>(i), t, end.failure)) break;
        const std::int64_t second = since / 1'000'000'000;
        op.progress_line(since, second != last_second, m);
        last_second = second;
        std::string why;
        if (hooks.exhausted(why)) {
            end.ended_because = why;
            break;
        }
        if (op.end_reached(t, m)) break;
    }
    end.cycle_heap_allocations =
        (diag::process_allocation_count() - process0) - (diag::thread_allocation_count() - mine0);
    const hal::Timestamp stopped = clock.now();
    box.stop();

    const rt::FixedRateLoop& loop = box.loop();
    figures.wall_s = static_cast<double>(stopped - start) * 1e-9;
    const rt::GroupStats& fast = loop.group_stats(0);
    const rt::GroupStats& pg = loop.group_stats(1);
    figures.fast_activations = fast.activations;
    figures.fast_slips = fast.slips;
    figures.fast_wake_latency = fast.wake_latency;
    figures.fast_duration = fast.duration;
    figures.perception_activations = pg.activations;
    figures.perception_slips = pg.slips;
    figures.perception_duration = pg.duration;
    figures.models_delivered = box.perception().counters().models_delivered;
    if (last_model_ns > first_model_ns && last_models > first_models)
        figures.models_per_s_tracking =
            static_cast<double>(last_models - first_models) / (static_cast<double>(last_model_ns - first_model_ns) * 1e-9);
    figures.tasks.clear();
    for (int k = 0; k < loop.task_count(); ++k) {
        const rt::TaskStats& ts = loop.task_stats(k);
        figures.tasks.push_back({loop.task_spec(k).name, ts.runs, ts.overruns, loop.task_spec(k).budget_ns, ts.duration.max_ns});
    }
    figures.warnings = loop.warnings();
    return end;
}

} // namespace sb::app
