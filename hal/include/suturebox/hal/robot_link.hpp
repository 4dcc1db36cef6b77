#pragma once
// Robot link HAL: the connection to one dVRK patient-side manipulator (PSM).
//
// Names follow CRTK (the Collaborative Robotics Toolkit conventions the dVRK
// uses): `servo_cp` streams a Cartesian set-point, `measured_cp` reads the
// measured Cartesian pose, the operating state is DISABLED / ENABLED / PAUSED
// / FAULT, and `enable`/`disable` request state changes. The controller side
// stops the arm by itself when our heartbeat stops (as the dVRK's own IO
// watchdog does), so `heartbeat` must be sent every cycle.
//
// Backends: the simulated PSM, the SocketCAN driver, test fakes. Poses are in
// the robot/world frame (z up) in the link's configured length unit.
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/core/result.hpp"
#include "suturebox/core/units.hpp"
#include "suturebox/hal/clock.hpp"

namespace sb::hal {

enum class OperatingState : std::uint8_t { disabled, enabled, paused, fault };

constexpr const char* to_string(OperatingState s) noexcept {
    switch (s) {
        case OperatingState::disabled: return "DISABLED";
        case OperatingState::enabled: return "ENABLED";
        case OperatingState::paused: return "PAUSED";
        case OperatingState::fault: return "FAULT";
    }
    return "UNKNOWN";
}

/// A rigid pose: position and orientation of the tool tip in the world frame.
struct Pose {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

/// A measured pose with its timestamp, as reported by the controller.
struct MeasuredPose {
    Pose pose;
    Timestamp measured_at{};
    bool is_fresh = false; ///< false when no new measurement arrived since the last read
};

/// The controller's state as last reported.
struct LinkState {
    OperatingState operating_state = OperatingState::disabled;
    bool is_homed = false;
    bool is_busy = false;                ///< a state transition is in progress
    Timestamp last_message_at{};         ///< last message from the controller (meaningful once `heard`)
    bool heard = false;                  ///< a message came from the controller since the link opened
    std::uint32_t messages_dropped = 0;  ///< sequence gaps seen since start
    bool bus_off = false;                ///< the link itself is down (CAN bus-off); nothing can reach the arm
};

class RobotLink {
public:
    virtual ~RobotLink() = default;

    /// Workspace length unit of poses sent and received.
    virtual LengthUnit units() const noexcept = 0;

    /// Connects to the controller. Start-up only: may allocate, may block.
    virtual Status open() = 0;
    virtual void close() noexcept = 0;

    /// Handles every message the controller has sent since the last call
    /// (bounded: at most a fixed number per call) and returns the state.
    virtual LinkState poll(Timestamp now) noexcept = 0;

    /// Requests ENABLED (powers the arm) / DISABLED. Completion shows in poll().
    virtual Status enable() noexcept = 0;
    virtual Status disable() noexcept = 0;
    /// CRTK hold: the controller stops the arm and keeps it where it is on
    /// its own, powered, with no set-point streamed (the safe stop's second
    /// stage, docs/safety.md). Leaving it needs enable().
    virtual Status hold() noexcept = 0;

    /// Streams a Cartesian set-point (CRTK servo_cp). The controller applies
    /// its own speed/acceleration limits and refuses it unless ENABLED.
    virtual Status servo_cp(const Pose& goal) noexcept = 0;

    /// Sets the gripper jaw opening angle in radians (CRTK jaw/servo_jp).
    virtual Status servo_jaw(double angle_rad) noexcept = 0;

    /// Latest measured tool pose (CRTK measured_cp).
    virtual MeasuredPose measured_cp() const noexcept = 0;

    /// Tells the controller we are alive. Must be called every cycle; a
    /// missing heartbeat makes the controller stop the arm.
    virtual Status heartbeat(Timestamp now) noexcept = 0;
};

} // namespace sb::hal
