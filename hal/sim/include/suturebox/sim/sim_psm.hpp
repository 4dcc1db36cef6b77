#pragma once
// SimPsm: a simulated dVRK patient-side manipulator behind hal::RobotLink.
//
// Two halves in one object, joined by a simulated link:
//
//   host side (RobotLink)                     simulated controller
//   poll / enable / disable / servo_cp  --->  command queue (delay)  ---> tick
//   servo_jaw / heartbeat / measured_cp <---  status queue (delay)   <--- tick
//
// Time is only what callers hand in: the host half stamps what it sends with
// the latest time it was given (poll(now) or heartbeat(now)); the simulated
// world calls advance(now), which runs the controller's fixed ticks
// (control_period_ns) up to `now`. The same calls give the same results bit
// for bit, and the trajectory does not depend on how advance() is stepped.
//
// Controller (one tick at time t):
//   1. handles every command that has arrived by t;
//   2. supervises the heartbeat while ENABLED: when none has arrived for
//      heartbeat_timeout_ns (counted from the later of the last heartbeat and
//      reaching ENABLED) it goes to PAUSED and brakes the arm to rest at the
//      acceleration limit; resuming needs enable();
//   3. finishes a power-up when its time is over;
//   4. moves the arm: tracks the goal while ENABLED, brakes to rest in every
//      other state (never faster than the limits), holds when at rest;
//   5. every telemetry period, sends a status message (state + measured pose).
//
// Operating states (as the dVRK's):
//   DISABLED --enable--> DISABLED + busy for power_up_ns (plus homing_ns the
//       first time) --> ENABLED (homed); the goal becomes the current pose.
//   ENABLED --heartbeat timeout--> PAUSED (busy while braking)
//       --heartbeat_disable_after_ns, no enable/disable in between--> DISABLED
//   ENABLED --hold--> PAUSED (the controller's own hold, as the timeout)
//   PAUSED --enable--> ENABLED at once (no power-up; goal = current pose)
//   any --disable--> DISABLED (busy while braking; cancels a power-up)
//   any --inject_fault--> FAULT (busy while braking). FAULT is left only by
//       disable() then enable(): enable() in FAULT is refused (host side:
//       Errc::device_fault at once when the host has seen FAULT; controller
//       side: ignored and counted when the host's view was stale).
// servo_cp / servo_jaw are refused with Errc::not_ready unless the host's last
// reported state is ENABLED and not busy; ones that reach a controller no
// longer ENABLED are ignored and counted (commands_refused).
//
// Host view (poll): LinkState.messages_dropped counts the status messages
// whose sequence numbers the host saw skipped plus the command gaps the
// controller reported; last_message_at is the arrival time of the last status
// message (what a driver with receive timestamps sees). A command is stamped
// with the latest time the host handed in and arrives command_latency_ns
// (+ injected delay) later, at the first controller tick at or after that.
// Queues: kCommandQueueCapacity commands in flight (a full queue makes the
// send an Errc::capacity_exceeded error, counted in queue_overflows),
// kStatusQueueCapacity status messages (a full one loses the newest, which
// the host then sees as a gap); poll() handles at most kMaxMessagesPerPoll. measured_cp().is_fresh is true when the last poll() brought a
// measurement newer than the one before it.
//
// No heap allocation after create(): every cycle call (poll, enable, disable,
// servo_cp, servo_jaw, heartbeat, measured_cp, advance, the injections) works
// on fixed-capacity members.
#include <cstdint>
#include <memory>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/sim/psm_config.hpp"
#include "suturebox/sim/psm_link.hpp"
#include "suturebox/sim/psm_motion.hpp"
#include "suturebox/sim/random.hpp"

namespace sb::sim {

class SimPsm final : public hal::RobotLink {
public:
    static constexpr std::size_t kCommandQueueCapacity = 64;
    static constexpr std::size_t kStatusQueueCapacity = 128;
    static constexpr int kMaxMessagesPerPoll = 32;
    /// advance() refuses to run more ticks than this in one call (60 s at 1 kHz).
    static constexpr std::int64_t kMaxTicksPerAdvance = 60'000;

    /// Validates `config` (see validate()) and builds the arm at home, DISABLED,
    /// not homed, link closed. The only allocation.
    static Result<std::unique_ptr<SimPsm>> create(const PsmConfig& config);

    // --- hal::RobotLink (host side) -------------------------------------
    LengthUnit units() const noexcept override { return LengthUnit::mm; }
    /// Opens the link: clears both queues and the host's view. Allocates nothing.
    Status open() override;
    /// Closes the link: nothing more is sent either way (the controller's
    /// heartbeat supervision then stops the arm).
    void close() noexcept override;
    hal::LinkState poll(hal::Timestamp now) noexcept override;
    Status enable() noexcept override;
    Status disable() noexcept override;
    /// The controller's hold: ENABLED -> PAUSED (brakes to rest and stays
    /// there, powered); enable() resumes.
    Status hold() noexcept override;
    Status servo_cp(const hal::Pose& goal) noexcept override;
    Status servo_jaw(double angle_rad) noexcept override;
    hal::MeasuredPose measured_cp() const noexcept override { return measured_; }
    Status heartbeat(hal::Timestamp now) noexcept override;

