#pragma once
// Test fakes of the HAL with fault injection: a robot link whose arm can go
// silent, fault, or refuse commands, and a watchdog that records its kicks
// and trips on its own time base. Header-only, allocation-free after
// construction; the tests of the loop and the safety supervisor drive them.
#include <cstdint>

#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/watchdog.hpp"

namespace sb::hal {

class FakeRobotLink final : public RobotLink {
public:
    // -- fault injection ---------------------------------------------------
    bool silent = false;        ///< the arm stops answering (no messages, last_message_at frozen)
    bool arm_fault = false;     ///< the controller reports FAULT
    bool refuse_commands = false; ///< servo_cp fails (a full transmit queue, a bus-off link)
    // -- what the link saw ------------------------------------------------
    std::uint64_t servo_calls = 0;
    std::uint64_t heartbeats = 0;
    Pose last_goal{};
    Pose measured{};            ///< what measured_cp() reports

    LengthUnit units() const noexcept override { return LengthUnit::mm; }
    Status open() override { return {}; }
    void close() noexcept override {}
    LinkState poll(Timestamp now) noexcept override {
        if (!silent) state_.last_message_at = now;
        state_.operating_state = arm_fault ? OperatingState::fault : state_.operating_state;
        return state_;
    }
    Status enable() noexcept override {
        if (!arm_fault) state_.operating_state = OperatingState::enabled;
        return {};
    }
    Status disable() noexcept override {
        state_.operating_state = OperatingState::disabled;
        return {};
    }
    Status servo_cp(const Pose& goal) noexcept override {
        if (refuse_commands) return fail(Errc::device_fault, "injected: the link refused the command");
        ++servo_calls;
        last_goal = goal;
        return {};
    }
    Status servo_jaw(double) noexcept override { return {}; }
    MeasuredPose measured_cp() const noexcept override { return {measured, state_.last_message_at, !silent}; }
    Status heartbeat(Timestamp) noexcept override {
        ++heartbeats;
        return {};
    }

private:
    LinkState state_{};
};

/// Trips when it is not kicked within its timeout, measured on the kicks'
/// own timestamps and on check(now) (the test's time).
class FakeWatchdog final : public SafetyWatchdog {
public:
    std::uint64_t kicks = 0;
    Timestamp last_kick{};

    Status arm(std::int64_t timeout_ns) override {
        if (timeout_ns <= 0) return fail(Errc::invalid_argument, "watchdog timeout must be positive");
        timeout_ns_ = timeout_ns;
        armed_ = true;
        return {};
    }
    Status kick(Timestamp now) noexcept override {
        check(now);
        if (tripped_) return fail(Errc::device_fault, "the watchdog has tripped");
        ++kicks;
        last_kick = now;
        return {};
    }
    Status disarm() noexcept override {
        armed_ = false;
        return {};
    }
    /// Trips when `now` is past the last kick by more than the timeout.
    void check(Timestamp now) noexcept {
        if (armed_ && kicks > 0 && now - last_kick > timeout_ns_) tripped_ = true;
    }
    bool has_tripped() const noexcept override { return tripped_; }

private:
    std::int64_t timeout_ns_ = 0;
    bool armed_ = false;
    bool tripped_ = false;
};

} // namespace sb::hal
