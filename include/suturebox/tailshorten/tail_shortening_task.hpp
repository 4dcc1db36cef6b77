#pragma once
// The tail-shortening task in the control loop (module 5):
//
//   perception group:  PerceptionTask -> TailShorteningTask (the machine's
//                      step on the newest model)  --ArmTarget-->
//   fast group:        ArmFollower (the CommandTask's CommandSource): moves
//                      the commanded tip towards the target at the target's
//                      speed, at most max_step per tick  --ArmView-->
//
// The two groups may run on different threads (real-time mode), so what
// crosses between them goes through LatestValue slots: the arm as the fast
// group saw it, the target as the machine set it, the operator's command.
// Every goal the follower makes goes through the CommandTask, and so
// through the SafetySupervisor's check_command.
#include <atomic>
#include <cstdint>

#include "suturebox/hal/clock.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/runtime/latest_value.hpp"
#include "suturebox/runtime/safety_supervisor.hpp"
#include "suturebox/tailshorten/tail_shortening.hpp"

namespace sb::tail {

/// Where the task finds the tracker's newest model (the perception task on
/// the rig; a fake in tests). Called in the perception group, after
/// perception ran.
class ModelFeed {
public:
    virtual ~ModelFeed() = default;
    /// The newest model (null: none yet), its capture time and the number
    /// of models delivered so far.
    virtual const recon::ThreadCurve3d* latest(hal::Timestamp& capture, std::uint64_t& count) const noexcept = 0;
};

/// ArmView as plain words, for LatestValue.
struct ArmViewWords {
    std::int64_t measured_at_ns = 0;
    double position[3] = {0.0, 0.0, 0.0};
    double orientation[4] = {1.0, 0.0, 0.0, 0.0}; ///< w, x, y, z
    std::uint8_t valid = 0, state = 0, homed = 0, busy = 0;
};
ArmViewWords to_words(const ArmView& v) noexcept;
ArmView from_words(const ArmViewWords& w) noexcept;

/// ArmTarget as plain words.
struct ArmTargetWords {
    double position[3] = {0.0, 0.0, 0.0};
    double speed_mm_s = 0.0;
    std::uint8_t mode = 0;
};
ArmTargetWords to_words(const ArmTarget& t) noexcept;
ArmTarget from_words(const ArmTargetWords& w) noexcept;

/// The slots between the groups (statically allocated by the application).
struct TaskSlots {
    rt::LatestValue<ArmViewWords> arm;
    rt::LatestValue<ArmTargetWords> target;
    std::atomic<std::uint8_t> command{0}; ///< an OperatorCommand, taken by the task
};

/// The fast group's command source: follows the machine's target.
class ArmFollower final : public rt::CommandSource {
public:
    /// `tick_s`: the fast group's period; at most `max_step_mm` per tick and
    /// `max_speed_mm_s` (set them below the supervisor's max_step and
    /// max_speed, whatever speed a target asks for).
    ArmFollower(const rt::FastGroupContext& fast, TaskSlots& slots, double tick_s, double max_step_mm,
                double max_speed_mm_s) noexcept
        : fast_(fast), slots_(slots), tick_s_(tick_s), max_step_mm_(max_step_mm), max_speed_mm_s_(max_speed_mm_s) {}

    bool goal(hal::Timestamp now, hal::Pose& out) noexcept override;

    /// The commanded tip position (valid once active).
    const Eigen::Vector3d& commanded() const noexcept { return commanded_; }
    bool active() const noexcept { return active_; }

private:
    const rt::FastGroupContext& fast_;
    TaskSlots& slots_;
    double tick_s_;
    double max_step_mm_;
    double max_speed_mm_s_;
    bool active_ = false;
    Eigen::Vector3d commanded_ = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation_ = Eigen::Quaterniond::Identity();
    ArmTarget target_{};
};

/// The perception group's task: one machine step after perception.
class TailShorteningTask final : public rt::Task {
public:
    TailShorteningTask(TailShorteningMachine& machine, const ModelFeed& feed, const hal::Clock& clock,
                       rt::SafetySupervisor& supervisor, TaskSlots& slots) noexcept
        : machine_(machine), feed_(feed), clock_(clock), supervisor_(supervisor), slots_(slots) {}

    Status run(const rt::CycleContext& cycle) noexcept override;

    /// Operator commands (any thread): taken at the task's next run.
    void command(OperatorCommand c) noexcept { slots_.command.store(static_cast<std::uint8_t>(c), std::memory_order_release); }
    /// As command(), but only when the slot is empty: false while an earlier
    /// command waits for the task's run (the slot holds one, so a second one
    /// would replace it unseen). An operator console hands its commands over
    /// one at a time through this.
    bool try_command(OperatorCommand c) noexcept {
        std::uint8_t empty = 0;
        return slots_.command.compare_exchange_strong(empty, static_cast<std::uint8_t>(c), std::memory_order_acq_rel);
    }

    const TailShorteningMachine& machine() const noexcept { return machine_; }

private:
    TailShorteningMachine& machine_;
    const ModelFeed& feed_;
    const hal::Clock& clock_;
    rt::SafetySupervisor& supervisor_;
    TaskSlots& slots_;
    ArmView arm_{};
};

} // namespace sb::tail
