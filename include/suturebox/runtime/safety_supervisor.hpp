#pragma once
// SafetySupervisor: monitors time and sequence together and latches a safe
// stop on any violation (docs/safety.md lists every fault).
//
// It runs in the fast rate group, every tick, and is told:
//   - the cycle's checkpoints, which must come in the expected order within
//     the cycle's window (begin_cycle / checkpoint / end_cycle);
//   - the arm's state from the robot link every cycle (its heartbeat is
//     consumed with a timeout, a FAULT state is a fault, and its measured
//     pose must stay fresh: an arm that answers while its pose goes stale
//     is a fault too);
//   - when perception delivered a valid thread model (it must, within a
//     timeout, while perception is required);
//   - every command before it is sent (workspace box, speed, step per cycle);
//   - the loop's own faults (a task's overrun counter at its limit, a task
//     error), as the loop's SafetySink, possibly from another rate group's
//     thread.
// The first fault is latched with its reason and time; while latched
// commands are refused, the reaction escalates (stop_reaction(): the hold
// streamed at the checked pose where the arm was measured, then the
// controller's own hold, then the arm disabled; at once disabled when the
// link or the arm cannot be trusted, or the e-stop is pressed), and only
// operator_reset(), with its preconditions met, clears it. No command is
// accepted before the arm has reported a measured pose, and no hold is
// streamed without one (has_hold_pose()): a pose the arm never reported is
// not a place to hold. The hardware
// watchdog may be kicked only after a cycle that passed all its checkpoints
// (watchdog_may_kick): a hung or out-of-order loop stops kicking it.
//
// No heap, no locks: the latch is one atomic word.
#include <atomic>
#include <cstdint>
#include <span>

#include <Eigen/Geometry>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/estop.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"

namespace sb::rt {

enum class Fault : std::uint8_t {
    none = 0,
    loop_overrun_limit,   ///< a task's leaky overrun counter reached its limit
    loop_task_error,      ///< a task returned an error
    checkpoint_order,     ///< a checkpoint out of order, or one missing at the end of a cycle
    checkpoint_late,      ///< a checkpoint after the cycle's window
    arm_heartbeat_lost,   ///< no message from the arm within its timeout
    arm_fault_state,      ///< the controller reports FAULT
    perception_timeout,   ///< no valid thread model within its timeout
    command_outside_workspace,
    command_too_fast,
    command_step_too_large,
    command_not_finite,
    link_bus_off,         ///< the CAN link to the arm is bus-off
    camera_fault,         ///< the camera is gone, or too many frames in a row failed
    arm_pose_stale,       ///< the arm's newest measured pose is older than its timeout (alive or not)
    command_without_pose, ///< a command before the arm reported any measured pose
    estop_pressed,        ///< the rig's e-stop button is pressed
    estop_unreadable,     ///< the e-stop input cannot be read (read as pressed)
};
const char* to_string(Fault f) noexcept;

/// What the fast group does about a latched stop, this cycle
/// (docs/safety.md, "The reaction"). It escalates, never the other way,
/// until the operator's reset.
enum class StopReaction : std::uint8_t {
    none,            ///< no stop: goals as usual
    stream_hold,     ///< servo_cp at the hold pose: the arm brought to rest where it was measured (stop category 2)
    controller_hold, ///< the controller's own hold (RobotLink::hold); nothing streamed
    disable,         ///< the arm disabled (RobotLink::disable, repeated until it reports DISABLED); nothing
                     ///< streamed and the host heartbeat withheld, so that the arm side's own timeout
                     ///< disables it even when every request is lost (stop category 1)
};
const char* to_string(StopReaction r) noexcept;

struct SafetyLimits {
    /// The checkpoints of one fast cycle, in order (ids chosen by the caller).
    std::span<const int> checkpoints;
    std::int64_t checkpoint_window_ns = 800'000;  ///< after the cycle's deadline
    std::int64_t arm_heartbeat_timeout_ns = 20'000'000; ///< the dVRK cuts power at 30 ms
    /// The newest measured pose (its measured_at) may be this old. Longer
    /// than the heartbeat timeout plus the link's telemetry latency, so that
    /// a silent arm is reported as a lost heartbeat, and an arm that keeps
    /// answering with a frozen or late pose as a stale pose.
    std::int64_t arm_pose_timeout_ns = 30'000'000;
    std::int64_t perception_timeout_ns = 500'000'000;
    Eigen::AlignedBox3d workspace;                ///< commands must lie inside (the link's units)
    double max_speed = 50.0;                      ///< link units per second between commands
    double max_step = 1.0;                        ///< link units between consecutive commands
    int max_bad_frames = 5;                       ///< camera frames in a row that may fail (timeout, drop, corrupt)
    /// The reaction's escalation (docs/safety.md): the hold is streamed this
    /// long after the stop is first seen (the arm at rest: the dVRK brakes a
    /// tool at 50 mm/s within tens of ms), then the controller holds on its
    /// own, and the arm is disabled this long after the stop was first seen.
    std::int64_t hold_stream_ns = 500'000'000;
    std::int64_t disable_after_ns = 2'000'000'000;
    /// A hold or disable request is sent again this often until the arm
    /// reports it done (a lost frame is not the end of it).
    std::int64_t state_request_resend_ns = 20'000'000;
};

struct LatchedFault {
    Fault fault = Fault::none;
    const char* detail = "";  ///< a static string: the group/task or the checkpoint
    hal::Timestamp at{};
};

class SafetySupervisor final : public SafetySink {
public:
    /// Start-up: the limits are copied except `checkpoints`, which must
    /// outlive the supervisor.
    explicit SafetySupervisor(const SafetyLimits& limits) noexcept;

