// The fault-injection suite of the safety supervisor (docs/safety.md): the
// fast group (link, command, supervision) and a perception group run in
// lockstep at 1 kHz against the fake link and watchdog; each injected fault
// must latch the safe stop with its reason within its deadline, the stop's
// reaction (the hold streamed, the controller's hold, disable) must reach the
// link, and only the operator's reset, with its preconditions met, clears
// the latch.
#include <catch2/catch.hpp>

#include <memory>
#include <string>

#include "suturebox/hal/fakes.hpp"
#include "suturebox/runtime/fast_group.hpp"

using sb::hal::LockstepClock;
using sb::hal::Timestamp;
using sb::rt::Fault;

namespace {

constexpr std::int64_t kMs = 1'000'000;

/// Goals along x at a steady 10 mm/s (0.01 mm per 1 ms tick).
struct SteadyGoals final : sb::rt::CommandSource {
    double speed_mm_per_s = 10.0;
    double jump_mm = 0.0; ///< added to the next goal only
    Eigen::Vector3d start{0.0, 0.0, 100.0};
    bool goal(Timestamp now, sb::hal::Pose& out) noexcept override {
        out.position = start + Eigen::Vector3d(speed_mm_per_s * now.ns * 1e-9 + jump_mm, 0.0, 0.0);
        jump_mm = 0.0;
        return true;
    }
};

/// Perception: delivers a model every activation unless told not to; can
/// stall (advance the clock) or fail.
struct FakePerception final : sb::rt::Task {
    sb::rt::SafetySupervisor* supervisor = nullptr;
    LockstepClock* clock = nullptr;
    bool deliver = true;
    bool fail_next = false;
    sb::Status run(const sb::rt::CycleContext& c) noexcept override {
        clock->advance(300'000); // fits in the tick after the fast group's work: no slips in lockstep
        if (fail_next) {
            fail_next = false;
            return sb::fail(sb::Errc::not_converged, "injected: no thread model");
        }
        if (deliver) supervisor->perception_delivered(c.woke);
        return {};
    }
};

/// A fast-group task that costs simulated time, to inject stalls.
struct Stall final : sb::rt::Task {
    LockstepClock* clock = nullptr;
    std::int64_t next_ns = 0;   ///< the next run costs this
    std::int64_t every_ns = 0;  ///< every run costs this
    sb::Status run(const sb::rt::CycleContext&) noexcept override {
        clock->advance(next_ns + every_ns);
        next_ns = 0;
        return {};
    }
};

struct Rig {
    LockstepClock clock{Timestamp{0}};
    sb::hal::FakeRobotLink link;
    sb::hal::FakeWatchdog watchdog;
    SteadyGoals goals;
    sb::rt::SafetyLimits limits;
    std::unique_ptr<sb::rt::SafetySupervisor> supervisor;
    sb::rt::FastGroupContext context;
    std::unique_ptr<sb::rt::LinkTask> link_task;
    std::unique_ptr<sb::rt::CommandTask> command_task;
    std::unique_ptr<sb::rt::SuperviseTask> supervise_task;
    Stall stall;
    FakePerception perception;
    std::unique_ptr<sb::rt::FixedRateLoop> loop;

