#include "suturebox/sim/sim_psm.hpp"

#include <algorithm>
#include <cmath>

namespace sb::sim {

using hal::OperatingState;
using hal::Timestamp;

namespace {

constexpr int index(LinkDirection d) noexcept { return d == LinkDirection::to_controller ? 0 : 1; }

bool moving(const LinearState& l, const AngularState& a) noexcept {
    return !l.velocity.isZero(0.0) || !a.angular_velocity.isZero(0.0);
}

} // namespace

Result<std::unique_ptr<SimPsm>> SimPsm::create(const PsmConfig& config) {
    if (Status s = validate(config); !s) return Unexpected<Error>{s.error()};
    return std::unique_ptr<SimPsm>(new SimPsm(config));
}

SimPsm::SimPsm(const PsmConfig& config) noexcept : config_(config) {
    config_.home_orientation.normalize();
    Rng master(config_.seed);
    noise_rng_ = master.fork(1);
    inject_[0].rng = master.fork(2);
    inject_[1].rng = master.fork(3);
    tick_time_ = config_.start;
    last_advance_ = config_.start;
    ticks_per_status_ = config_.telemetry_period_ns / config_.control_period_ns;
    linear_.position = config_.home_position;
    angular_.orientation = config_.home_orientation;
    goal_position_ = linear_.position;
    goal_orientation_ = angular_.orientation;
    jaw_ = jaw_goal_ = config_.home_jaw_rad;
    last_measured_ = true_pose();
    last_measured_at_ = config_.start;
    host_now_ = config_.start;
}

hal::Pose SimPsm::true_pose() const noexcept {
    hal::Pose p;
    p.position = linear_.position;
    p.orientation = angular_.orientation;
    return p;
}

bool SimPsm::controller_busy() const noexcept {
    return powering_ || (state_ != OperatingState::enabled && moving(linear_, angular_));
}

// --- host side -----------------------------------------------------------

Status SimPsm::open() {
    open_ = true;
    to_controller_.clear();
    to_host_.clear();
    next_command_sequence_ = 0;
    expected_command_sequence_ = 0;
    command_gaps_ = 0;
    next_status_sequence_ = 0;
    expected_status_sequence_ = 0;
    host_status_gaps_ = 0;
    reported_command_gaps_ = 0;
    link_ = hal::LinkState{};
    measured_ = hal::MeasuredPose{};
    measured_seen_ = false;
    return {};
}

void SimPsm::close() noexcept {
    open_ = false;
    to_controller_.clear();
    to_host_.clear();
}

hal::LinkState SimPsm::poll(Timestamp now) noexcept {
    host_now_ = std::max(host_now_, now);
    if (!open_) return link_;
    bool fresh = false;
    for (int i = 0; i < kMaxMessagesPerPoll && to_host_.due(now); ++i) {
        const StatusMessage& m = to_host_.head();
        if (m.sequence != expected_status_sequence_) {
            const std::uint32_t gap = m.sequence - expected_status_sequence_;
            host_status_gaps_ += gap;
            diag_.telemetry_gaps_seen += gap;
        }
        expected_status_sequence_ = m.sequence + 1;
        link_.operating_state = m.operating_state;
        link_.is_homed = m.is_homed;
        link_.is_busy = m.is_busy;
        link_.last_message_at = to_host_.head_arrival();
        link_.heard = true;
        reported_command_gaps_ = m.command_gaps;
        if (!measured_seen_ || m.measured_at > measured_.measured_at) {
            measured_.pose = m.measured;
            measured_.measured_at = m.measured_at;
            measured_jaw_ = m.jaw_rad;
            measured_seen_ = true;
            fresh = true;
        }
        to_host_.pop();
    }
    measured_.is_fresh = fresh;
    link_.messages_dropped = host_status_gaps_ + reported_command_gaps_;
    return link_;
}

bool SimPsm::host_may_servo() const noexcept {
    return open_ && link_.operating_state == OperatingState::enabled && !link_.is_busy;
}

Status SimPsm::send(const CommandMessage& msg_in) noexcept {
    if (!open_) return fail(Errc::not_ready, "SimPsm: link not open");
    if (to_controller_.full()) {
        ++diag_.queue_overflows;
        return fail(Errc::capacity_exceeded, "SimPsm: command queue full");
    }
    CommandMessage msg = msg_in;
    msg.sequence = next_command_sequence_++;
    Injection& inj = inject_[index(LinkDirection::to_controller)];
    if (should_drop(inj)) {
        ++diag_.commands_dropped;
        return {}; // lost on the way: the host cannot tell
    }
    (void)to_controller_.push(msg, host_now_ + config_.command_latency_ns + inj.extra_delay_ns);
    return {};
}

Status SimPsm::enable() noexcept {
    if (!open_) return fail(Errc::not_ready, "SimPsm: link not open");
    if (link_.operating_state == OperatingState::fault)
        return fail(Errc::device_fault, "SimPsm: arm in FAULT: disable() before enable()");
    CommandMessage m;
    m.kind = CommandKind::enable;
    return send(m);
}

Status SimPsm::disable() noexcept {
    CommandMessage m;
    m.kind = CommandKind::disable;
    return send(m);
}

Status SimPsm::hold() noexcept {
    if (!open_) return fail(Errc::not_ready, "SimPsm: link not open");
    CommandMessage m;
    m.kind = CommandKind::hold;
    return send(m);
}

Status SimPsm::servo_cp(const hal::Pose& goal) noexcept {
    if (!open_) return fail(Errc::not_ready, "SimPsm: link not open");
    if (!host_may_servo()) return fail(Errc::not_ready, "SimPsm: servo_cp refused: arm not ENABLED");
    const double qn = goal.orientation.norm();
    if (!goal.position.allFinite() || !goal.orientation.coeffs().allFinite() || !(qn > 1e-9))
        return fail(Errc::invalid_argument, "SimPsm: servo_cp goal not finite or not a rotation");
    if (config_.out_of_box == OutOfBoxPolicy::refuse && !config_.workspace.contains(goal.position)) {
        ++diag_.goals_refused;
        return fail(Errc::invalid_argument, "SimPsm: servo_cp goal outside the workspace box");
    }
    CommandMessage m;
    m.kind = CommandKind::servo_cp;
    m.goal.position = goal.position;
    m.goal.orientation = Eigen::Quaterniond(goal.orientation.coeffs() / qn);
    return send(m);
}

Status SimPsm::servo_jaw(double angle_rad) noexcept {
    if (!open_) return fail(Errc::not_ready, "SimPsm: link not open");
    if (!host_may_servo()) return fail(Errc::not_ready, "SimPsm: servo_jaw refused: arm not ENABLED");
    if (!std::isfinite(angle_rad)) return fail(Errc::invalid_argument, "SimPsm: servo_jaw angle not finite");
    CommandMessage m;
    m.kind = CommandKind::servo_jaw;
    m.jaw_rad = angle_rad;
    return send(m);
}

Status SimPsm::heartbeat(Timestamp now) noexcept {
    host_now_ = std::max(host_now_, now);
    CommandMessage m;
    m.kind = CommandKind::heartbeat;
    return send(m);
}

// --- fault injection -----------------------------------------------------

bool SimPsm::should_drop(Injection& inj) noexcept {
    if (inj.drop_next > 0) {
        --inj.drop_next;
        return true;
    }
    return inj.drop_probability > 0.0 && inj.rng.chance(inj.drop_probability);
}

Status SimPsm::inject_drop_probability(LinkDirection dir, double p) noexcept {
    if (!(p >= 0.0 && p <= 1.0)) return fail(Errc::invalid_argument, "SimPsm: drop probability outside [0, 1]");
    inject_[index(dir)].drop_probability = p;
    return {};
}

void SimPsm::inject_drop_next(LinkDirection dir, std::uint32_t count) noexcept { inject_[index(dir)].drop_next = count; }

Status SimPsm::inject_extra_delay(LinkDirection dir, std::int64_t extra_ns) noexcept {
    if (extra_ns < 0) return fail(Errc::invalid_argument, "SimPsm: extra delay must be >= 0");
    inject_[index(dir)].extra_delay_ns = extra_ns;
    return {};
}

void SimPsm::freeze(bool motion, bool reports) noexcept {
    frozen_motion_ = motion;
    frozen_reports_ = reports;
}

// --- the simulated controller ----------------------------------------------

Status SimPsm::advance(Timestamp now) noexcept {
    if (now < last_advance_) return fail(Errc::invalid_argument, "SimPsm: advance() went back in time");
    const std::int64_t ticks = (now - tick_time_) / config_.control_period_ns;
    if (ticks > kMaxTicksPerAdvance) return fail(Errc::capacity_exceeded, "SimPsm: advance() step too long");
    last_advance_ = now;
    for (std::int64_t i = 0; i < ticks; ++i) {
        tick_time_ = tick_time_ + config_.control_period_ns;
        ++tick_index_;
        tick(tick_time_);
    }
    return {};
}

void SimPsm::tick(Timestamp t) noexcept {
    ++diag_.controller_ticks;
    if (fault_pending_) {
        fault_pending_ = false;
        if (state_ != OperatingState::fault) ++diag_.faults;
        state_ = OperatingState::fault;
        powering_ = false;
    }
    // Bounded: the queue holds at most kCommandQueueCapacity messages.
    while (to_controller_.due(t)) {
        // The host's enable or disable ends the arm side's own countdown.
        const CommandKind kind = to_controller_.head().kind;
        if (kind == CommandKind::enable || kind == CommandKind::disable) host_lost_ = false;
        handle(to_controller_.head(), t);
        to_controller_.pop();
    }
    if (state_ == OperatingState::enabled && t - alive_since_ > config_.heartbeat_timeout_ns) {
        ++diag_.heartbeat_timeouts;
        state_ = OperatingState::paused;
        host_lost_ = true;
        host_lost_at_ = t;
    }
    if (host_lost_ && state_ == OperatingState::paused && t - host_lost_at_ >= config_.heartbeat_disable_after_ns) {
        ++diag_.heartbeat_disables;
        state_ = OperatingState::disabled;
        host_lost_ = false;
    }
    if (powering_ && t >= powered_at_) {
        powering_ = false;
        homed_ = true;
        enter_enabled(t);
    }
    move(static_cast<double>(config_.control_period_ns) * 1e-9);
    if (open_ && tick_index_ % static_cast<std::uint64_t>(ticks_per_status_) == 0) send_status(t);
}

void SimPsm::enter_enabled(Timestamp t) noexcept {
    state_ = OperatingState::enabled;
    alive_since_ = t;
    // Hold where the arm is: a goal from before the stop is never resumed.
    goal_position_ = linear_.position;
    goal_orientation_ = angular_.orientation;
    jaw_goal_ = jaw_;
}

void SimPsm::handle(const CommandMessage& m, Timestamp t) noexcept {
    if (m.sequence != expected_command_sequence_) {
        const std::uint32_t gap = m.sequence - expected_command_sequence_;
        command_gaps_ += gap;
        diag_.command_gaps_seen += gap;
    }
    expected_command_sequence_ = m.sequence + 1;
    switch (m.kind) {
        case CommandKind::heartbeat:
            alive_since_ = std::max(alive_since_, t);
            break;
        case CommandKind::enable:
            if (state_ == OperatingState::fault) {
                ++diag_.enables_refused;
            } else if (state_ == OperatingState::paused) {
                enter_enabled(t);
            } else if (state_ == OperatingState::disabled && !powering_) {
                powering_ = true;
                powered_at_ = t + config_.power_up_ns + (homed_ ? 0 : config_.homing_ns);
            }
            break;
        case CommandKind::disable:
            state_ = OperatingState::disabled;
            powering_ = false;
            break;
        case CommandKind::hold:
            if (state_ == OperatingState::enabled) state_ = OperatingState::paused;
            break;
        case CommandKind::servo_cp:
            if (state_ != OperatingState::enabled) {
                ++diag_.commands_refused;
                break;
            }
            goal_position_ = m.goal.position;
            if (!config_.workspace.contains(goal_position_)) {
                goal_position_ = config_.workspace.clamp(goal_position_);
                ++diag_.goals_clamped;
            }
            goal_orientation_ = m.goal.orientation;
            break;
        case CommandKind::servo_jaw:
            if (state_ != OperatingState::enabled) {
                ++diag_.commands_refused;
                break;
            }
            jaw_goal_ = std::clamp(m.jaw_rad, config_.jaw_min_rad, config_.jaw_max_rad);
            if (jaw_goal_ != m.jaw_rad) ++diag_.jaw_goals_clamped;
            break;
    }
}

void SimPsm::move(double dt) noexcept {
    if (frozen_motion_) {
        linear_.velocity.setZero();
        angular_.angular_velocity.setZero();
        return;
    }
    if (state_ == OperatingState::enabled) {
        track(linear_, goal_position_, config_.max_speed_mm_s, config_.max_accel_mm_s2, dt);
        track(angular_, goal_orientation_, config_.max_angular_speed_rad_s, config_.max_angular_accel_rad_s2, dt);
        jaw_ = slew(jaw_, jaw_goal_, config_.jaw_max_rate_rad_s, dt);
    } else {
        brake(linear_, config_.max_accel_mm_s2, dt);
        brake(angular_, config_.max_angular_accel_rad_s2, dt);
    }
}

hal::Pose SimPsm::measure() noexcept {
    hal::Pose p = true_pose();
    if (config_.position_noise_mm > 0.0) {
        for (int i = 0; i < 3; ++i) p.position[i] += noise_rng_.normal(0.0, config_.position_noise_mm);
    }
    if (config_.orientation_noise_rad > 0.0) {
        Eigen::Vector3d r;
        for (int i = 0; i < 3; ++i) r[i] = noise_rng_.normal(0.0, config_.orientation_noise_rad);
        p.orientation = (quaternion_from_rotation_vector(r) * p.orientation).normalized();
    }
    return p;
}

void SimPsm::send_status(Timestamp t) noexcept {
    StatusMessage m;
    m.sequence = next_status_sequence_++;
    m.operating_state = state_;
    m.is_homed = homed_;
    m.is_busy = controller_busy();
    if (!frozen_reports_) {
        last_measured_ = measure();
        last_measured_at_ = t;
    }
    m.measured = last_measured_;
    m.measured_at = last_measured_at_;
    m.jaw_rad = jaw_;
    m.command_gaps = command_gaps_;
    Injection& inj = inject_[index(LinkDirection::to_host)];
    if (should_drop(inj)) {
        ++diag_.telemetry_dropped;
        return;
    }
    if (!to_host_.push(m, t + config_.telemetry_latency_ns + inj.extra_delay_ns)) ++diag_.queue_overflows;
}

} // namespace sb::sim
