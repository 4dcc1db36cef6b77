// The simulated PSM's host-visible behaviour: workspace box, states and
// refusals, latency, heartbeat stop, configuration checks.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "psm_harness.hpp"

using namespace sb::sim;
using namespace sb::sim::test;
using sb::Errc;

TEST_CASE("goals outside the workspace box are clamped and counted") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(200, -10, 300)).has_value());
    // The path to the clamped goal stays in the box (to rounding: the last
    // tick lands on the face).
    double outside = 0.0;
    for (int i = 0; i < 6000; ++i) {
        REQUIRE(h.step());
        const Eigen::Vector3d p = h.psm->true_pose().position;
        outside = std::max(outside, (p - c.workspace.clamp(p)).norm());
    }
    CHECK(outside < 1e-9);
    CHECK((h.psm->true_pose().position - Eigen::Vector3d(90, -10, 160)).norm() < 1e-9);
    CHECK(h.psm->diagnostics().goals_clamped == 1);
    CHECK(h.psm->diagnostics().goals_refused == 0);
    // Jaw goals outside the jaw range are clamped too.
    REQUIRE(h.psm->servo_jaw(3.0).has_value());
    REQUIRE(h.run_for(2000 * kMs));
    CHECK(h.psm->true_jaw() == c.jaw_max_rad);
    CHECK(h.psm->diagnostics().jaw_goals_clamped == 1);
}

TEST_CASE("with the refuse policy goals outside the box are refused and the arm holds") {
    PsmConfig c;
    c.out_of_box = OutOfBoxPolicy::refuse;
    Harness h(c);
    h.enable();
    const Eigen::Vector3d start = h.psm->true_pose().position;
    const auto r = h.psm->servo_cp(pose_at(0, 0, 1.0)); // below z_min
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().code == Errc::invalid_argument);
    REQUIRE(h.run_for(500 * kMs));
    CHECK(h.psm->true_pose().position == start);
    CHECK(h.psm->diagnostics().goals_refused == 1);
    CHECK(h.psm->diagnostics().goals_clamped == 0);
    // A goal on the boundary is inside.
    CHECK(h.psm->servo_cp(pose_at(90, 90, 3.0)).has_value());
}

TEST_CASE("enable powers up and homes before ENABLED and servo commands are refused until then") {
    PsmConfig c;
    auto made = SimPsm::create(c);
    REQUIRE(made.has_value());
    SimPsm& psm = **made;
    // Link closed: everything but poll is refused.
    CHECK(psm.enable().error().code == Errc::not_ready);
    CHECK(psm.heartbeat(Timestamp{0}).error().code == Errc::not_ready);
    CHECK(psm.servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);

    Harness h(c);
    REQUIRE(h.step());
    CHECK(h.link.operating_state == OperatingState::disabled);
    CHECK_FALSE(h.link.is_homed);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);
    CHECK(h.psm->servo_jaw(0.5).error().code == Errc::not_ready);

    const Timestamp asked = h.now;
    REQUIRE(h.psm->enable().has_value());
    REQUIRE(h.run_for(100 * kMs));
    CHECK(h.link.operating_state == OperatingState::disabled);
    CHECK(h.link.is_busy);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);
    REQUIRE(h.run_until(OperatingState::enabled));
    const std::int64_t took = h.now - asked;
    const std::int64_t expected = c.command_latency_ns + c.power_up_ns + c.homing_ns + c.telemetry_latency_ns;
    CHECK(took >= expected);
    CHECK(took <= expected + c.telemetry_period_ns + 2 * c.control_period_ns);
    CHECK(h.link.is_homed);
    CHECK(h.psm->controller_state() == OperatingState::enabled);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).has_value());
    CHECK(h.psm->servo_jaw(0.5).has_value());
    // Bad goals are refused with invalid_argument.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    CHECK(h.psm->servo_cp(pose_at(nan, 0, 50)).error().code == Errc::invalid_argument);
    Pose zero_q = pose_at(0, 0, 50);
    zero_q.orientation.coeffs().setZero();
    CHECK(h.psm->servo_cp(zero_q).error().code == Errc::invalid_argument);
    CHECK(h.psm->servo_jaw(nan).error().code == Errc::invalid_argument);

    // disable -> DISABLED; a second enable needs no homing.
    REQUIRE(h.psm->disable().has_value());
    REQUIRE(h.run_until(OperatingState::disabled));
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);
    const Timestamp again = h.now;
    h.enable();
    CHECK(h.now - again <= c.command_latency_ns + c.power_up_ns + c.telemetry_latency_ns + c.telemetry_period_ns +
                               2 * c.control_period_ns);
}

