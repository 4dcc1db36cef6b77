#pragma once
// The fast rate group's tasks (every tick): the robot link, the command to
// the arm, and the supervision that closes the cycle. They pass the
// supervisor's checkpoints in this order:
//
//   LinkTask        begin_cycle; poll the link; observe the arm and
//                   the e-stop                                       -> kLinkPolled
//   CommandTask     the goal from the CommandSource, checked and sent;
//                   while stopped: the stop's reaction instead (the
//                   hold streamed, the controller's hold, disable)   -> kCommandSent
//   SuperviseTask   perception timeout; heartbeat to the arm (withheld
//                   while the stop disables the arm)                 -> kHeartbeatSent
//                   end_cycle; kick the watchdog only after a cycle
//                   that passed all its checkpoints
//
// so a task that stalls, is skipped or runs out of order stops the kicks and
// latches the safe stop.
#include <array>

#include "suturebox/hal/estop.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/watchdog.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/runtime/safety_supervisor.hpp"

namespace sb::rt {

inline constexpr int kLinkPolled = 1;
inline constexpr int kCommandSent = 2;
inline constexpr int kHeartbeatSent = 3;
/// The fast cycle's checkpoints, in order (SafetyLimits::checkpoints).
inline constexpr std::array<int, 3> kFastCheckpoints = {kLinkPolled, kCommandSent, kHeartbeatSent};

/// Where the goals come from (the tail-shortening state machine).
class CommandSource {
public:
    virtual ~CommandSource() = default;
    /// The goal for this cycle; false: nothing to send (the arm holds its last goal).
    virtual bool goal(hal::Timestamp now, hal::Pose& out) noexcept = 0;
};

struct FastGroupContext {
    hal::Clock* clock = nullptr;
    hal::RobotLink* link = nullptr;
    SafetySupervisor* supervisor = nullptr;
    hal::SafetyWatchdog* watchdog = nullptr;
    CommandSource* commands = nullptr;
    hal::EStopInput* estop = nullptr; ///< the rig's e-stop button, where it has one
    /// The link's state as LinkTask last polled it (this cycle's, for the
    /// command source).
    hal::LinkState last_state{};
    // What the tasks did (read by tests and the status report):
    std::uint64_t sent = 0;     ///< goals the link accepted
    std::uint64_t held = 0;     ///< hold poses the link accepted
    std::uint64_t refused = 0;  ///< goals the supervisor refused (never sent)
    std::uint64_t kicks = 0;
    std::uint64_t enables = 0;            ///< RobotLink::enable sent for the operator's start
    std::uint64_t hold_requests = 0;      ///< RobotLink::hold the link accepted
    std::uint64_t disable_requests = 0;   ///< RobotLink::disable the link accepted
    std::uint64_t heartbeats_withheld = 0; ///< cycles without a host heartbeat (the stop disabling the arm)
    // The stop's last state request, for its resending (CommandTask):
    StopReaction requested = StopReaction::none;
    hal::Timestamp requested_at{};
    bool request_accepted = false;
};

/// The three tasks share the group's context.
class FastGroupTask : public Task {
public:
    explicit FastGroupTask(FastGroupContext& c) noexcept : c_(c) {}

protected:
    FastGroupContext& c_;
};

class LinkTask final : public FastGroupTask {
public:
    using FastGroupTask::FastGroupTask;
    Status run(const CycleContext& cycle) noexcept override;
};

class CommandTask final : public FastGroupTask {
public:
    using FastGroupTask::FastGroupTask;
    Status run(const CycleContext& cycle) noexcept override;
};

class SuperviseTask final : public FastGroupTask {
public:
    using FastGroupTask::FastGroupTask;
    Status run(const CycleContext& cycle) noexcept override;
};

} // namespace sb::rt