    // -- the fast cycle ---------------------------------------------------
    void begin_cycle(hal::Timestamp deadline) noexcept;
    void checkpoint(int id, hal::Timestamp now) noexcept;
    /// Closes the cycle: every checkpoint must have been passed. Returns
    /// watchdog_may_kick().
    bool end_cycle(hal::Timestamp now) noexcept;
    /// True when the last cycle passed all its checkpoints in order and in time.
    bool watchdog_may_kick() const noexcept { return cycle_complete_; }

    /// The arm's state from RobotLink::poll and its measured pose.
    void observe_arm(const hal::LinkState& state, const hal::MeasuredPose& measured, hal::Timestamp now) noexcept;
    /// Perception must deliver while required (the state machine needs the thread).
    void require_perception(bool required, hal::Timestamp now) noexcept;
    void perception_delivered(hal::Timestamp now) noexcept;
    void check_perception(hal::Timestamp now) noexcept;
    /// The outcome of every camera grab (perception group): a device fault
    /// latches at once, more than max_bad_frames failed grabs in a row too.
    void camera_frame(hal::FrameStatus status, hal::Timestamp now) noexcept;
    /// The e-stop input's reading (fast group, every cycle, where the rig
    /// has one): pressed latches estop_pressed, unknown estop_unreadable.
    void observe_estop(hal::EStopState state, hal::Timestamp now) noexcept;

    /// Checks a command before it is sent; false (and the fault latched)
    /// when it may not be sent, or while a stop is latched.
    bool check_command(const hal::Pose& goal, hal::Timestamp now) noexcept;

    /// SafetySink: the loop's faults, from any rate group's thread.
    void on_loop_fault(const char* group, const char* task, const char* what, hal::Timestamp now) noexcept override;