    Rig() {
        limits.checkpoints = sb::rt::kFastCheckpoints;
        limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, 50), Eigen::Vector3d(50, 50, 150));
        limits.max_speed = 50.0; // mm/s
        limits.max_step = 0.5;   // mm per command
        supervisor = std::make_unique<sb::rt::SafetySupervisor>(limits);
        context = {&clock, &link, supervisor.get(), &watchdog, &goals};
        link_task = std::make_unique<sb::rt::LinkTask>(context);
        command_task = std::make_unique<sb::rt::CommandTask>(context);
        supervise_task = std::make_unique<sb::rt::SuperviseTask>(context);
        stall.clock = &clock;
        perception.supervisor = supervisor.get();
        perception.clock = &clock;
        static const sb::rt::RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", 33, 0, -1}};
        static const sb::rt::TaskSpec tasks[] = {{"link", 0, 200'000},
                                                 {"stall", 0, 200'000},
                                                 {"command", 0, 200'000},
                                                 {"supervise", 0, 200'000},
                                                 {"perception", 1, 25 * kMs}};
        sb::rt::ScheduleSpec spec;
        spec.tick_ns = kMs;
        spec.groups = groups;
        spec.tasks = tasks;
        sb::rt::Task* list[] = {link_task.get(), &stall, command_task.get(), supervise_task.get(), &perception};
        sb::rt::ScheduleProblem problem;
        auto made = sb::rt::FixedRateLoop::create(spec, list, supervisor.get(), problem);
        REQUIRE(made.has_value());
        loop = std::move(*made);
        REQUIRE(watchdog.arm(100 * kMs));
        REQUIRE(link.enable());
        link.measured.position = goals.start;
        supervisor->require_perception(true, clock.now());
    }
    void run(std::uint64_t ticks) { REQUIRE(loop->run_lockstep(clock, ticks)); }
    std::int64_t latched_after_ns(std::int64_t injected_ns) const { return supervisor->latched().at.ns - injected_ns; }
};

} // namespace

TEST_CASE("safety: a nominal run latches nothing, commands every cycle and kicks the watchdog every cycle") {
    Rig rig;
    rig.run(2000);
    CHECK_FALSE(rig.supervisor->stopped());
    CHECK(rig.context.sent == 2000);
    CHECK(rig.context.kicks == 2000);
    CHECK(rig.link.heartbeats == 2000);
    CHECK_FALSE(rig.watchdog.has_tripped());
}

TEST_CASE("safety: a silent arm latches the stop within its heartbeat timeout and is disabled, never held, with the host heartbeat withheld") {
    Rig rig;
    rig.run(100);
    rig.link.measured.position = Eigen::Vector3d(1.0, 2.0, 100.0);
    rig.run(1); // the last measurement before the arm goes silent
    const std::int64_t injected = rig.clock.now().ns;
    rig.link.silent = true;
    rig.run(100);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_heartbeat_lost);
    // The last message came with tick 100's poll; tick 121 is the first at
    // which it is more than 20 ms old.
    CHECK(rig.latched_after_ns(injected) == rig.limits.arm_heartbeat_timeout_ns + kMs);
    // A hold streamed to an arm nobody hears does nothing, or drives it back
    // to a pose it has left: it is disabled, in the latching cycle, and
    // asked again until it reports DISABLED (a silent arm never does).
    CHECK(rig.context.held == 0);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
    const std::uint64_t cycles_stopped = static_cast<std::uint64_t>((rig.clock.now().ns - rig.supervisor->latched().at.ns) / kMs) + 1;
    CHECK(rig.link.disables == (cycles_stopped + 19) / 20); // every 20 ms
    CHECK(rig.context.heartbeats_withheld == cycles_stopped);
    CHECK(rig.link.heartbeats + rig.context.heartbeats_withheld == rig.context.kicks);
    // Latched: the arm answering again changes nothing until the operator resets.
    rig.link.silent = false;
    rig.run(50);
    CHECK(rig.supervisor->stopped());
    REQUIRE(rig.supervisor->operator_reset(rig.clock.now()));
    REQUIRE(rig.link.enable()); // the operator's start powers the arm again
    rig.link.measured.position = rig.goals.start + Eigen::Vector3d(rig.goals.speed_mm_per_s * rig.clock.now().ns * 1e-9, 0, 0);
    rig.run(50);
    CHECK_FALSE(rig.supervisor->stopped());
}

TEST_CASE("safety: the arm reporting FAULT latches the stop in the same cycle") {
    Rig rig;
    rig.run(10);
    const std::int64_t injected = rig.clock.now().ns;
    rig.link.arm_fault = true;
    rig.run(1);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_fault_state);
    CHECK(rig.latched_after_ns(injected) <= kMs);
}

TEST_CASE("safety: perception that stops delivering latches the stop after its timeout") {
    Rig rig;
    rig.run(100);
    const std::int64_t injected = rig.clock.now().ns;
    rig.perception.deliver = false;
    rig.run(700);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::perception_timeout);
    CHECK(rig.latched_after_ns(injected) <= rig.limits.perception_timeout_ns + 33 * kMs + kMs);
    CHECK(rig.latched_after_ns(injected) >= rig.limits.perception_timeout_ns - 33 * kMs);
}

TEST_CASE("safety: a perception task error is latched through the loop") {
    Rig rig;
    rig.run(10);
    rig.perception.fail_next = true;
    rig.run(40);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::loop_task_error);
    CHECK(std::string(rig.supervisor->latched().detail) == "perception");
}

