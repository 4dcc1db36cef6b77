#include "suturebox/hal/can/dvrk_can_link.hpp"

#include <cmath>

namespace sb::hal::can {

Status DvrkCanLink::open() {
    if (node_ < 1 || node_ > 31) return fail(Errc::invalid_argument, "the arm's CAN node id must be 1..31");
    return {};
}

LinkState DvrkCanLink::poll(Timestamp now) noexcept {
    last_poll_ = now;
    ReceivedFrame rx;
    for (int i = 0; i < kMaxFramesPerPoll; ++i) {
        auto got = transport_.receive(rx);
        if (!got || !*got) break;
        // A frame that fails the codec's checks is counted, never applied.
        const auto checked = [this](const auto& decoded) {
            if (!decoded) ++counters_.corrupt_frames;
            return decoded.has_value();
        };
        switch (classify(rx.frame, node_)) {
        case FrameKind::status:
            if (const auto s = decode_status(rx.frame); checked(s)) apply_status(*s, now);
            break;
        case FrameKind::heartbeat:
            if (const auto s = decode_heartbeat(rx.frame); checked(s)) {
                ++counters_.heartbeat_frames;
                state_.operating_state = *s;
                state_.last_message_at = now;
                state_.heard = true;
            }
            break;
        case FrameKind::emergency:
            if (const auto e = decode_emergency(rx.frame); checked(e)) {
                ++counters_.emergencies;
                counters_.last_emergency = *e;
                state_.operating_state = OperatingState::fault;
                state_.last_message_at = now;
                state_.heard = true;
            }
            break;
        default:
            ++counters_.foreign_frames;
            break;
        }
    }
    state_.bus_off = transport_.bus_state() == BusState::bus_off;
    return state_;
}

void DvrkCanLink::apply_status(const ArmStatus& s, Timestamp now) noexcept {
    ++counters_.status_frames;
    if (have_status_ && s.sequence != next_status_sequence_)
        state_.messages_dropped += static_cast<std::uint16_t>(s.sequence - next_status_sequence_);
    next_status_sequence_ = static_cast<std::uint16_t>(s.sequence + 1);
    have_status_ = true;
    state_.operating_state = s.state;
    state_.is_homed = s.homed;
    state_.is_busy = s.busy;
    state_.last_message_at = now;
    state_.heard = true;
    measured_ = s.pose;
    measured_at_ = now;
    fresh_ = true;
}

Status DvrkCanLink::send_state(StateRequest r) noexcept {
    return transport_.send(encode_state_command(node_, command_sequence_++, r));
}

Status DvrkCanLink::servo_cp(const Pose& goal) noexcept {
    if (!goal.position.allFinite() || !goal.orientation.coeffs().allFinite())
        return fail(Errc::invalid_argument, "servo_cp: the goal is not finite");
    const auto t_us = static_cast<std::uint32_t>(last_poll_.ns / 1000);
    return transport_.send(encode_servo_cp(node_, command_sequence_++, t_us, goal, jaw_goal_));
}

Status DvrkCanLink::servo_jaw(double angle_rad) noexcept {
    if (!std::isfinite(angle_rad)) return fail(Errc::invalid_argument, "servo_jaw: the angle is not finite");
    jaw_goal_ = angle_rad; // sent with the next servo_cp, at the fast rate
    return {};
}

MeasuredPose DvrkCanLink::measured_cp() const noexcept {
    MeasuredPose m{measured_, measured_at_, fresh_};
    fresh_ = false;
    return m;
}

Status DvrkCanLink::heartbeat(Timestamp) noexcept { return transport_.send(encode_host_heartbeat(heartbeat_counter_++)); }

} // namespace sb::hal::can
