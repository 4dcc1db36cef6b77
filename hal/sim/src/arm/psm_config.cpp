#include "suturebox/sim/psm_config.hpp"

#include <cmath>

namespace sb::sim {

namespace {

bool finite(const Eigen::Vector3d& v) noexcept { return v.allFinite(); }
bool positive(double x) noexcept { return std::isfinite(x) && x > 0.0; }
bool non_negative(double x) noexcept { return std::isfinite(x) && x >= 0.0; }

} // namespace

Status validate(const PsmConfig& c) noexcept {
    const auto bad = [](const char* why) { return fail(Errc::invalid_argument, why); };
    if (!finite(c.workspace.min) || !finite(c.workspace.max)) return bad("PsmConfig: workspace box not finite");
    if (!(c.workspace.min.array() < c.workspace.max.array()).all())
        return bad("PsmConfig: workspace box empty (min must be < max on every axis)");
    if (!positive(c.max_speed_mm_s)) return bad("PsmConfig: max_speed_mm_s must be > 0");
    if (!positive(c.max_accel_mm_s2)) return bad("PsmConfig: max_accel_mm_s2 must be > 0");
    if (!positive(c.max_angular_speed_rad_s)) return bad("PsmConfig: max_angular_speed_rad_s must be > 0");
    if (!positive(c.max_angular_accel_rad_s2)) return bad("PsmConfig: max_angular_accel_rad_s2 must be > 0");
    if (!std::isfinite(c.jaw_min_rad) || !std::isfinite(c.jaw_max_rad) || !(c.jaw_min_rad < c.jaw_max_rad))
        return bad("PsmConfig: jaw range empty or not finite");
    if (!positive(c.jaw_max_rate_rad_s)) return bad("PsmConfig: jaw_max_rate_rad_s must be > 0");
    if (!finite(c.home_position) || !c.workspace.contains(c.home_position))
        return bad("PsmConfig: home_position outside the workspace box");
    const double qn = c.home_orientation.norm();
    if (!c.home_orientation.coeffs().allFinite() || !(qn > 1e-9)) return bad("PsmConfig: home_orientation not a rotation");
    if (!std::isfinite(c.home_jaw_rad) || c.home_jaw_rad < c.jaw_min_rad || c.home_jaw_rad > c.jaw_max_rad)
        return bad("PsmConfig: home_jaw_rad outside the jaw range");
    if (c.control_period_ns <= 0) return bad("PsmConfig: control_period_ns must be > 0");
    if (c.telemetry_period_ns <= 0 || c.telemetry_period_ns % c.control_period_ns != 0)
        return bad("PsmConfig: telemetry_period_ns must be a positive multiple of control_period_ns");
    if (c.power_up_ns < 0 || c.homing_ns < 0) return bad("PsmConfig: power_up_ns and homing_ns must be >= 0");
    if (c.heartbeat_timeout_ns <= 0) return bad("PsmConfig: heartbeat_timeout_ns must be > 0");
    if (c.heartbeat_disable_after_ns <= 0) return bad("PsmConfig: heartbeat_disable_after_ns must be > 0");
    if (c.command_latency_ns < 0 || c.telemetry_latency_ns < 0) return bad("PsmConfig: latencies must be >= 0");
    if (!non_negative(c.position_noise_mm) || !non_negative(c.orientation_noise_rad))
        return bad("PsmConfig: noise must be >= 0");
    return {};
}

} // namespace sb::sim
