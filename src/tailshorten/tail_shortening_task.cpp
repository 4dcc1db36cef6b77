#include "suturebox/tailshorten/tail_shortening_task.hpp"

#include <algorithm>

namespace sb::tail {

ArmViewWords to_words(const ArmView& v) noexcept {
    ArmViewWords w;
    w.measured_at_ns = v.measured_at.ns;
    for (int i = 0; i < 3; ++i) w.position[i] = v.pose.position[i];
    w.orientation[0] = v.pose.orientation.w();
    w.orientation[1] = v.pose.orientation.x();
    w.orientation[2] = v.pose.orientation.y();
    w.orientation[3] = v.pose.orientation.z();
    w.valid = v.valid ? 1 : 0;
    w.state = static_cast<std::uint8_t>(v.state);
    w.homed = v.homed ? 1 : 0;
    w.busy = v.busy ? 1 : 0;
    return w;
}

ArmView from_words(const ArmViewWords& w) noexcept {
    ArmView v;
    v.measured_at = hal::Timestamp{w.measured_at_ns};
    v.pose.position = Eigen::Vector3d(w.position[0], w.position[1], w.position[2]);
    v.pose.orientation = Eigen::Quaterniond(w.orientation[0], w.orientation[1], w.orientation[2], w.orientation[3]);
    v.valid = w.valid != 0;
    v.state = static_cast<hal::OperatingState>(std::min<std::uint8_t>(w.state, 3));
    v.homed = w.homed != 0;
    v.busy = w.busy != 0;
    return v;
}

ArmTargetWords to_words(const ArmTarget& t) noexcept {
    ArmTargetWords w;
    for (int i = 0; i < 3; ++i) w.position[i] = t.position[i];
    w.speed_mm_s = t.speed_mm_s;
    w.mode = static_cast<std::uint8_t>(t.mode);
    return w;
}

ArmTarget from_words(const ArmTargetWords& w) noexcept {
    ArmTarget t;
    t.position = Eigen::Vector3d(w.position[0], w.position[1], w.position[2]);
    t.speed_mm_s = w.speed_mm_s;
    t.mode = w.mode <= static_cast<std::uint8_t>(TargetMode::move) ? static_cast<TargetMode>(w.mode) : TargetMode::none;
    return t;
}

bool ArmFollower::goal(hal::Timestamp, hal::Pose& out) noexcept {
    const hal::MeasuredPose m = fast_.link->measured_cp();
    const bool measured = fast_.supervisor->has_hold_pose(); // the arm has reported a pose
    ArmView view;
    view.valid = measured;
    view.state = fast_.last_state.operating_state;
    view.homed = fast_.last_state.is_homed;
    view.busy = fast_.last_state.is_busy;
    view.pose = m.pose;
    view.measured_at = m.measured_at;
    slots_.arm.publish(to_words(view));

    ArmTargetWords w;
    if (slots_.target.read(w)) target_ = from_words(w);
    if (target_.mode == TargetMode::none || !measured) {
        active_ = false;
        return false;
    }
    if (!active_) {
        // Start from where the arm is, never from a stale goal.
        commanded_ = m.pose.position;
        orientation_ = m.pose.orientation;
        active_ = true;
    }
    if (target_.mode == TargetMode::move && target_.position.allFinite() && target_.speed_mm_s > 0.0) {
        const Eigen::Vector3d d = target_.position - commanded_;
        const double dist = d.norm();
        const double step = std::min({dist, std::min(target_.speed_mm_s, max_speed_mm_s_) * tick_s_, max_step_mm_});
        if (dist > 1e-12) commanded_ += d * (step / dist);
    }
    out.position = commanded_;
    out.orientation = orientation_;
    return true;
}

Status TailShorteningTask::run(const rt::CycleContext&) noexcept {
    StepInputs in;
    in.now = clock_.now();
    ArmViewWords aw;
    if (slots_.arm.read(aw)) arm_ = from_words(aw);
    in.arm = arm_;
    in.model = feed_.latest(in.model_capture, in.model_count);
    in.safety_stopped = supervisor_.stopped();
    in.command = static_cast<OperatorCommand>(
        std::min<std::uint8_t>(slots_.command.exchange(0, std::memory_order_acq_rel), 5));
    const ArmTarget& t = machine_.step(in);
    slots_.target.publish(to_words(t));
    return {};
}

} // namespace sb::tail
