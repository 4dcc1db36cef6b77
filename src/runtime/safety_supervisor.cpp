#include "suturebox/runtime/safety_supervisor.hpp"

#include <cmath>
#include <cstring>

namespace sb::rt {

const char* to_string(Fault f) noexcept {
    switch (f) {
    case Fault::none: return "none";
    case Fault::loop_overrun_limit: return "loop: overrun limit";
    case Fault::loop_task_error: return "loop: task error";
    case Fault::checkpoint_order: return "checkpoint out of order or missing";
    case Fault::checkpoint_late: return "checkpoint late";
    case Fault::arm_heartbeat_lost: return "arm heartbeat lost";
    case Fault::arm_fault_state: return "arm in FAULT";
    case Fault::perception_timeout: return "perception timeout";
    case Fault::command_outside_workspace: return "command outside the workspace";
    case Fault::command_too_fast: return "command too fast";
    case Fault::command_step_too_large: return "command step too large";
    case Fault::command_not_finite: return "command not finite";
    case Fault::link_bus_off: return "link bus-off";
    case Fault::camera_fault: return "camera fault";
    case Fault::arm_pose_stale: return "arm pose stale";
    case Fault::command_without_pose: return "command without a measured pose";
    case Fault::estop_pressed: return "e-stop pressed";
    case Fault::estop_unreadable: return "e-stop input unreadable";
    }
    return "?";
}

const char* to_string(StopReaction r) noexcept {
    switch (r) {
    case StopReaction::none: return "none";
    case StopReaction::stream_hold: return "hold streamed";
    case StopReaction::controller_hold: return "controller hold";
    case StopReaction::disable: return "disable";
    }
    return "?";
}

namespace {

/// Faults after which nothing the arm reports can be trusted, or after
/// which it must lose power: no hold is streamed, the arm is disabled at
/// once. A hold streamed to an arm whose pose is frozen or unheard could
/// drive it back to where it was; a hold to a FAULT arm or over a bus-off
/// link does nothing.
bool leaves_arm_untrusted(Fault f) noexcept {
    switch (f) {
    case Fault::arm_heartbeat_lost:
    case Fault::arm_pose_stale:
    case Fault::arm_fault_state:
    case Fault::link_bus_off:
    case Fault::estop_pressed:
    case Fault::estop_unreadable: return true;
    default: return false;
    }
}

} // namespace

SafetySupervisor::SafetySupervisor(const SafetyLimits& limits) noexcept : limits_(limits) {}

void SafetySupervisor::latch(Fault fault, const char* detail, hal::Timestamp now) noexcept {
    int expected = 0;
    // The first fault wins; its detail and time are written by its winner only.
    if (!latched_code_.compare_exchange_strong(expected, -1, std::memory_order_acq_rel)) return;
    latched_detail_.store(detail ? detail : "", std::memory_order_relaxed);
    latched_at_.store(now.ns, std::memory_order_relaxed);
    latched_code_.store(static_cast<int>(fault), std::memory_order_release);
}

LatchedFault SafetySupervisor::latched() const noexcept {
    const int code = latched_code_.load(std::memory_order_acquire);
    if (code <= 0) return {};
    return {static_cast<Fault>(code), latched_detail_.load(std::memory_order_relaxed),
            hal::Timestamp{latched_at_.load(std::memory_order_relaxed)}};
}

const hal::Pose& SafetySupervisor::hold_pose() noexcept {
    if (!hold_taken_) {
        hold_ = last_measured_;
        hold_taken_ = true;
    }
    return hold_;
}

StopReaction SafetySupervisor::stop_reaction(hal::Timestamp now) noexcept {
    if (!stopped()) {
        reaction_ = StopReaction::none;
        return reaction_;
    }
    const bool estop_active = estop_wired_ && estop_ != hal::EStopState::released;
    const bool must_disable = arm_untrusted_ != nullptr || estop_active;
    if (reaction_ == StopReaction::none) {
        // The stop's first cycle: where the arm was measured is a place to
        // hold only if that pose is the arm's, fresh, and one a command
        // could have gone to. It is where the arm is, so no step or speed
        // from the last command applies.
        reaction_since_ = now;
        const bool hold_ok = have_measured_ && now - pose_since_ <= limits_.arm_pose_timeout_ns &&
                             limits_.workspace.contains(last_measured_.position);
        if (leaves_arm_untrusted(latched().fault) || must_disable) {
            reaction_ = StopReaction::disable;
        } else if (hold_ok) {
            hold_ = last_measured_;
            hold_taken_ = true;
            reaction_ = StopReaction::stream_hold;
        } else {
            reaction_ = StopReaction::controller_hold;
        }
        return reaction_;
    }
    if (reaction_ == StopReaction::disable) return reaction_;
    // Escalation only: an arm or link that stops being trustworthy while it
    // is held, the e-stop, or the time since the stop.
    if (must_disable || now - reaction_since_ >= limits_.disable_after_ns) {
        reaction_ = StopReaction::disable;
    } else if (reaction_ == StopReaction::stream_hold && now - reaction_since_ >= limits_.hold_stream_ns) {
        reaction_ = StopReaction::controller_hold;
    }
    return reaction_;
}

Status SafetySupervisor::operator_reset(hal::Timestamp now) noexcept {
    const int code = latched_code_.load(std::memory_order_acquire);
    if (code < 0) return fail(Errc::busy, "reset refused: a stop is being latched");
    if (code == 0) return {};
    if (estop_wired_ && estop_ != hal::EStopState::released)
        return fail(Errc::not_ready, estop_ == hal::EStopState::pressed ? "reset refused: the e-stop is pressed"
                                                                        : "reset refused: the e-stop input cannot be read");
    if (arm_untrusted_ != nullptr) return fail(Errc::not_ready, arm_untrusted_);
    if (!have_measured_) return fail(Errc::not_ready, "reset refused: the arm has reported no measured pose");
    latched_code_.store(0, std::memory_order_release);
    hold_taken_ = false;
    reaction_ = StopReaction::none;
    have_command_ = false; // the next command is measured from the arm, not from before the stop
    bad_frames_ = 0;
    perception_since_ns_.store(now.ns, std::memory_order_release);
    return {};
}

void SafetySupervisor::serve_reset_request(hal::Timestamp now) noexcept {
    if (!reset_requested_.exchange(false, std::memory_order_acq_rel)) return;
    const Status taken = operator_reset(now);
    reset_refused_.store(taken ? nullptr : taken.error().reason, std::memory_order_release);
    resets_served_.fetch_add(1, std::memory_order_acq_rel);
}

bool SafetySupervisor::take_enable_request() noexcept {
    if (!enable_requested_.exchange(false, std::memory_order_acq_rel)) return false;
    if (stopped()) {
        enables_refused_.fetch_add(1, std::memory_order_acq_rel);
        return false;
    }
    return true;
}

void SafetySupervisor::observe_estop(hal::EStopState state, hal::Timestamp now) noexcept {
    estop_wired_ = true;
    estop_ = state;
    if (state == hal::EStopState::pressed) latch(Fault::estop_pressed, "the e-stop button is pressed", now);
    if (state == hal::EStopState::unknown) latch(Fault::estop_unreadable, "the e-stop input cannot be read", now);
}

void SafetySupervisor::begin_cycle(hal::Timestamp deadline) noexcept {
    deadline_ = deadline;
    next_checkpoint_ = 0;
    in_cycle_ = true;
    cycle_ok_ = true;
    cycle_complete_ = false;
}

void SafetySupervisor::checkpoint(int id, hal::Timestamp now) noexcept {
    if (!in_cycle_ || next_checkpoint_ >= limits_.checkpoints.size() || limits_.checkpoints[next_checkpoint_] != id) {
        cycle_ok_ = false;
        latch(Fault::checkpoint_order, "a checkpoint came out of order", now);
        return;
    }
    ++next_checkpoint_;
    if (now - deadline_ > limits_.checkpoint_window_ns) {
        cycle_ok_ = false;
        latch(Fault::checkpoint_late, "a checkpoint came after the cycle's window", now);
    }
}

bool SafetySupervisor::end_cycle(hal::Timestamp now) noexcept {
    if (!in_cycle_ || next_checkpoint_ != limits_.checkpoints.size()) {
        cycle_ok_ = false;
        latch(Fault::checkpoint_order, "the cycle ended before all its checkpoints", now);
    }
    in_cycle_ = false;
    cycle_complete_ = cycle_ok_;
    return cycle_complete_;
}

void SafetySupervisor::observe_arm(const hal::LinkState& state, const hal::MeasuredPose& measured, hal::Timestamp now) noexcept {
    if (!observing_) {
        observing_ = true;
        pose_since_ = now;
        observing_since_ = now;
    }
    if (measured.is_fresh && measured.pose.position.allFinite() && measured.pose.orientation.coeffs().allFinite()) {
        last_measured_ = measured.pose;
        pose_since_ = measured.measured_at;
        have_measured_ = true;
    }
    // The heartbeat first: a silent arm is a lost heartbeat, not a stale pose.
    // Before the arm's first message the timeout counts from the first look
    // at it: last_message_at is then unset (0), and on a boot-based clock
    // now - 0 is the time since boot, which latched the stop at the first
    // tick, before any frame could have come (issue 25).
    const hal::Timestamp heard_at = state.heard ? state.last_message_at : observing_since_;
    // The same conditions, kept as arm_untrusted_ for the reaction and the
    // reset's preconditions (the reset's refusal names the first one).
    arm_untrusted_ = nullptr;
    if (now - heard_at > limits_.arm_heartbeat_timeout_ns) {
        latch(Fault::arm_heartbeat_lost,
              state.heard ? "no message from the arm within its timeout" : "no message from the arm since it was first looked at",
              now);
        arm_untrusted_ = "reset refused: the arm is not heard from";
    }
    if (now - pose_since_ > limits_.arm_pose_timeout_ns) {
        latch(Fault::arm_pose_stale, "the arm's measured pose is older than its timeout", now);
        if (!arm_untrusted_) arm_untrusted_ = "reset refused: the arm's measured pose is stale";
    }
    if (state.operating_state == hal::OperatingState::fault) {
        latch(Fault::arm_fault_state, "the controller reports FAULT", now);
        if (!arm_untrusted_) arm_untrusted_ = "reset refused: the arm is in FAULT (disable it first)";
    }
    if (state.bus_off) {
        latch(Fault::link_bus_off, "the CAN link to the arm is bus-off", now);
        if (!arm_untrusted_) arm_untrusted_ = "reset refused: the link to the arm is bus-off";
    }
}

void SafetySupervisor::camera_frame(hal::FrameStatus status, hal::Timestamp now) noexcept {
    if (status == hal::FrameStatus::ok) {
        bad_frames_ = 0;
        return;
    }
    if (status == hal::FrameStatus::device_fault) {
        latch(Fault::camera_fault, "the camera reports a device fault", now);
        return;
    }
    if (++bad_frames_ > limits_.max_bad_frames) latch(Fault::camera_fault, "too many camera frames in a row failed", now);
}

void SafetySupervisor::require_perception(bool required, hal::Timestamp now) noexcept {
    // The start time first, then the flag (release): a reader that sees the
    // flag sees the start time.
    if (required && !perception_required_.load(std::memory_order_relaxed))
        perception_since_ns_.store(now.ns, std::memory_order_release);
    perception_required_.store(required, std::memory_order_release);
}

void SafetySupervisor::perception_delivered(hal::Timestamp now) noexcept {
    perception_since_ns_.store(now.ns, std::memory_order_release);
}

void SafetySupervisor::check_perception(hal::Timestamp now) noexcept {
    if (!perception_required_.load(std::memory_order_acquire)) return;
    if (now.ns - perception_since_ns_.load(std::memory_order_acquire) > limits_.perception_timeout_ns)
        latch(Fault::perception_timeout, "no valid thread model within its timeout", now);
}

bool SafetySupervisor::check_command(const hal::Pose& goal, hal::Timestamp now) noexcept {
    if (stopped()) return false;
    if (!goal.position.allFinite() || !goal.orientation.coeffs().allFinite()) {
        latch(Fault::command_not_finite, "a command with NaN or infinity", now);
        return false;
    }
    if (!limits_.workspace.contains(goal.position)) {
        latch(Fault::command_outside_workspace, "a command outside the workspace box", now);
        return false;
    }
    if (!have_measured_) {
        latch(Fault::command_without_pose, "a command before the arm reported a measured pose", now);
        return false;
    }
    const hal::Pose& from = have_command_ ? last_command_ : last_measured_;
    const double step = (goal.position - from.position).norm();
    if (step > limits_.max_step) {
        latch(Fault::command_step_too_large, "a command further than the step limit from the last", now);
        return false;
    }
    if (have_command_) {
        const double dt = static_cast<double>(now - last_command_at_) * 1e-9;
        if (dt > 0.0 && step / dt > limits_.max_speed) {
            latch(Fault::command_too_fast, "commands faster than the speed limit", now);
            return false;
        }
    }
    have_command_ = true;
    last_command_ = goal;
    last_command_at_ = now;
    return true;
}

void SafetySupervisor::on_loop_fault(const char* group, const char* task, const char* what, hal::Timestamp now) noexcept {
    (void)group;
    latch(std::strcmp(what, "overrun limit") == 0 ? Fault::loop_overrun_limit : Fault::loop_task_error, task, now);
}

} // namespace sb::rt
