#pragma once
// Configuration, diagnostics and fault-injection vocabulary of the simulated
// PSM (sim_psm.hpp). World frame and units as in world.hpp: mm, seconds,
// radians, z up, the pad around the origin, the robot on the +y side.
#include <cstdint>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"

namespace sb::sim {

/// Axis-aligned Cartesian workspace of the tool tip, world frame, mm.
/// Non-empty: min < max on every axis.
struct WorkspaceBox {
    Eigen::Vector3d min{-90.0, -70.0, 3.0};
    Eigen::Vector3d max{90.0, 90.0, 160.0};

    bool contains(const Eigen::Vector3d& p) const noexcept {
        return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
    }
    Eigen::Vector3d clamp(const Eigen::Vector3d& p) const noexcept { return p.cwiseMax(min).cwiseMin(max); }
};

/// What happens to a servo_cp goal whose position lies outside the box.
enum class OutOfBoxPolicy : std::uint8_t {
    /// The controller moves the goal to the nearest point of the box when it
    /// receives it and counts it (PsmDiagnostics::goals_clamped). servo_cp
    /// succeeds. The dVRK-like default: the arm goes as far as it may.
    clamp,
    /// servo_cp returns Errc::invalid_argument at once, nothing is sent, the
    /// arm keeps its previous goal; counted in PsmDiagnostics::goals_refused.
    refuse,
};

struct PsmConfig {
    WorkspaceBox workspace{};
    OutOfBoxPolicy out_of_box = OutOfBoxPolicy::clamp;

    // Tool-tip limits, enforced by the simulated controller on every tick.
    double max_speed_mm_s = 50.0;            ///< |v| of the tool tip
    double max_accel_mm_s2 = 200.0;          ///< |dv/dt|
    double max_angular_speed_rad_s = 1.0;    ///< |omega|
    double max_angular_accel_rad_s2 = 4.0;   ///< |d omega/dt|

    // Jaw (CRTK jaw/servo_jp): a rate-limited slew inside [min, max].
    double jaw_min_rad = -0.35;
    double jaw_max_rad = 1.4;
    double jaw_max_rate_rad_s = 1.5;

    /// Where the arm is at construction (homing keeps it there). Must lie
    /// inside the workspace; the orientation is normalised.
    Eigen::Vector3d home_position{0.0, 40.0, 100.0};
    Eigen::Quaterniond home_orientation = Eigen::Quaterniond::Identity();
    double home_jaw_rad = 0.0;

    // Controller timing. The controller ticks every control_period_ns from
    // `start` (tick k at start + k * period); it sends one status message
    // (state + measured pose) every telemetry_period_ns, a positive multiple
    // of the control period.
    hal::Timestamp start{0};
    std::int64_t control_period_ns = 1'000'000;     ///< 1 kHz servo loop
    std::int64_t telemetry_period_ns = 2'000'000;   ///< 500 Hz status
    std::int64_t power_up_ns = 500'000'000;         ///< DISABLED -> ENABLED, every enable
    std::int64_t homing_ns = 2'000'000'000;         ///< added to the first enable only
    /// The controller stops the arm when no heartbeat has arrived for this
    /// long while ENABLED. Longer than a 30 Hz host cycle (33 ms) with margin.
    std::int64_t heartbeat_timeout_ns = 100'000'000;
    /// Paused by a missing heartbeat, the arm is disabled this long after the
    /// pause unless the host enabled or disabled it in between: a lost host
    /// gets the arm held, then unpowered (the arm side's own reaction,
    /// docs/safety.md). Heartbeats that come back do not stop it.
    std::int64_t heartbeat_disable_after_ns = 2'000'000'000;

    // The link: one-way delays of host -> controller commands and controller
    // -> host status messages.
    std::int64_t command_latency_ns = 4'000'000;
    std::int64_t telemetry_latency_ns = 4'000'000;

    /// Measurement noise added to measured_cp (not to the true pose):
    /// Gaussian per axis, deterministic from `seed`. 0 = exact.
    double position_noise_mm = 0.0;
    double orientation_noise_rad = 0.0;

    /// Seeds the measurement noise and the drop injection streams.
    std::uint64_t seed = 1;
};

/// Checks a configuration: finite values, positive limits and periods,
/// non-negative delays and noise, a non-empty box containing home, a jaw
/// range containing home, a telemetry period that is a multiple of the
/// control period. Errc::invalid_argument with the first problem found.
Status validate(const PsmConfig& config) noexcept;

/// Counters the simulated controller and link keep about themselves (ground
/// truth for tests and the simulator; the host sees only LinkState).
struct PsmDiagnostics {
    std::uint64_t controller_ticks = 0;
    std::uint32_t goals_clamped = 0;         ///< servo_cp goals moved into the box
    std::uint32_t goals_refused = 0;         ///< servo_cp goals refused (outside the box, refuse policy)
    std::uint32_t jaw_goals_clamped = 0;     ///< servo_jaw goals moved into the jaw range
    std::uint32_t commands_refused = 0;      ///< servo_cp/servo_jaw reaching a controller not ENABLED
    std::uint32_t enables_refused = 0;       ///< enable reaching a controller in FAULT
    std::uint32_t heartbeat_timeouts = 0;
    std::uint32_t heartbeat_disables = 0; ///< paused by a missing heartbeat, then disabled by the arm side
    std::uint32_t faults = 0;                ///< entries into FAULT
    std::uint32_t commands_dropped = 0;      ///< host -> controller messages lost (injection)
    std::uint32_t telemetry_dropped = 0;     ///< controller -> host messages lost (injection)
    std::uint32_t queue_overflows = 0;       ///< messages lost to a full link queue (either way)
    std::uint32_t command_gaps_seen = 0;     ///< command sequence gaps seen by the controller
    std::uint32_t telemetry_gaps_seen = 0;   ///< status sequence gaps seen by the host
};

/// A direction of the link, for fault injection.
enum class LinkDirection : std::uint8_t { to_controller, to_host };

} // namespace sb::sim
