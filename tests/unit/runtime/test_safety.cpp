// The fault-injection suite of the safety supervisor (docs/safety.md): the
// fast group (link, command, supervision) and a perception group run in
// lockstep at 1 kHz against the fake link and watchdog; each injected fault
// must latch the safe stop with its reason within its deadline, the arm must
// be told to hold, and only the operator's reset clears the latch.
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

TEST_CASE("safety: a silent arm latches the stop within its heartbeat timeout and the arm is told to hold") {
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
    CHECK(rig.context.held > 0);
    CHECK(rig.link.last_goal.position == Eigen::Vector3d(1.0, 2.0, 100.0));
    // Latched: the arm answering again changes nothing until the operator resets.
    rig.link.silent = false;
    rig.run(50);
    CHECK(rig.supervisor->stopped());
    rig.supervisor->operator_reset(rig.clock.now());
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
    rig.supervisor->operator_reset(rig.clock.now() + kMs);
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
    rig.link.silent = false; // the arm answers again, but is still in FAULT
    rig.supervisor->operator_reset(rig.clock.now());
    rig.run(1);
    REQUIRE(rig.supervisor->stopped()); // the arm is still in FAULT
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
    rig.context.link = &rig.link;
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
    s.operator_reset(now);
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
    // The hold is the last pose the arm reported, not where it went since.
    CHECK(rig.link.last_goal.position == last_reported);
    CHECK(rig.link.heartbeats == rig.context.kicks); // the arm was alive all along, every cycle closed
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
    // A persisting cause latches again after a reset, at the next command (tick 5).
    rig.supervisor->operator_reset(rig.clock.now());
    rig.run(1);
    CHECK(rig.supervisor->latched().fault == Fault::command_without_pose);
    CHECK(rig.supervisor->latched().at.ns == 5 * kMs);
    // Without commands the missing pose is found stale: the first tick more
    // than 30 ms after the supervisor first looked at the arm (0 ms).
    rig.context.commands = nullptr;
    rig.supervisor->operator_reset(rig.clock.now());
    rig.run(30);
    CHECK(rig.supervisor->latched().fault == Fault::arm_pose_stale);
    CHECK(rig.supervisor->latched().at.ns == 31 * kMs);
    CHECK(rig.link.servo_calls == 0);
}