    const SafetyLimits& limits() const noexcept { return limits_; }
    bool stopped() const noexcept { return latched_code_.load(std::memory_order_acquire) != 0; }
    LatchedFault latched() const noexcept;
    /// Where the arm is told to hold while stopped: its last measured pose
    /// when the fast cycle first saw the stop. Fast-group code only; valid
    /// only when has_hold_pose().
    const hal::Pose& hold_pose() noexcept;
    /// False until the arm has reported a measured pose: then there is no
    /// place to hold, and nothing may be streamed to the arm.
    bool has_hold_pose() const noexcept { return have_measured_; }
    /// The reaction to the latched stop this cycle (fast group only): on the
    /// first cycle of a stop it is chosen, then it escalates with time and
    /// with what the arm and the e-stop show (docs/safety.md). The hold is
    /// streamed only where the pose passes the hold's check: measured,
    /// fresh (within arm_pose_timeout_ns) and inside the workspace box.
    StopReaction stop_reaction(hal::Timestamp now) noexcept;
    /// The reaction chosen by the last stop_reaction() (none before any).
    StopReaction reaction() const noexcept { return reaction_; }
    /// The host heartbeat is not sent while the arm is being disabled.
    bool heartbeat_withheld() const noexcept { return reaction_ == StopReaction::disable; }
    /// The operator's explicit reset (fast group's thread, or lockstep):
    /// clears the latch only when it is safe to go on: the e-stop released
    /// (where one is wired), and the arm heard within its timeout with a
    /// fresh measured pose, not in FAULT, the link not bus-off. Refused with the
    /// reason otherwise, and the stop holds. A cause that is still there
    /// latches again at its next check. The arm stays as the reaction left
    /// it (disabled, held): enabling it again is the operator's start.
    Status operator_reset(hal::Timestamp now) noexcept;
    /// The operator's reset from another thread (the session's): taken by
    /// the fast group at its next cycle (serve_reset_request), which runs
    /// operator_reset there; its outcome in reset_outcome().
    void request_reset() noexcept { reset_requested_.store(true, std::memory_order_release); }
    /// Fast group (LinkTask, after observing the arm and the e-stop).
    void serve_reset_request(hal::Timestamp now) noexcept;
    struct ResetOutcome {
        std::uint32_t served = 0;    ///< requests served so far
        const char* refused = nullptr; ///< the last one's refusal; nullptr: taken
    };
    /// The operator's start asks for the arm's power (any thread): the fast
    /// group sends RobotLink::enable at its next cycle, on the link's own
    /// thread and only while no stop is latched (take_enable_request). A
    /// request made while stopped is dropped and counted.
    void request_enable() noexcept { enable_requested_.store(true, std::memory_order_release); }
    /// Fast group: true once per request when the arm may be enabled now.
    bool take_enable_request() noexcept;
    std::uint32_t enable_requests_refused() const noexcept { return enables_refused_.load(std::memory_order_acquire); }
    ResetOutcome reset_outcome() const noexcept {
        return {resets_served_.load(std::memory_order_acquire), reset_refused_.load(std::memory_order_acquire)};
    }

    /// Latches `fault` unless one is latched already (the first one counts).
    void latch(Fault fault, const char* detail, hal::Timestamp now) noexcept;

private:
    SafetyLimits limits_;
    std::atomic<int> latched_code_{0};
    std::atomic<const char*> latched_detail_{""};
    std::atomic<std::int64_t> latched_at_{0};
    hal::Pose hold_{};
    bool hold_taken_ = false;
    hal::Pose last_measured_{};
    bool have_measured_ = false;
    /// The pose's age counts from here: the newest pose's measured_at, and
    /// before the first pose the first observe_arm.
    hal::Timestamp pose_since_{};
    bool observing_ = false; ///< observe_arm has been called
    hal::Timestamp observing_since_{}; ///< its first call: the heartbeat's start before the arm's first message
    /// Why the arm or its link cannot be trusted as of the last observe_arm
    /// (nullptr: trusted): no message within the timeout, a stale pose,
    /// FAULT, bus-off. A stop escalates to disable while it is set.
    const char* arm_untrusted_ = "reset refused: the arm has not been observed yet";
    bool estop_wired_ = false;
    hal::EStopState estop_ = hal::EStopState::released;
    std::atomic<bool> reset_requested_{false};
    std::atomic<bool> enable_requested_{false};
    std::atomic<std::uint32_t> enables_refused_{0};
    std::atomic<const char*> reset_refused_{nullptr};
    std::atomic<std::uint32_t> resets_served_{0};
    // The reaction (fast group only):
    StopReaction reaction_ = StopReaction::none;
    hal::Timestamp reaction_since_{};
    // The cycle's sequence:
    hal::Timestamp deadline_{};
    std::size_t next_checkpoint_ = 0;
    bool in_cycle_ = false;
    bool cycle_ok_ = false;
    bool cycle_complete_ = false;
    // Perception: written by the perception group's thread (perception_delivered,
    // require_perception), read by the fast group's (check_perception), so atomic.
    std::atomic<bool> perception_required_{false};
    int bad_frames_ = 0; ///< camera grabs in a row that failed (perception group's thread)
    std::atomic<std::int64_t> perception_since_ns_{0};
    // Commands:
    bool have_command_ = false;
    hal::Pose last_command_{};
    hal::Timestamp last_command_at_{};
};

} // namespace sb::rt