TEST_CASE("safety: every command is checked against the workspace, the step and the speed before it is sent") {
    Rig rig;
    rig.run(10);
    const auto sent_before = rig.context.sent;
    SECTION("a step too large") {
        rig.goals.jump_mm = 2.0;
        rig.run(1);
        CHECK(rig.supervisor->latched().fault == Fault::command_step_too_large);
    }
    SECTION("too fast") {
        rig.goals.speed_mm_per_s = 200.0; // 0.2 mm per ms: within the step, above 50 mm/s
        rig.goals.start.x() -= 190.0 * rig.clock.now().ns * 1e-9; // continuous at the switch
        rig.run(5);
        CHECK(rig.supervisor->latched().fault == Fault::command_too_fast);
    }
    SECTION("outside the workspace") {
        rig.goals.start = Eigen::Vector3d(0.0, 0.0, 170.0);
        rig.run(1);
        CHECK(rig.supervisor->latched().fault == Fault::command_outside_workspace);
    }
    SECTION("not finite") {
        rig.goals.start.x() = std::nan("");
        rig.run(1);
        CHECK(rig.supervisor->latched().fault == Fault::command_not_finite);
    }
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.context.refused == 1);
    CHECK(rig.context.sent == sent_before); // each fault latched on the first goal after the change, which was never sent
    const auto goal_after_stop = rig.link.last_goal.position;
    rig.run(10);
    CHECK(rig.link.last_goal.position == goal_after_stop); // holding, no new goals
}

TEST_CASE("safety: while a stop is latched every command is refused, and the first fault stays the one latched") {
    Rig rig;
    rig.run(10);
    rig.supervisor->latch(Fault::camera_fault, "injected", rig.clock.now());
    // A good goal, a step from the last one: refused because of the stop alone.
    sb::hal::Pose goal;
    goal.position = rig.link.last_goal.position + Eigen::Vector3d(0.01, 0.0, 0.0);
    CHECK_FALSE(rig.supervisor->check_command(goal, rig.clock.now() + kMs));
    CHECK(rig.supervisor->latched().fault == Fault::camera_fault);
    CHECK(std::string(rig.supervisor->latched().detail) == "injected");
    REQUIRE(rig.supervisor->operator_reset(rig.clock.now() + kMs));
    CHECK(rig.supervisor->check_command(goal, rig.clock.now() + kMs));
}

TEST_CASE("safety: a fast task that overruns every cycle reaches the leaky counter's limit") {
    Rig rig;
    rig.run(10);
    rig.stall.every_ns = 300'000; // over its 200 us budget, still inside the tick
    const std::int64_t injected = rig.clock.now().ns;
    rig.run(10);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::loop_overrun_limit);
    CHECK(std::string(rig.supervisor->latched().detail) == "stall");
    CHECK(rig.latched_after_ns(injected) <= 5 * kMs + kMs); // 5 overruns at +4 reach 20
}

TEST_CASE("safety: a stalled fast task trips the supervisor in that cycle and a hung loop stops kicking the watchdog") {
    Rig rig;
    rig.run(10);
    const auto kicks_before = rig.context.kicks;
    const std::int64_t injected = rig.clock.now().ns;
    SECTION("a 5 ms stall: the cycle's checkpoints come late") {
        rig.stall.next_ns = 5 * kMs;
        rig.run(1);
        REQUIRE(rig.supervisor->stopped());
        CHECK(rig.supervisor->latched().fault == Fault::checkpoint_late);
        CHECK(rig.latched_after_ns(injected) <= 6 * kMs);
        CHECK(rig.context.kicks == kicks_before); // that cycle did not kick
        const auto slips = rig.loop->group_stats(0).slips;
        // The stall ran tick 10 to 15 ms: ticks 11..14 are skipped when the
        // loop gets to them, tick 15 runs.
        rig.run(1);
        CHECK(rig.loop->group_stats(0).slips == slips + 4);
        const auto activations = rig.loop->group_stats(0).activations;
        rig.run(4); // ticks 12..15: only 15 runs
        CHECK(rig.loop->group_stats(0).activations == activations + 1);
        CHECK(rig.loop->group_stats(0).slips == slips + 4);
    }
    SECTION("a 2 s hang: nothing kicks the watchdog, which trips") {
        rig.stall.next_ns = 2000 * kMs;
        rig.run(1);
        rig.watchdog.check(rig.clock.now());
        CHECK(rig.watchdog.has_tripped());
        CHECK(rig.context.kicks == kicks_before);
    }
}

