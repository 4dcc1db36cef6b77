// The control box's loop for every board, and the session driver; see control_box.hpp.
#include "control_box.hpp"

#include <time.h>

#include <algorithm>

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

bool terminal(tail::State s) noexcept { return s == tail::State::done || s == tail::State::aborted; }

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
    pc.full_batches_per_activation = settings.full_batches;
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
    if (auto s = board.watchdog->arm(100'000'000); !s) {
        why = s.error().reason;
        return nullptr;
    }
    if (auto s = board.camera->start(); !s) {
        why = s.error().reason;
        return nullptr;
    }

    b->groups_[0] = {"fast", 1, 0, -1};
    b->groups_[1] = {"perception", settings.period_ms, 0, -1};
    b->tasks_[0] = {"link", 0, 300'000};
    b->tasks_[1] = {"command", 0, 200'000};
    b->tasks_[2] = {"supervise", 0, 200'000};
    b->tasks_[3] = {"perception", 1, period_ns - 2 * kTickNs};
    b->tasks_[4] = {"tailshorten", 1, kTickNs};
    rt::Task* task_ptrs[] = {b->link_task_.get(), b->command_task_.get(), b->supervise_task_.get(),
                             b->perception_slot_.get(), b->task_.get()};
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

const char* run_log_header() {
    return "t_s,state,tail_estimate_mm,pulled_mm,arm_x,arm_y,arm_z,models,model_length_mm,tracking,true_tail_mm,"
           "true_length_mm,fix_taut_mm,fix_tail_mm,fix_angle_deg,localize_note,model_err_mean_mm,model_err_max_mm,"
           "truth_covered,tracking_reason,mask_distance_px,mask_support,trace_agreement,traced,fix_to_true_wound_mm,"
           "true_needle_side_taut,cmd_x,cmd_y,cmd_z,commands_sent,holds_sent";
}

SessionEnd run_session(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup) {
    SessionEnd end;
    hal::LockstepClock& clock = *box.board().clock;
    hal::RobotLink& link = *box.board().link;
    tail::TailShorteningMachine& machine = box.machine();
    perception::PerceptionTask& perception = box.perception();
    op::OperatorConsole* console = setup.console;
    const bool interactive = console && console->interactive();
    std::FILE* const progress = setup.progress;

    const hal::Timestamp start = clock.now();
    end.loop_start = start;
    const auto max_ns = static_cast<std::int64_t>(setup.max_seconds * 1e9);
    std::int64_t start_given_ns = -1; // when the operator's start was handed to the task
    bool quitting = false;            // the operator asked to quit: end once the arm stands
    bool recording = setup.recording != nullptr;
    const auto say = [&](const char* text) {
        if (progress) std::fprintf(progress, "operator: %s\n", text);
        if (progress) std::fflush(progress);
    };
    const auto give_start = [&](std::int64_t at_ns) {
        // The arm is powered at the operator's start, never before.
        if (box.fast().last_state.operating_state != hal::OperatingState::enabled) (void)link.enable();
        if (start_given_ns < 0) start_given_ns = at_ns;
        end.started = true;
    };
    if (setup.held) {
        // Nothing below hands a start over: the arm stays disabled, the machine idle.
        if (interactive)
            say("held: the run marker is in place, so no start is taken (q quits)");
        else if (console)
            say("held: the run marker is in place, so no start is taken; commands on stdin are refused");
    } else if (setup.start_at_once) {
        give_start(0);
        box.task().command(tail::OperatorCommand::start);
        if (interactive) say("started on the command line (--start); p pause, r resume, x stop, R reset, q quit");
    } else if (interactive) {
        say("press s to start the task (p pause, r resume, x stop, R reset, q quit)");
    } else if (console) {
        say("waiting for 'start' on stdin (a command a line: start, pause, resume, stop, reset, quit; "
            "'@SECONDS command' applies at that simulated time)");
    }

    if (setup.run_log) std::fprintf(setup.run_log, "%s\n", run_log_header());
    static tail::ModelSamples log_samples; // the run log's model length (off the loop's path)
    timespec wall_start{};
    ::clock_gettime(CLOCK_MONOTONIC, &wall_start);
    tail::State last_logged = tail::State::idle;
    bool said_terminal = false;
    bool idle = false;
    hal::Timestamp idle_since{};
    for (std::uint64_t k = 0;; ++k) {
        const hal::Timestamp t = start + static_cast<std::int64_t>(k) * kTickNs;
        const std::int64_t since = t.ns - start.ns;
        // The limit runs from the operator's start. Before it, a scripted
        // run waits at most as long; an operator at a terminal as long as
        // they like, unless the run is held: then no start can come.
        if (start_given_ns >= 0 ? since - start_given_ns >= max_ns : (!interactive || setup.held) && since >= max_ns) {
            end.ended_because = start_given_ns >= 0 ? "the time limit" : "no operator start within the time limit";
            break;
        }
        if (interactive) pace(wall_start, since);
        if (console) {
            console->poll();
            if (console->interrupted() && !quitting) {
                quitting = end.operator_quit = true;
                if (!terminal(machine.state()) && machine.state() != tail::State::idle)
                    box.task().command(tail::OperatorCommand::stop);
                say("interrupted: the task stops and the run ends");
            }
            op::Request r;
            if (!quitting && setup.held && console->due(since, r) && r != op::Request::quit) {
                // Held: only a quit is taken; the machine never leaves idle.
                console->pop();
                if (progress)
                    std::fprintf(progress, "  %6.2f s  operator: %s refused: the run is held\n",
                                 static_cast<double>(since) * 1e-9, op::to_string(r));
            } else if (!quitting && console->due(since, r)) {
                const tail::OperatorCommand c = command_of(r);
                const bool idle_or_done = machine.state() == tail::State::idle || terminal(machine.state());
                if (r == op::Request::quit && idle_or_done) {
                    console->pop();
                    quitting = end.operator_quit = true;
                } else if (box.task().try_command(c)) {
                    console->pop();
                    if (r == op::Request::start && machine.state() == tail::State::idle) give_start(since);
                    if (r == op::Request::quit) quitting = end.operator_quit = true;
                    if (progress)
                        std::fprintf(progress, "  %6.2f s  operator: %s\n", static_cast<double>(since) * 1e-9,
                                     op::to_string(r));
                }
                // else: the task has not taken the last command yet; this one waits.
            }
        }
        if (quitting && (machine.state() == tail::State::idle || terminal(machine.state())) &&
            (machine.state() == tail::State::idle || machine.finished_at().ns + 500'000'000 <= t.ns)) {
            end.ended_because = "the operator's quit";
            break;
        }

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
                if (progress) std::fprintf(progress, "recording stopped: %s\n", why.c_str());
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
                         "%.2f,%.3f,%.3f,%d,%.1f,%.3f,%.2f,%.2f,%.2f,%llu,%llu\n",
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
                         static_cast<unsigned long long>(box.fast().held));
        }
        if (progress && (k % 1000 == 0 || machine.state() != last_logged)) {
            const tail::TailEstimate& e = machine.estimate();
            const rt::GroupStats& pg = box.loop().group_stats(1);
            const BoardTruth truth = hooks.truth(nullptr);
            const bool waiting = machine.state() == tail::State::idle;
            std::fprintf(progress, "  %6.2f s  %-9s  tail %s  pulled %5.1f mm  frames %llu  slips %llu%s\n",
                         static_cast<double>(since) * 1e-9,
                         waiting ? (setup.held ? "held, no start taken" : "waiting for operator start")
                                 : tail::to_string(machine.state()),
                         e.valid ? fmt("%5.1f mm", e.tail_mm).c_str() : "   --   ", e.pulled_mm,
                         static_cast<unsigned long long>(perception.counters().activations),
                         static_cast<unsigned long long>(pg.slips),
                         std::isfinite(truth.true_tail_mm) ? fmt("  true tail %.1f mm", truth.true_tail_mm).c_str() : "");
            if (interactive) std::fflush(progress);
            last_logged = machine.state();
        }

        std::string why;
        if (hooks.exhausted(why)) {
            end.ended_because = why;
            break;
        }
        // Whether the operator may still send something: a terminal that is
        // open, or a script's commands not yet due.
        const bool operator_may_act = console && ((interactive && !console->closed()) || console->pending());
        if (terminal(machine.state())) {
            // A few more ticks so the arm stands still on the last command.
            if (machine.finished_at().ns + 500'000'000 <= t.ns && !operator_may_act) {
                end.ended_because = std::string("the task ") + tail::to_string(machine.state());
                break;
            }
            if (interactive && !said_terminal && !quitting) {
                say("R resets the task (then s starts it again), q quits");
                said_terminal = true;
            }
        } else {
            said_terminal = false;
        }
        if (machine.state() == tail::State::idle) {
            if (!idle) idle_since = t;
            idle = true;
            // Idle, and nothing more can come: never started, or reset.
            if (!operator_may_act && (!console || console->closed()) && t.ns - idle_since.ns >= 500'000'000) {
                end.ended_because =
                    end.started ? "the operator's reset, and no start after it" : "the operator's input ended without a start";
                break;
            }
        } else {
            idle = false;
        }
    }
    if (recording) {
        std::string why;
        if (!setup.recording->drain(why)) end.record_error = why;
    }
    return end;
}

} // namespace sb::app