TEST_CASE("disable brakes a moving arm within the acceleration limit") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(-90, -70, 10)).has_value());
    REQUIRE(h.run_for(1500 * kMs));
    REQUIRE(h.psm->true_velocity().norm() == Approx(c.max_speed_mm_s));
    REQUIRE(h.psm->disable().has_value());
    Eigen::Vector3d prev_v = h.psm->true_velocity();
    double max_a = 0;
    bool saw_busy_disabled = false;
    int ms = 0;
    for (; ms < 1000 && !h.psm->true_velocity().isZero(0.0); ++ms) {
        REQUIRE(h.step());
        max_a = std::max(max_a, (h.psm->true_velocity() - prev_v).norm() / 1e-3);
        prev_v = h.psm->true_velocity();
        saw_busy_disabled = saw_busy_disabled || (h.link.operating_state == OperatingState::disabled && h.link.is_busy);
    }
    CHECK(max_a <= c.max_accel_mm_s2 * (1 + 1e-9));
    // latency + v/a, to the tick
    CHECK(ms <= (c.command_latency_ns + 250 * kMs) / kMs + 2);
    CHECK(saw_busy_disabled);
    REQUIRE(h.run_until(OperatingState::disabled));
    CHECK(h.psm->controller_state() == OperatingState::disabled);
}

TEST_CASE("a goal takes effect only after the command latency and feedback lags by the telemetry latency") {
    PsmConfig c;
    c.command_latency_ns = 20 * kMs;
    c.telemetry_latency_ns = 15 * kMs;
    Harness h(c);
    h.enable();
    const Eigen::Vector3d home = h.psm->true_pose().position;
    const Timestamp sent = h.now; // servo_cp is stamped with the host's last poll/heartbeat time
    REQUIRE(h.psm->servo_cp(pose_at(0, 0, 100)).has_value());
    // Up to one tick before the goal arrives, nothing moves.
    REQUIRE(h.psm->advance(sent + (c.command_latency_ns - kMs)).has_value());
    CHECK(h.psm->true_pose().position == home);
    CHECK(h.psm->true_velocity().isZero(0.0));
    // The tick at which it arrives starts the move.
    REQUIRE(h.psm->advance(sent + c.command_latency_ns).has_value());
    CHECK(h.psm->true_velocity().norm() > 0.0);
    h.now = sent + c.command_latency_ns;
    REQUIRE(h.run_for(200 * kMs));
    const auto m = h.psm->measured_cp();
    CHECK(m.is_fresh);
    CHECK(h.now - m.measured_at >= c.telemetry_latency_ns);
    CHECK(h.now - m.measured_at < c.telemetry_latency_ns + c.telemetry_period_ns);
    CHECK(h.now - h.link.last_message_at < c.telemetry_period_ns);
    // The measured pose is the true pose at measured_at (no noise configured):
    // the arm moves, so it is behind the true pose now.
    CHECK((m.pose.position - h.psm->true_pose().position).norm() > 0.1);
}

TEST_CASE("the controller stops the arm when heartbeats cease and resuming needs enable") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    const Eigen::Vector3d far(-90, -70, 10);
    REQUIRE(h.psm->servo_cp(pose_at(far.x(), far.y(), far.z())).has_value());
    REQUIRE(h.run_for(1500 * kMs));
    REQUIRE(h.psm->true_velocity().norm() == Approx(c.max_speed_mm_s));

    const Timestamp last_heartbeat = h.now;
    const Eigen::Vector3d at_last = h.psm->true_pose().position;
    h.send_heartbeats = false;
    Timestamp paused_at{-1}, rest_at{-1};
    for (int ms = 0; ms < 1000; ++ms) {
        REQUIRE(h.step());
        if (paused_at.ns < 0 && h.psm->controller_state() == OperatingState::paused) paused_at = h.now;
        if (paused_at.ns >= 0 && rest_at.ns < 0 && h.psm->true_velocity().isZero(0.0)) rest_at = h.now;
    }
    REQUIRE(paused_at.ns >= 0);
    REQUIRE(rest_at.ns >= 0);
    const std::int64_t detect = c.command_latency_ns + c.heartbeat_timeout_ns;
    CHECK(paused_at - last_heartbeat > detect);
    CHECK(paused_at - last_heartbeat <= detect + 2 * c.control_period_ns);
    const double v = c.max_speed_mm_s, a = c.max_accel_mm_s2;
    CHECK(rest_at - paused_at <= static_cast<std::int64_t>(v / a * 1e9) + 2 * c.control_period_ns);
    const double bound = v * (detect + 2 * c.control_period_ns) * 1e-9 + v * v / (2 * a) + 1e-6;
    CHECK((h.psm->true_pose().position - at_last).norm() <= bound);
    CHECK(h.psm->diagnostics().heartbeat_timeouts == 1);
    CHECK(h.link.operating_state == OperatingState::paused);
    CHECK_FALSE(h.link.is_busy);

    // Heartbeats alone do not resume it.
    h.send_heartbeats = true;
    REQUIRE(h.run_for(500 * kMs));
    CHECK(h.link.operating_state == OperatingState::paused);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);
    // enable() resumes at once (no power-up), holding where the arm stopped:
    // the old goal is not resumed.
    const Eigen::Vector3d stopped = h.psm->true_pose().position;
    const Timestamp asked = h.now;
    h.enable();
    CHECK(h.now - asked <= c.command_latency_ns + c.telemetry_latency_ns + c.telemetry_period_ns + 2 * kMs);
    REQUIRE(h.run_for(500 * kMs));
    CHECK(h.psm->true_pose().position == stopped);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).has_value());
}