TEST_CASE("safety: checkpoints out of order latch the stop") {
    Rig rig;
    rig.run(10);
    rig.supervisor->begin_cycle(rig.clock.now());
    rig.supervisor->checkpoint(sb::rt::kCommandSent, rig.clock.now()); // skipped kLinkPolled
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::checkpoint_order);
    CHECK_FALSE(rig.supervisor->end_cycle(rig.clock.now()));
    CHECK_FALSE(rig.supervisor->watchdog_may_kick());
}

TEST_CASE("safety: the first fault is the one latched, and a persisting cause latches again after a reset") {
    Rig rig;
    rig.run(10);
    rig.link.arm_fault = true;
    rig.run(1);
    rig.link.silent = true;
    rig.run(50);
    CHECK(rig.supervisor->latched().fault == Fault::arm_fault_state);
    CHECK(rig.link.disables > 0); // the way out of FAULT is DISABLED
    rig.link.silent = false; // the arm answers again, but is still in FAULT
    rig.run(1);
    const auto refused = rig.supervisor->operator_reset(rig.clock.now());
    REQUIRE_FALSE(refused);
    CHECK(std::string(refused.error().reason) == "reset refused: the arm is in FAULT (disable it first)");
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_fault_state);
    // The controller leaves FAULT (its fault cleared, the disable applied):
    // the reset is taken, and a cause that comes back latches again.
    rig.link.arm_fault = false;
    REQUIRE(rig.link.disable());
    rig.run(1);
    REQUIRE(rig.supervisor->operator_reset(rig.clock.now()));
    CHECK_FALSE(rig.supervisor->stopped());
    rig.link.arm_fault = true;
    rig.run(1);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_fault_state);
}

TEST_CASE("safety: a bus-off link latches the stop in the same cycle") {
    Rig rig;
    rig.run(10);
    struct BusOffLink final : sb::hal::RobotLink {
        sb::hal::FakeRobotLink* inner;
        sb::LengthUnit units() const noexcept override { return inner->units(); }
        sb::Status open() override { return {}; }
        void close() noexcept override {}
        sb::hal::LinkState poll(Timestamp now) noexcept override {
            auto s = inner->poll(now);
            s.bus_off = true;
            return s;
        }
        sb::Status enable() noexcept override { return {}; }
        sb::Status disable() noexcept override { return {}; }
        sb::Status hold() noexcept override { return {}; }
        sb::Status servo_cp(const sb::hal::Pose& g) noexcept override { return inner->servo_cp(g); }
        sb::Status servo_jaw(double) noexcept override { return {}; }
        sb::hal::MeasuredPose measured_cp() const noexcept override { return inner->measured_cp(); }
        sb::Status heartbeat(Timestamp now) noexcept override { return inner->heartbeat(now); }
    } bus_off;
    bus_off.inner = &rig.link;
    rig.context.link = &bus_off;
    const std::int64_t injected = rig.clock.now().ns;
    rig.run(1);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::link_bus_off);
    CHECK(rig.latched_after_ns(injected) <= kMs);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
    CHECK(rig.context.held == 0);
    rig.context.link = &rig.link;
    // A link that went bus-off is not trusted with a hold even where the
    // bus is back by the time the reaction is chosen: the arm is disabled.
    sb::rt::SafetySupervisor s(rig.limits);
    sb::hal::LinkState state{};
    state.heard = true;
    state.operating_state = sb::hal::OperatingState::enabled;
    state.last_message_at = Timestamp{kMs};
    sb::hal::MeasuredPose pose{};
    pose.pose.position = rig.goals.start;
    pose.measured_at = Timestamp{kMs};
    pose.is_fresh = true;
    state.bus_off = true;
    s.observe_arm(state, pose, Timestamp{kMs});
    REQUIRE(s.latched().fault == Fault::link_bus_off);
    state.bus_off = false;
    state.last_message_at = pose.measured_at = Timestamp{2 * kMs};
    s.observe_arm(state, pose, Timestamp{2 * kMs});
    CHECK(s.stop_reaction(Timestamp{2 * kMs}) == sb::rt::StopReaction::disable);
}

