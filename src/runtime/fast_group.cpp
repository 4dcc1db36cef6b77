#include "suturebox/runtime/fast_group.hpp"

namespace sb::rt {

Status LinkTask::run(const CycleContext& cycle) noexcept {
    SafetySupervisor& s = *c_.supervisor;
    s.begin_cycle(cycle.deadline);
    const hal::Timestamp now = c_.clock->now();
    const hal::LinkState state = c_.link->poll(now);
    c_.last_state = state;
    s.observe_arm(state, c_.link->measured_cp(), now);
    if (c_.estop) s.observe_estop(c_.estop->read(now), now);
    s.serve_reset_request(now);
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
    // The stop's reaction (docs/safety.md): chosen by the supervisor, which
    // escalates it; done here on the link.
    const auto react = [&](StopReaction reaction, hal::Timestamp now) {
        const bool again = c_.requested != reaction || now - c_.requested_at >= s.limits().state_request_resend_ns;
        switch (reaction) {
            case StopReaction::none: break;
            case StopReaction::stream_hold:
                // Only ever a measured, fresh pose inside the workspace
                // (the supervisor's check when it chose this reaction).
                sent = c_.link->servo_cp(s.hold_pose());
                if (sent) ++c_.held;
                break;
            case StopReaction::controller_hold:
                // Once accepted, not again: each hold re-anchors the
                // controller at the pose it measures then, and a repeated
                // hold under the thread's pull would let the arm creep.
                if (c_.requested == reaction && c_.request_accepted) break;
                if (!again) break;
                sent = c_.link->hold();
                c_.requested = reaction;
                c_.requested_at = now;
                c_.request_accepted = static_cast<bool>(sent);
                if (sent) ++c_.hold_requests;
                break;
            case StopReaction::disable: {
                // Until the arm reports DISABLED: the request is idempotent,
                // and a lost frame must not leave the arm powered.
                // DISABLED as the arm reported it after the request, not as
                // a link that has heard nothing since still shows it.
                const bool disabled = c_.last_state.operating_state == hal::OperatingState::disabled &&
                                      !c_.last_state.is_busy && c_.last_state.heard &&
                                      c_.last_state.last_message_at > c_.requested_at;
                if ((c_.requested == reaction && disabled) || !again) break;
                sent = c_.link->disable();
                c_.requested = reaction;
                c_.requested_at = now;
                c_.request_accepted = static_cast<bool>(sent);
                if (sent) ++c_.disable_requests;
                break;
            }
        }
    };
    const StopReaction reaction = s.stop_reaction(c_.clock->now());
    // The operator's start: taken every cycle, so that one made while a stop
    // is latched is dropped (and counted), never kept for after a reset.
    const bool enable_now = s.take_enable_request();
    if (reaction != StopReaction::none) {
        react(reaction, c_.clock->now());
    } else {
        c_.requested = StopReaction::none;
        // The operator's start: the arm powered from this thread, the
        // link's own, with the supervisor's consent.
        if (enable_now) {
            if (c_.link->enable()) ++c_.enables;
        }
        hal::Pose goal;
        if (c_.commands && c_.commands->goal(instant, goal)) {
            if (s.check_command(goal, instant)) {
                sent = c_.link->servo_cp(goal);
                if (sent) ++c_.sent;
            } else {
                ++c_.refused;
                // The refusal latched the stop: its reaction from this cycle.
                const hal::Timestamp now = c_.clock->now();
                react(s.stop_reaction(now), now);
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
    // While the stop disables the arm the host heartbeat is withheld: the
    // arm side's own timeout then disables it even if no request arrives.
    Status beat{};
    if (s.heartbeat_withheld()) {
        ++c_.heartbeats_withheld;
    } else {
        beat = c_.link->heartbeat(now);
    }
    now = c_.clock->now();
    s.checkpoint(kHeartbeatSent, now);
    if (s.end_cycle(now) && c_.watchdog) {
        if (c_.watchdog->kick(now)) ++c_.kicks;
    }
    return beat;
}

} // namespace sb::rt
