#include "suturebox/hal/dry_run_link.hpp"

namespace sb::hal {

DryRunRobotLink::DryRunRobotLink(const Pose& start, std::size_t journal_capacity)
    : pose_(start), journal_(journal_capacity > 0 ? journal_capacity : 1) {
    pose_.orientation.normalize();
}

LinkState DryRunRobotLink::poll(Timestamp now) noexcept {
    // An ideal follower answers every cycle: its pose is where it was sent.
    now_ = now;
    measured_at_ = now;
    fresh_ = true;
    state_.last_message_at = now;
    state_.heard = true;
    return state_;
}

Status DryRunRobotLink::enable() noexcept {
    state_.operating_state = OperatingState::enabled;
    state_.is_homed = true;
    return {};
}

Status DryRunRobotLink::disable() noexcept {
    state_.operating_state = OperatingState::disabled;
    return {};
}

Status DryRunRobotLink::hold() noexcept {
    if (state_.operating_state == OperatingState::enabled) state_.operating_state = OperatingState::paused;
    return {};
}

Status DryRunRobotLink::servo_cp(const Pose& goal) noexcept {
    if (state_.operating_state != OperatingState::enabled) {
        ++servo_refused_;
        return fail(Errc::invalid_argument, "dry run: servo_cp while the arm is not enabled");
    }
    if (!goal.position.allFinite() || !goal.orientation.coeffs().allFinite()) {
        ++servo_refused_;
        return fail(Errc::invalid_argument, "dry run: servo_cp with a pose that is not finite");
    }
    ++servo_commands_;
    pose_ = goal;
    record(Command{now_, goal, false, 0.0});
    return {};
}

Status DryRunRobotLink::servo_jaw(double angle_rad) noexcept {
    Command c;
    c.at = now_;
    c.goal = pose_;
    c.jaw = true;
    c.jaw_rad = angle_rad;
    record(c);
    return {};
}

Status DryRunRobotLink::heartbeat(Timestamp) noexcept {
    ++heartbeats_;
    return {};
}

void DryRunRobotLink::record(const Command& c) noexcept {
    const std::size_t w = written_.load(std::memory_order_relaxed);
    if (w - read_.load(std::memory_order_acquire) >= journal_.size()) {
        ++journal_lost_;
        return;
    }
    journal_[w % journal_.size()] = c;
    written_.store(w + 1, std::memory_order_release);
}

bool DryRunRobotLink::take(Command& out) noexcept {
    const std::size_t r = read_.load(std::memory_order_relaxed);
    if (r == written_.load(std::memory_order_acquire)) return false;
    out = journal_[r % journal_.size()];
    read_.store(r + 1, std::memory_order_release);
    return true;
}

} // namespace sb::hal