TEST_CASE("safety: camera faults: a device fault at once, failed frames after more than the limit in a row") {
    Rig rig;
    rig.run(10);
    auto& s = *rig.supervisor;
    const Timestamp now = rig.clock.now();
    for (int i = 0; i < rig.limits.max_bad_frames; ++i) s.camera_frame(sb::hal::FrameStatus::timeout, now);
    CHECK_FALSE(s.stopped());
    s.camera_frame(sb::hal::FrameStatus::ok, now); // a good frame resets the count
    for (int i = 0; i < rig.limits.max_bad_frames; ++i) s.camera_frame(sb::hal::FrameStatus::corrupt, now);
    CHECK_FALSE(s.stopped());
    s.camera_frame(sb::hal::FrameStatus::dropped, now);
    REQUIRE(s.stopped());
    CHECK(s.latched().fault == Fault::camera_fault);
    REQUIRE(s.operator_reset(now));
    s.camera_frame(sb::hal::FrameStatus::device_fault, now);
    CHECK(s.latched().fault == Fault::camera_fault);
    CHECK(std::string(s.latched().detail) == "the camera reports a device fault");
}

TEST_CASE("safety: an arm that keeps answering while its pose stays frozen latches a stale pose, not a lost heartbeat") {
    Rig rig;
    rig.run(100);
    const Eigen::Vector3d last_reported = rig.link.measured.position;
    const std::int64_t frozen_at = rig.link.measured_cp().measured_at.ns; // tick 99's poll: 99 ms
    REQUIRE(frozen_at == 99 * kMs);
    rig.link.stale_pose = true;
    rig.link.measured.position += Eigen::Vector3d(3.0, 0.0, 0.0); // the arm moves on; nobody hears of it
    rig.run(rig.limits.arm_pose_timeout_ns / kMs - 2);
    CHECK_FALSE(rig.supervisor->stopped()); // within the timeout
    rig.run(4);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_pose_stale);
    // The first tick at which the pose is more than 30 ms old: tick 130.
    CHECK(rig.supervisor->latched().at.ns - frozen_at == rig.limits.arm_pose_timeout_ns + kMs);
    // No hold to a pose the arm has left (it moved on, nobody heard of it):
    // it is disabled. The last goal is the last command before the stop.
    CHECK(rig.context.held == 0);
    CHECK(rig.link.disables >= 1);
    CHECK(rig.link.last_goal.position.x() == Approx(0.01 * 129).margin(1e-9)); // tick 129's goal, 10 mm/s
    CHECK(rig.link.last_goal.position.x() != last_reported.x());
    // The arm was alive all along and every cycle closed; from the stop on
    // the host heartbeat is withheld.
    CHECK(rig.link.heartbeats + rig.context.heartbeats_withheld == rig.context.kicks);
    CHECK(rig.context.heartbeats_withheld > 0);
    // The reset is refused while the pose stays stale.
    const auto refused = rig.supervisor->operator_reset(rig.clock.now());
    REQUIRE_FALSE(refused);
    CHECK(std::string(refused.error().reason) == "reset refused: the arm's measured pose is stale");
}

TEST_CASE("safety: late messages within the heartbeat timeout are tolerated, later ones latch the lost heartbeat") {
    Rig rig;
    rig.link.message_delay_ns = 10 * kMs; // within both timeouts (20 ms, 30 ms)
    rig.run(1000);
    CHECK_FALSE(rig.supervisor->stopped());
    CHECK(rig.context.sent == 1000);
    CHECK(rig.context.refused == 0);
    // From here every message needs 40 ms. The last one to arrive was sent
    // at 989 ms (tick 999's poll, 10 ms late); the next one sent after it
    // arrives at 1029 ms. The first tick at which 989 ms is more than 20 ms
    // ago is 1010 ms, 11 ms after tick 999.
    const std::int64_t injected = rig.clock.now().ns;
    REQUIRE(injected == 999 * kMs);
    REQUIRE(rig.link.measured_cp().measured_at.ns == 989 * kMs);
    rig.link.message_delay_ns = 40 * kMs;
    rig.run(40);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::arm_heartbeat_lost);
    CHECK(rig.supervisor->latched().at.ns == 1010 * kMs);
}

