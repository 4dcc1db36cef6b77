#pragma once
// The simulated PSM's motion law: small pure functions, one controller tick
// each, fixed-size Eigen only (no heap).
//
// The tool tip is a point with an orientation, tracked in Cartesian space
// (the simulated controller hides the kinematics). Each tick of length dt:
//
//   e      = goal - p,  d = |e|
//   v_des  = e/d * min(v_max, v_stop(d))
//   v     += (v_des - v) limited to |a_max * dt|
//   p     += v * dt
//
// v_stop(d) is the discrete stopping profile: the largest speed from which
// braking by a*dt per tick covers exactly d and ends at rest (the last step
// lands on the goal, the next one stops), so the arm arrives without
// overshoot. Both limits hold on every tick by construction: |v| <= v_max
// because v moves on a straight segment towards v_des (both inside the
// ball), |dv| <= a_max dt by the clamp.
// Orientation follows the same law with the rotation vector of
// goal * q^-1 (world frame) and the angular limits; the jaw slews at its rate.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sb::sim {

struct LinearState {
    Eigen::Vector3d position = Eigen::Vector3d::Zero(); ///< mm
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero(); ///< mm/s
};

struct AngularState {
    Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
    Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero(); ///< rad/s, world frame
};

/// The discrete stopping profile v_stop (see above): braking by accel*dt per
/// tick from it moves exactly `distance` (<= 0 gives 0) before coming to rest.
double stopping_speed(double distance, double accel, double dt) noexcept;

/// Moves `v` towards `v_des` by at most accel*dt (Euclidean norm).
Eigen::Vector3d accel_limited(const Eigen::Vector3d& v, const Eigen::Vector3d& v_des, double accel, double dt) noexcept;

/// One tick towards `goal` under the speed and acceleration limits.
void track(LinearState& s, const Eigen::Vector3d& goal, double max_speed, double max_accel, double dt) noexcept;

/// One tick of braking to rest at `max_accel` (a controlled stop).
void brake(LinearState& s, double max_accel, double dt) noexcept;

/// Rotation vector (axis * angle, angle in [0, pi]) of the unit quaternion `q`.
Eigen::Vector3d rotation_vector(const Eigen::Quaterniond& q) noexcept;
/// Unit quaternion of the rotation vector `r`.
Eigen::Quaterniond quaternion_from_rotation_vector(const Eigen::Vector3d& r) noexcept;

void track(AngularState& s, const Eigen::Quaterniond& goal, double max_speed, double max_accel, double dt) noexcept;
void brake(AngularState& s, double max_accel, double dt) noexcept;

/// Moves `value` towards `goal` by at most rate*dt.
double slew(double value, double goal, double rate, double dt) noexcept;

} // namespace sb::sim
