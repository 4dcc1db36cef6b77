#include "suturebox/sim/psm_motion.hpp"

#include <algorithm>
#include <cmath>

namespace sb::sim {

double stopping_speed(double distance, double accel, double dt) noexcept {
    if (!(distance > 0.0)) return 0.0;
    // In units of one tick's speed change (accel * dt): a speed m + f (m an
    // integer, 0 <= f < 1) brakes through m + f, m - 1 + f, ..., f and then
    // to 0, covering accel dt^2 (m (m + 1) / 2 + (m + 1) f). Invert for m, f.
    const double u = distance / (accel * dt * dt);
    double m = std::floor(0.5 * (std::sqrt(1.0 + 8.0 * u) - 1.0));
    while (m > 0.0 && 0.5 * m * (m + 1.0) > u) m -= 1.0;      // rounding guards
    while (0.5 * (m + 1.0) * (m + 2.0) <= u) m += 1.0;
    const double f = (u - 0.5 * m * (m + 1.0)) / (m + 1.0);
    return accel * dt * (m + f);
}

Eigen::Vector3d accel_limited(const Eigen::Vector3d& v, const Eigen::Vector3d& v_des, double accel,
                              double dt) noexcept {
    const Eigen::Vector3d dv = v_des - v;
    const double n = dv.norm();
    const double max_dv = accel * dt;
    if (n <= max_dv) return v_des;
    return v + dv * (max_dv / n);
}

namespace {

// v_des of the tracking law for an error vector e (goal minus current).
Eigen::Vector3d desired_velocity(const Eigen::Vector3d& e, double max_speed, double max_accel, double dt) noexcept {
    const double d = e.norm();
    if (d == 0.0) return Eigen::Vector3d::Zero();
    const double speed = std::min(max_speed, stopping_speed(d, max_accel, dt));
    return e * (speed / d);
}

} // namespace

void track(LinearState& s, const Eigen::Vector3d& goal, double max_speed, double max_accel, double dt) noexcept {
    const Eigen::Vector3d v_des = desired_velocity(goal - s.position, max_speed, max_accel, dt);
    s.velocity = accel_limited(s.velocity, v_des, max_accel, dt);
    s.position += s.velocity * dt;
}

void brake(LinearState& s, double max_accel, double dt) noexcept {
    s.velocity = accel_limited(s.velocity, Eigen::Vector3d::Zero(), max_accel, dt);
    s.position += s.velocity * dt;
}

Eigen::Vector3d rotation_vector(const Eigen::Quaterniond& q_in) noexcept {
    // Shortest rotation: q and -q are the same rotation.
    const Eigen::Quaterniond q = q_in.w() < 0.0 ? Eigen::Quaterniond(-q_in.coeffs()) : q_in;
    const Eigen::Vector3d u = q.vec();
    const double s = u.norm();
    if (s == 0.0) return Eigen::Vector3d::Zero();
    const double angle = 2.0 * std::atan2(s, q.w());
    return u * (angle / s);
}

Eigen::Quaterniond quaternion_from_rotation_vector(const Eigen::Vector3d& r) noexcept {
    const double angle = r.norm();
    if (angle == 0.0) return Eigen::Quaterniond::Identity();
    const double h = 0.5 * angle;
    const Eigen::Vector3d u = r * (std::sin(h) / angle);
    return Eigen::Quaterniond(std::cos(h), u.x(), u.y(), u.z());
}

void track(AngularState& s, const Eigen::Quaterniond& goal, double max_speed, double max_accel, double dt) noexcept {
    const Eigen::Vector3d e = rotation_vector(goal * s.orientation.conjugate());
    const Eigen::Vector3d w_des = desired_velocity(e, max_speed, max_accel, dt);
    s.angular_velocity = accel_limited(s.angular_velocity, w_des, max_accel, dt);
    s.orientation = (quaternion_from_rotation_vector(s.angular_velocity * dt) * s.orientation).normalized();
}

void brake(AngularState& s, double max_accel, double dt) noexcept {
    s.angular_velocity = accel_limited(s.angular_velocity, Eigen::Vector3d::Zero(), max_accel, dt);
    s.orientation = (quaternion_from_rotation_vector(s.angular_velocity * dt) * s.orientation).normalized();
}

double slew(double value, double goal, double rate, double dt) noexcept {
    const double step = rate * dt;
    return value + std::clamp(goal - value, -step, step);
}

} // namespace sb::sim