TEST_CASE("safety: a link that refuses a command latches a task error of the command task, and the hold resumes once it accepts") {
    Rig rig;
    rig.run(100);
    const auto sent_before = rig.context.sent;
    rig.link.refuse_commands = true;
    const std::int64_t injected = rig.clock.now().ns;
    rig.run(1);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::loop_task_error);
    CHECK(std::string(rig.supervisor->latched().detail) == "command");
    CHECK(rig.supervisor->latched().at.ns - injected < kMs); // in the same cycle
    CHECK(rig.context.sent == sent_before); // the refused goal is not counted as sent
    const Eigen::Vector3d hold = rig.link.last_goal.position;
    rig.run(10);
    CHECK(rig.link.servo_refused == 11);
    CHECK(rig.context.held == 0); // nothing could be sent
    rig.link.refuse_commands = false;
    rig.run(5);
    CHECK(rig.context.held == 5);
    CHECK(rig.context.sent == sent_before);
    // The hold is the arm's last measured pose: the fake arm is where it was put.
    CHECK(rig.link.last_goal.position == rig.goals.start);
    // The last goal that went through: tick 99's, 99 ms at 10 mm/s along x.
    CHECK(hold.x() == Approx(0.99).margin(1e-12));
    CHECK(hold.z() == rig.goals.start.z());
}

TEST_CASE("safety: no command reaches the link before the arm has reported a measured pose") {
    Rig rig;
    rig.link.stale_pose = true; // the arm answers, but no pose has ever come
    rig.run(5);
    REQUIRE(rig.supervisor->stopped());
    CHECK(rig.supervisor->latched().fault == Fault::command_without_pose);
    CHECK(rig.supervisor->latched().at.ns == 0); // the first command, in the first cycle
    CHECK(rig.context.refused == 1);
    // No pose to hold at either: nothing at all was sent to the arm.
    CHECK(rig.link.servo_calls == 0);
    CHECK(rig.context.held == 0);
    CHECK_FALSE(rig.supervisor->has_hold_pose());
    // No pose to stream: the controller is asked to hold on its own, once.
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::controller_hold);
    CHECK(rig.link.holds == 1);
    // Nothing can go on without a pose: the reset is refused.
    const auto refused = rig.supervisor->operator_reset(rig.clock.now());
    REQUIRE_FALSE(refused);
    CHECK(std::string(refused.error().reason) == "reset refused: the arm has reported no measured pose");
    CHECK(rig.supervisor->stopped());
}

TEST_CASE("safety: without commands a pose that never comes is found stale, and the arm disabled") {
    Rig rig;
    rig.link.stale_pose = true;
    rig.context.commands = nullptr;
    rig.run(32);
    // The first tick more than 30 ms after the supervisor first looked at
    // the arm (0 ms).
    CHECK(rig.supervisor->latched().fault == Fault::arm_pose_stale);
    CHECK(rig.supervisor->latched().at.ns == 31 * kMs);
    CHECK(rig.link.servo_calls == 0);
    CHECK(rig.link.disables == 1);
    CHECK(rig.link.holds == 0);
}

TEST_CASE("safety: a stop with the arm trusted escalates: the hold streamed at the measured pose, then the controller's hold once, then disable until DISABLED") {
    Rig rig;
    rig.run(100);
    rig.supervisor->latch(Fault::camera_fault, "injected", rig.clock.now());
    // The next cycle (tick 100) chooses the reaction; its escalation counts from there.
    const std::int64_t hold_ticks = rig.limits.hold_stream_ns / kMs;
    rig.run(static_cast<std::uint64_t>(hold_ticks));
    // 1. The hold: streamed every cycle at the arm's measured pose, nothing else.
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::stream_hold);
    CHECK(rig.context.held == static_cast<std::uint64_t>(hold_ticks));
    CHECK(rig.link.last_goal.position == rig.goals.start);
    CHECK(rig.link.holds == 0);
    CHECK(rig.link.heartbeats == rig.context.kicks);
    // 2. hold_stream_ns after the stop's first cycle: the controller's hold,
    //    asked once; nothing streamed from then on.
    rig.run(1);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::controller_hold);
    CHECK(rig.link.holds == 1);
    const auto held = rig.context.held;
    rig.run(static_cast<std::uint64_t>((rig.limits.disable_after_ns - rig.limits.hold_stream_ns) / kMs) - 1);
    CHECK(rig.link.holds == 1);
    CHECK(rig.context.held == held);
    CHECK(rig.link.disables == 0);
    CHECK(rig.context.heartbeats_withheld == 0);
    // 3. disable_after_ns after the stop's first cycle: disabled, once the
    //    arm confirms no more requests; the host heartbeat withheld.
    rig.run(1);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
    CHECK(rig.link.disables == 1);
    rig.run(100);
    CHECK(rig.link.disables == 1); // the arm reported DISABLED after the request
    CHECK(rig.context.heartbeats_withheld == 101);
    CHECK(rig.context.held == held);
    CHECK(rig.supervisor->stopped());
}

