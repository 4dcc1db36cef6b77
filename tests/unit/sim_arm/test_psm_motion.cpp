// The motion law: speed, acceleration, angular and jaw limits on the true
// tool-tip pose, sampled every controller tick over long moves.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "psm_harness.hpp"
#include "suturebox/sim/psm_motion.hpp"

using namespace sb::sim;
using namespace sb::sim::test;

namespace {

Eigen::Quaterniond rot(double angle, const Eigen::Vector3d& axis) {
    return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

} // namespace

TEST_CASE("braking from the discrete stopping speed covers exactly the distance") {
    const double a = 200.0, dt = 1e-3;
    for (double d : {1e-6, 2e-4, 1e-3, 0.01, 0.5, 3.0, 6.25, 40.0}) {
        // The speeds of the stop: v, v - a dt, ..., down to 0.
        double v = stopping_speed(d, a, dt);
        double travelled = 0.0;
        while (v > 0.0) {
            travelled += v * dt;
            v = std::max(0.0, v - a * dt);
        }
        CHECK(travelled == Approx(d).epsilon(1e-12));
    }
    CHECK(stopping_speed(0.0, a, dt) == 0.0);
    CHECK(stopping_speed(-1.0, a, dt) == 0.0);
}

TEST_CASE("rotation vectors and quaternions round trip") {
    const Eigen::Vector3d cases[] = {Eigen::Vector3d(0.1, -0.2, 0.3), Eigen::Vector3d(0, 0, 3.0),
                                     Eigen::Vector3d(1e-9, 0, 0), Eigen::Vector3d::Zero()};
    for (const Eigen::Vector3d& r : cases) {
        const Eigen::Vector3d back = rotation_vector(quaternion_from_rotation_vector(r));
        CHECK((back - r).norm() < 1e-12);
    }
    // q and -q are one rotation: the shorter vector comes back.
    const Eigen::Quaterniond q = quaternion_from_rotation_vector(Eigen::Vector3d(0, 0.5, 0));
    CHECK((rotation_vector(Eigen::Quaterniond(-q.coeffs())) - Eigen::Vector3d(0, 0.5, 0)).norm() < 1e-12);
}

TEST_CASE("speed and acceleration limits are never exceeded over a long move") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    const double dt = 1e-3;
    // Goals that jump while the arm is moving: reversals, corners, short hops,
    // orientation changes of up to 150 degrees about changing axes.
    const Pose goals[] = {
        pose_at(80, -60, 150, rot(1.2, {0, 0, 1})), pose_at(-80, 80, 10, rot(-1.0, {1, 1, 0})),
        pose_at(-80, 80, 10.5, rot(2.6, {0, 1, 0})), pose_at(0, 0, 50), pose_at(85, 85, 155, rot(0.3, {1, 0, 0})),
        pose_at(-85, -65, 5, rot(-2.0, {1, -1, 1})), pose_at(10, 10, 80, rot(0.5, {0, 0, 1})),
    };
    std::vector<Pose> truth;
    std::vector<double> jaw;
    truth.push_back(h.psm->true_pose());
    jaw.push_back(h.psm->true_jaw());
    int hold_ms[] = {1700, 900, 400, 2500, 3100, 700, 6000};
    for (int g = 0; g < 7; ++g) {
        REQUIRE(h.psm->servo_cp(goals[g]).has_value());
        REQUIRE(h.psm->servo_jaw(g % 2 ? 1.3 : -0.3).has_value());
        for (int i = 0; i < hold_ms[g]; ++i) {
            REQUIRE(h.step());
            truth.push_back(h.psm->true_pose());
            jaw.push_back(h.psm->true_jaw());
        }
    }
    double max_v = 0, max_a = 0, max_w = 0, max_alpha = 0, max_jaw_rate = 0;
    for (std::size_t k = 2; k < truth.size(); ++k) {
        const Eigen::Vector3d v1 = (truth[k - 1].position - truth[k - 2].position) / dt;
        const Eigen::Vector3d v2 = (truth[k].position - truth[k - 1].position) / dt;
        const Eigen::Vector3d w1 = rotation_vector(truth[k - 1].orientation * truth[k - 2].orientation.conjugate()) / dt;
        const Eigen::Vector3d w2 = rotation_vector(truth[k].orientation * truth[k - 1].orientation.conjugate()) / dt;
        max_v = std::max(max_v, v2.norm());
        max_a = std::max(max_a, (v2 - v1).norm() / dt);
        max_w = std::max(max_w, w2.norm());
        max_alpha = std::max(max_alpha, (w2 - w1).norm() / dt);
        max_jaw_rate = std::max(max_jaw_rate, std::abs(jaw[k] - jaw[k - 1]) / dt);
    }
    INFO("max speed " << max_v << " accel " << max_a << " angular " << max_w << " angular accel " << max_alpha
                      << " jaw rate " << max_jaw_rate);
    CHECK(max_v <= c.max_speed_mm_s * (1 + 1e-9));
    CHECK(max_a <= c.max_accel_mm_s2 * (1 + 1e-6));
    CHECK(max_w <= c.max_angular_speed_rad_s * (1 + 1e-6));
    CHECK(max_alpha <= c.max_angular_accel_rad_s2 * (1 + 1e-3));
    CHECK(max_jaw_rate <= c.jaw_max_rate_rad_s * (1 + 1e-9));
    // Not vacuous: the long hops reach the limits.
    CHECK(max_v > 0.99 * c.max_speed_mm_s);
    CHECK(max_a > 0.99 * c.max_accel_mm_s2);
    CHECK(max_w > 0.99 * c.max_angular_speed_rad_s);
    CHECK(max_jaw_rate > 0.99 * c.jaw_max_rate_rad_s);
    // And the arm arrives: on the last goal, at rest.
    CHECK((h.psm->true_pose().position - goals[6].position).norm() < 1e-9);
    CHECK(h.psm->true_pose().orientation.angularDistance(goals[6].orientation) < 1e-9);
    CHECK(h.psm->true_velocity().norm() < 1e-9);
    CHECK(h.psm->true_jaw() == Approx(-0.3));
}

TEST_CASE("limits scale with the configuration") {
    PsmConfig c;
    c.max_speed_mm_s = 10.0;
    c.max_accel_mm_s2 = 30.0;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(-80, -60, 20)).has_value());
    Eigen::Vector3d prev = h.psm->true_pose().position, prev_v = Eigen::Vector3d::Zero();
    double max_v = 0, max_a = 0;
    for (int i = 0; i < 17000; ++i) {
        REQUIRE(h.step());
        const Eigen::Vector3d p = h.psm->true_pose().position;
        const Eigen::Vector3d v = (p - prev) / 1e-3;
        max_v = std::max(max_v, v.norm());
        max_a = std::max(max_a, (v - prev_v).norm() / 1e-3);
        prev = p;
        prev_v = v;
    }
    CHECK(max_v <= 10.0 * (1 + 1e-9));
    CHECK(max_v > 9.9);
    CHECK(max_a <= 30.0 * (1 + 1e-6));
    CHECK((h.psm->true_pose().position - Eigen::Vector3d(-80, -60, 20)).norm() < 1e-9);
}
