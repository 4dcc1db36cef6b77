#pragma once
// DryRunRobotLink: a robot link that sends nothing anywhere, for running
// the control box over a recording (`suturebox run --replay`), where no arm
// is attached and the recording holds no arm poses.
//
// It is an ideal follower: it reports as its measured pose the pose it was
// last commanded (from a start pose given at construction), fresh at every
// poll, and is enabled and homed as soon as it is asked to be. Every
// servo_cp it accepts is kept in a journal (a ring of fixed capacity, made
// at construction) for the run log, read between cycles; when the journal
// is full the oldest entries are not overwritten, the new ones are counted
// as lost. It owns no socket, device or file: transport_sends() is zero by
// construction, and says so to the summary and the tests.
#include <atomic>
#include <cstdint>
#include <vector>

#include "suturebox/hal/robot_link.hpp"

namespace sb::hal {

class DryRunRobotLink final : public RobotLink {
public:
    struct Command {
        Timestamp at{};  ///< the time of the poll before it (the cycle's)
        Pose goal;
        bool jaw = false;     ///< a servo_jaw, not a servo_cp
        double jaw_rad = 0.0;
    };

    /// `start`: the pose it reports before any command (world frame, mm).
    /// `journal_capacity`: commands kept between two reads (> 0).
    explicit DryRunRobotLink(const Pose& start, std::size_t journal_capacity = 4096);

    /// It marks itself: the run says "dry run", never "arm".
    static constexpr bool is_dry_run() noexcept { return true; }

    LengthUnit units() const noexcept override { return LengthUnit::mm; }
    Status open() override { return {}; }
    void close() noexcept override {}
    LinkState poll(Timestamp now) noexcept override;
    Status enable() noexcept override;
    Status disable() noexcept override;
    /// The controller's hold: PAUSED (as SimPsm), until enable().
    Status hold() noexcept override;
    /// Refused unless enabled, as a controller would; otherwise the pose to report from now on.
    Status servo_cp(const Pose& goal) noexcept override;
    Status servo_jaw(double angle_rad) noexcept override;
    MeasuredPose measured_cp() const noexcept override { return {pose_, measured_at_, fresh_}; }
    Status heartbeat(Timestamp now) noexcept override;

    // -- what it was told ----------------------------------------------
    std::uint64_t servo_commands() const noexcept { return servo_commands_; }
    std::uint64_t servo_refused() const noexcept { return servo_refused_; }
    std::uint64_t heartbeats() const noexcept { return heartbeats_; }
    /// Messages that left this process for an arm: none, ever.
    static constexpr std::uint64_t transport_sends() noexcept { return 0; }

    /// Takes the oldest journal entry (between cycles, or from one other
    /// thread: the journal is single-producer, single-consumer).
    bool take(Command& out) noexcept;
    /// Commands the journal had no room for.
    std::uint64_t journal_lost() const noexcept { return journal_lost_; }

private:
    void record(const Command& c) noexcept;

    Pose pose_;
    Timestamp now_{};
    Timestamp measured_at_{};
    bool fresh_ = false;
    LinkState state_{};
    std::uint64_t servo_commands_ = 0, servo_refused_ = 0, heartbeats_ = 0;
    std::vector<Command> journal_;
    std::atomic<std::size_t> written_{0}, read_{0};
    std::uint64_t journal_lost_ = 0;
};

} // namespace sb::hal