    // --- the simulated world ---------------------------------------------
    /// Runs the controller's ticks up to `now` (every tick at or before it).
    /// Errc::invalid_argument when `now` is before the last advance (or
    /// config.start); Errc::capacity_exceeded (nothing run) when it would
    /// take more than kMaxTicksPerAdvance ticks. Call it before the host's
    /// poll(now) in a lockstep loop.
    Status advance(hal::Timestamp now) noexcept;
    /// Time of the last controller tick run (config.start before the first).
    hal::Timestamp sim_time() const noexcept { return tick_time_; }

    /// Ground truth (not the measured feedback).
    hal::Pose true_pose() const noexcept;
    Eigen::Vector3d true_velocity() const noexcept { return linear_.velocity; }
    Eigen::Vector3d true_angular_velocity() const noexcept { return angular_.angular_velocity; }
    double true_jaw() const noexcept { return jaw_; }
    /// Jaw angle of the last status message the host received (host side).
    double measured_jaw() const noexcept { return measured_jaw_; }
    /// The controller's own state (the host learns it one telemetry latency later).
    hal::OperatingState controller_state() const noexcept { return state_; }
    bool controller_busy() const noexcept;
    const PsmDiagnostics& diagnostics() const noexcept { return diag_; }
    const PsmConfig& config() const noexcept { return config_; }

    // --- fault injection (take effect from the next message / tick) ------
    /// Drops each message in `dir` with probability p in [0, 1], drawn from a
    /// stream seeded by config.seed (one per direction). 0 stops it.
    Status inject_drop_probability(LinkDirection dir, double p) noexcept;
    /// Drops the next `count` messages sent in `dir` (before any probability draw).
    void inject_drop_next(LinkDirection dir, std::uint32_t count) noexcept;
    /// Adds `extra_ns` (>= 0) to the delay of every message sent in `dir`
    /// from now on; 0 restores the configured latency. A late message holds
    /// back the ones behind it.
    Status inject_extra_delay(LinkDirection dir, std::int64_t extra_ns) noexcept;
    /// The controller goes to FAULT at its next tick.
    void inject_fault() noexcept { fault_pending_ = true; }
    /// Freezes the arm while the controller keeps claiming its state:
    /// `motion`: the arm stops dead (a jam: the one case that ignores the
    /// acceleration limit) and stays put; goals are still accepted and the
    /// arm follows the latest one once thawed; `reports`: status messages keep
    /// coming but carry the last pose and measured_at from before the freeze.
    /// freeze(false, false) thaws both.
    void freeze(bool motion, bool reports) noexcept;

private:
    explicit SimPsm(const PsmConfig& config) noexcept;

    struct Injection {
        double drop_probability = 0.0;
        std::uint32_t drop_next = 0;
        std::int64_t extra_delay_ns = 0;
        Rng rng{0};
    };

    bool should_drop(Injection& inj) noexcept;
    Status send(const CommandMessage& msg) noexcept;
    bool host_may_servo() const noexcept;
    void tick(hal::Timestamp t) noexcept;
    void handle(const CommandMessage& msg, hal::Timestamp t) noexcept;
    void enter_enabled(hal::Timestamp t) noexcept;
    void move(double dt) noexcept;
    void send_status(hal::Timestamp t) noexcept;
    hal::Pose measure() noexcept;

    PsmConfig config_;
    PsmDiagnostics diag_{};

    // Link.
    bool open_ = false;
    DelayQueue<CommandMessage, kCommandQueueCapacity> to_controller_{};
    DelayQueue<StatusMessage, kStatusQueueCapacity> to_host_{};
    Injection inject_[2]{};

    // Host side.
    hal::Timestamp host_now_{};          ///< latest time handed to poll/heartbeat
    std::uint32_t next_command_sequence_ = 0;
    std::uint32_t expected_status_sequence_ = 0;
    std::uint32_t host_status_gaps_ = 0;      ///< since open()
    std::uint32_t reported_command_gaps_ = 0; ///< as the controller last reported
    hal::LinkState link_{};
    hal::MeasuredPose measured_{};
    double measured_jaw_ = 0.0;
    bool measured_seen_ = false;

    // Controller side.
    hal::Timestamp tick_time_{};
    hal::Timestamp last_advance_{};
    std::uint64_t tick_index_ = 0;
    std::int64_t ticks_per_status_ = 1;
    hal::OperatingState state_ = hal::OperatingState::disabled;
    bool homed_ = false;
    bool powering_ = false;
    hal::Timestamp powered_at_{};
    hal::Timestamp alive_since_{}; ///< later of the last heartbeat and reaching ENABLED
    bool host_lost_ = false;       ///< PAUSED by a missing heartbeat, no enable/disable since
    hal::Timestamp host_lost_at_{};
    bool fault_pending_ = false;
    bool frozen_motion_ = false;
    bool frozen_reports_ = false;
    hal::Pose last_measured_{};
    hal::Timestamp last_measured_at_{};
    std::uint32_t expected_command_sequence_ = 0;
    std::uint32_t command_gaps_ = 0; ///< since open()
    std::uint32_t next_status_sequence_ = 0;
    LinearState linear_{};
    AngularState angular_{};
    Eigen::Vector3d goal_position_ = Eigen::Vector3d::Zero();
    Eigen::Quaterniond goal_orientation_ = Eigen::Quaterniond::Identity();
    double jaw_ = 0.0;
    double jaw_goal_ = 0.0;
    Rng noise_rng_{0};
};

} // namespace sb::sim