TEST_CASE("safety: a held arm that stops answering is disabled at once, not held on to the end of the hold") {
    Rig rig;
    rig.run(100);
    rig.supervisor->latch(Fault::perception_timeout, "injected", rig.clock.now());
    rig.run(10);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::stream_hold);
    rig.link.silent = true;
    rig.run(static_cast<std::uint64_t>(rig.limits.arm_heartbeat_timeout_ns / kMs) + 1);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
    CHECK(rig.link.disables == 1);
    CHECK(rig.supervisor->latched().fault == Fault::perception_timeout); // the first fault stays the one latched
}

TEST_CASE("safety: a hold pose that fails the command's checks is never streamed: the controller holds on its own") {
    Rig rig;
    rig.run(100);
    SECTION("measured outside the workspace box") {
        rig.link.measured.position = Eigen::Vector3d(0.0, 0.0, 170.0);
        rig.run(1);
    }
    SECTION("measured, but older than the pose's timeout at the stop") {
        rig.supervisor = std::make_unique<sb::rt::SafetySupervisor>(rig.limits);
        sb::rt::SafetySupervisor& s = *rig.supervisor;
        sb::hal::MeasuredPose old{};
        old.pose.position = rig.goals.start;
        old.measured_at = Timestamp{0};
        old.is_fresh = true;
        sb::hal::LinkState alive{};
        alive.heard = true;
        alive.operating_state = sb::hal::OperatingState::enabled;
        alive.last_message_at = Timestamp{29 * kMs};
        s.observe_arm(alive, old, Timestamp{29 * kMs});
        s.latch(Fault::camera_fault, "injected", Timestamp{29 * kMs});
        CHECK(s.stop_reaction(Timestamp{31 * kMs}) == sb::rt::StopReaction::controller_hold);
        return;
    }
    SECTION("never measured, in a workspace that holds the origin (the default pose's place)") {
        sb::rt::SafetyLimits limits = rig.limits;
        limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 150));
        sb::rt::SafetySupervisor s(limits);
        sb::hal::LinkState alive{};
        alive.heard = true;
        alive.operating_state = sb::hal::OperatingState::enabled;
        alive.last_message_at = Timestamp{kMs};
        s.observe_arm(alive, sb::hal::MeasuredPose{}, Timestamp{kMs});
        s.latch(Fault::camera_fault, "injected", Timestamp{kMs});
        CHECK(s.stop_reaction(Timestamp{2 * kMs}) == sb::rt::StopReaction::controller_hold);
        return;
    }
    rig.supervisor->latch(Fault::camera_fault, "injected", rig.clock.now());
    const auto servo_before = rig.link.servo_calls;
    rig.run(10);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::controller_hold);
    CHECK(rig.link.servo_calls == servo_before);
    CHECK(rig.context.held == 0);
    CHECK(rig.link.holds == 1);
}

