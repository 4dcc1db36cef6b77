#include "suturebox/runtime/fast_group.hpp"

namespace sb::rt {

Status LinkTask::run(const CycleContext& cycle) noexcept {
    SafetySupervisor& s = *c_.supervisor;
    s.begin_cycle(cycle.deadline);
    const hal::Timestamp now = c_.clock->now();
    const hal::LinkState state = c_.link->poll(now);
    c_.last_state = state;
    s.observe_arm(state, c_.link->measured_cp(), now);
    s.checkpoint(kLinkPolled, c_.clock->now());
    return {};
}

Status CommandTask::run(const CycleContext& cycle) noexcept {
    SafetySupervisor& s = *c_.supervisor;
    // A command is for its grid instant, the activation's deadline: the
    // source is asked for that instant and its speed is checked over the
    // grid instants, not over when the cycles happened to run. In real time
    // a late wake-up followed by an on-time one would otherwise read as a
    // burst of speed from a follower that steps once per tick. The deadlines
    // rise strictly, one per activation; the delivery's timing is the
    // checkpoint window's to judge. In lockstep the two times are the same.
    const hal::Timestamp instant = cycle.deadline;
    Status sent{};
    // The safe stop: the arm is told to hold where it was last measured.
    // Before any measurement there is no such place, and nothing is sent.
    const auto hold = [&] {
        if (!s.has_hold_pose()) return;
        sent = c_.link->servo_cp(s.hold_pose());
        if (sent) ++c_.held;
    };
    if (s.stopped()) {
        hold();
    } else {
        hal::Pose goal;
        if (c_.commands && c_.commands->goal(instant, goal)) {
            if (s.check_command(goal, instant)) {
                sent = c_.link->servo_cp(goal);
                if (sent) ++c_.sent;
            } else {
                ++c_.refused;
                hold(); // the refusal latched the stop
            }
        }
    }
    s.checkpoint(kCommandSent, c_.clock->now());
    // A link that refuses the command is reported by the loop as a task
    // error, which the supervisor latches.
    return sent;
}

Status SuperviseTask::run(const CycleContext&) noexcept {
    SafetySupervisor& s = *c_.supervisor;
    hal::Timestamp now = c_.clock->now();
    s.check_perception(now);
    const Status beat = c_.link->heartbeat(now);
    now = c_.clock->now();
    s.checkpoint(kHeartbeatSent, now);
    if (s.end_cycle(now) && c_.watchdog) {
        if (c_.watchdog->kick(now)) ++c_.kicks;
    }
    return beat;
}

} // namespace sb::rt