TEST_CASE("a lost host: the arm side pauses at the heartbeat timeout, then disables the arm on its own, heartbeats that come back or not") {
    PsmConfig c;
    c.heartbeat_disable_after_ns = 600 * kMs;
    for (const bool come_back : {false, true}) {
        Harness h(c);
        h.enable();
        h.send_heartbeats = false;
        REQUIRE(h.run_until(OperatingState::paused, c.heartbeat_timeout_ns + 20 * kMs));
        const Timestamp paused = h.now;
        h.send_heartbeats = come_back;
        REQUIRE(h.run_for(c.heartbeat_disable_after_ns - 20 * kMs));
        CHECK(h.psm->controller_state() == OperatingState::paused);
        REQUIRE(h.run_until(OperatingState::disabled, 40 * kMs));
        CHECK(h.now - paused >= c.heartbeat_disable_after_ns - 5 * kMs); // both seen through the telemetry
        CHECK(h.psm->diagnostics().heartbeat_disables == 1);
    }
    // The host's own enable in between ends the countdown.
    Harness h(c);
    h.enable();
    h.send_heartbeats = false;
    REQUIRE(h.run_until(OperatingState::paused, c.heartbeat_timeout_ns + 20 * kMs));
    h.send_heartbeats = true;
    h.enable();
    REQUIRE(h.run_for(2 * c.heartbeat_disable_after_ns));
    CHECK(h.psm->controller_state() == OperatingState::enabled);
    CHECK(h.psm->diagnostics().heartbeat_disables == 0);
}

TEST_CASE("heartbeat supervision starts when ENABLED is reached") {
    PsmConfig c;
    Harness h(c);
    h.send_heartbeats = false;
    REQUIRE(h.psm->enable().has_value());
    REQUIRE(h.run_until(OperatingState::enabled));
    // No heartbeat ever came: the controller pauses one timeout after ENABLED.
    REQUIRE(h.run_until(OperatingState::paused, c.heartbeat_timeout_ns + 20 * kMs));
    CHECK(h.psm->diagnostics().heartbeat_timeouts == 1);
}

TEST_CASE("bad configuration is rejected with an error value") {
    const auto rejected = [](const PsmConfig& c) {
        auto r = SimPsm::create(c);
        return !r.has_value() && r.error().code == Errc::invalid_argument;
    };
    CHECK(validate(PsmConfig{}).has_value());
    const double nan = std::numeric_limits<double>::quiet_NaN();
    PsmConfig c;
    c.max_speed_mm_s = -50;
    CHECK(rejected(c));
    c = {};
    c.max_accel_mm_s2 = 0;
    CHECK(rejected(c));
    c = {};
    c.max_angular_speed_rad_s = nan;
    CHECK(rejected(c));
    c = {};
    c.max_angular_accel_rad_s2 = -1;
    CHECK(rejected(c));
    c = {};
    c.jaw_max_rate_rad_s = std::numeric_limits<double>::infinity();
    CHECK(rejected(c));
    c = {};
    c.workspace.max.x() = c.workspace.min.x(); // empty box
    CHECK(rejected(c));
    c = {};
    c.workspace.min.z() = 200; // inverted
    CHECK(rejected(c));
    c = {};
    c.home_position = Eigen::Vector3d(0, 0, 0); // below the box
    CHECK(rejected(c));
    c = {};
    c.home_orientation.coeffs().setZero();
    CHECK(rejected(c));
    c = {};
    c.jaw_min_rad = 2.0;
    CHECK(rejected(c));
    c = {};
    c.home_jaw_rad = 1.5;
    CHECK(rejected(c));
    c = {};
    c.control_period_ns = 0;
    CHECK(rejected(c));
    c = {};
    c.telemetry_period_ns = 1'500'000; // not a multiple of 1 ms
    CHECK(rejected(c));
    c = {};
    c.command_latency_ns = -1;
    CHECK(rejected(c));
    c = {};
    c.heartbeat_timeout_ns = 0;
    CHECK(rejected(c));
    c = {};
    c.power_up_ns = -1;
    CHECK(rejected(c));
    c = {};
    c.position_noise_mm = -0.1;
    CHECK(rejected(c));

    // Bad arguments of the cycle calls are error values too.
    Harness h;
    CHECK(h.psm->inject_drop_probability(LinkDirection::to_host, 1.5).error().code == Errc::invalid_argument);
    CHECK(h.psm->inject_drop_probability(LinkDirection::to_host, nan).error().code == Errc::invalid_argument);
    CHECK(h.psm->inject_extra_delay(LinkDirection::to_controller, -1).error().code == Errc::invalid_argument);
    REQUIRE(h.step());
    CHECK(h.psm->advance(Timestamp{h.now.ns - 1}).error().code == Errc::invalid_argument);
    CHECK(h.psm->advance(h.now + (SimPsm::kMaxTicksPerAdvance + 1) * kMs).error().code == Errc::capacity_exceeded);
}