TEST_CASE("safety: the e-stop latches at once and disables the arm, its release does not clear the stop, and the reset waits for it") {
    Rig rig;
    sb::hal::FakeEStop estop;
    rig.context.estop = &estop;
    rig.run(100);
    CHECK(estop.reads == 100);
    CHECK_FALSE(rig.supervisor->stopped());
    SECTION("pressed") {
        estop.state = sb::hal::EStopState::pressed;
        rig.run(1);
        REQUIRE(rig.supervisor->stopped());
        CHECK(rig.supervisor->latched().fault == Fault::estop_pressed);
        CHECK(rig.supervisor->latched().at.ns == 100 * kMs);
        CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
        CHECK(rig.link.disables == 1);
        CHECK(rig.context.held == 0);
        const auto refused = rig.supervisor->operator_reset(rig.clock.now());
        REQUIRE_FALSE(refused);
        CHECK(std::string(refused.error().reason) == "reset refused: the e-stop is pressed");
        estop.state = sb::hal::EStopState::released;
        rig.run(10);
        CHECK(rig.supervisor->stopped()); // latched: released is not reset
    }
    SECTION("unreadable (unplugged) reads as pressed") {
        estop.state = sb::hal::EStopState::unknown;
        rig.run(1);
        REQUIRE(rig.supervisor->stopped());
        CHECK(rig.supervisor->latched().fault == Fault::estop_unreadable);
        CHECK(rig.link.disables == 1);
        const auto refused = rig.supervisor->operator_reset(rig.clock.now());
        REQUIRE_FALSE(refused);
        CHECK(std::string(refused.error().reason) == "reset refused: the e-stop input cannot be read");
        estop.state = sb::hal::EStopState::released;
        rig.run(1);
    }
    SECTION("pressed while a hold is streamed: disabled at once") {
        rig.supervisor->latch(Fault::camera_fault, "injected", rig.clock.now());
        rig.run(5);
        CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::stream_hold);
        estop.state = sb::hal::EStopState::pressed;
        rig.run(1);
        CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::disable);
        CHECK(rig.link.disables == 1);
        estop.state = sb::hal::EStopState::released;
        rig.run(1);
    }
    // Released and the arm answering: the reset is taken; the arm stays
    // disabled until the operator's start enables it (the task is idle).
    rig.context.commands = nullptr;
    REQUIRE(rig.supervisor->operator_reset(rig.clock.now()));
    CHECK_FALSE(rig.supervisor->stopped());
    rig.run(1);
    CHECK(rig.supervisor->reaction() == sb::rt::StopReaction::none);
    CHECK(rig.link.poll(rig.clock.now()).operating_state == sb::hal::OperatingState::disabled);
}

TEST_CASE("safety: the operator's reset is refused while the arm is silent or its link bus-off, and taken once it answers") {
    Rig rig;
    rig.run(100);
    rig.supervisor->latch(Fault::camera_fault, "injected", rig.clock.now());
    rig.link.silent = true;
    rig.run(30);
    auto refused = rig.supervisor->operator_reset(rig.clock.now());
    REQUIRE_FALSE(refused);
    CHECK(std::string(refused.error().reason) == "reset refused: the arm is not heard from");
    CHECK(refused.error().code == sb::Errc::not_ready);
    CHECK(rig.supervisor->latched().fault == Fault::camera_fault);
    rig.link.silent = false;
    rig.run(1);
    REQUIRE(rig.supervisor->operator_reset(rig.clock.now()));
    CHECK_FALSE(rig.supervisor->stopped());
    // Nothing latched, nothing to reset.
    CHECK(rig.supervisor->operator_reset(rig.clock.now()));
}

TEST_CASE("safety: the operator's start powers the arm through the fast group, and never while a stop is latched") {
    Rig rig;
    rig.context.commands = nullptr; // the task idle
    REQUIRE(rig.link.disable());
    rig.run(10);
    rig.supervisor->request_enable(); // the session's thread, in real time
    CHECK(rig.link.poll(rig.clock.now()).operating_state == sb::hal::OperatingState::disabled); // not from here
    rig.run(1);
    CHECK(rig.context.enables == 1);
    CHECK(rig.link.poll(rig.clock.now()).operating_state == sb::hal::OperatingState::enabled);
    rig.run(5);
    CHECK(rig.context.enables == 1); // once per request
    // A stop: the arm is disabled by its reaction, and a start is refused.
    rig.supervisor->latch(Fault::estop_pressed, "injected", rig.clock.now());
    rig.run(1);
    REQUIRE(rig.link.poll(rig.clock.now()).operating_state == sb::hal::OperatingState::disabled);
    rig.supervisor->request_enable();
    rig.run(5);
    CHECK(rig.context.enables == 1);
    CHECK(rig.supervisor->enable_requests_refused() == 1);
    CHECK(rig.link.poll(rig.clock.now()).operating_state == sb::hal::OperatingState::disabled);
}
