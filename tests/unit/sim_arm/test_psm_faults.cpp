// Fault injection (drops, late messages, FAULT, frozen arm) as the host sees
// it; determinism; no heap allocation in the cycle calls.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "psm_harness.hpp"
#include "suturebox/core/no_heap.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

using namespace sb::sim;
using namespace sb::sim::test;
using sb::Errc;

TEST_CASE("dropped status messages are counted by the host as sequence gaps") {
    Harness h;
    REQUIRE(h.run_for(20 * kMs));
    CHECK(h.link.messages_dropped == 0);
    h.psm->inject_drop_next(LinkDirection::to_host, 3);
    REQUIRE(h.run_for(20 * kMs));
    CHECK(h.link.messages_dropped == 3);
    CHECK(h.psm->diagnostics().telemetry_dropped == 3);
    CHECK(h.psm->diagnostics().telemetry_gaps_seen == 3);
}

TEST_CASE("a dropped command is lost and the controller's gap reaches the host") {
    Harness h;
    h.enable();
    const Eigen::Vector3d home = h.psm->true_pose().position;
    h.psm->inject_drop_next(LinkDirection::to_controller, 1);
    REQUIRE(h.psm->servo_cp(pose_at(0, 0, 50)).has_value()); // the host cannot tell
    REQUIRE(h.run_for(300 * kMs));
    CHECK(h.psm->true_pose().position == home);
    CHECK(h.psm->diagnostics().commands_dropped == 1);
    CHECK(h.psm->diagnostics().command_gaps_seen == 1);
    CHECK(h.link.messages_dropped == 1);
}

TEST_CASE("when every status message is dropped last_message_at goes stale") {
    Harness h;
    h.enable();
    REQUIRE(h.psm->inject_drop_probability(LinkDirection::to_host, 1.0).has_value());
    REQUIRE(h.run_for(10 * kMs)); // messages already in flight still arrive
    const Timestamp last = h.link.last_message_at;
    const Timestamp measured = h.psm->measured_cp().measured_at;
    REQUIRE(h.run_for(500 * kMs));
    CHECK(h.link.last_message_at == last);
    CHECK(h.now - h.link.last_message_at >= 500 * kMs);
    CHECK_FALSE(h.psm->measured_cp().is_fresh);
    CHECK(h.psm->measured_cp().measured_at == measured);
    // The arm keeps its heartbeat (commands still flow): it stays ENABLED.
    CHECK(h.psm->controller_state() == OperatingState::enabled);
    REQUIRE(h.psm->inject_drop_probability(LinkDirection::to_host, 0.0).has_value());
    REQUIRE(h.run_for(10 * kMs));
    CHECK(h.now - h.link.last_message_at < 4 * kMs);
    CHECK(h.link.messages_dropped == h.psm->diagnostics().telemetry_dropped);
    CHECK(h.link.messages_dropped >= 250);
}

namespace {

// Per-poll drop counts of a run with probabilistic drops both ways.
std::vector<std::uint32_t> drop_trace(std::uint64_t seed, double p) {
    PsmConfig c;
    c.seed = seed;
    Harness h(c);
    REQUIRE(h.psm->inject_drop_probability(LinkDirection::to_host, p).has_value());
    std::vector<std::uint32_t> trace;
    for (int i = 0; i < 4000; ++i) {
        REQUIRE(h.step());
        trace.push_back(h.link.messages_dropped);
    }
    return trace;
}

} // namespace

TEST_CASE("probabilistic drops are deterministic from the seed and the seed matters") {
    const auto a = drop_trace(7, 0.3);
    const auto b = drop_trace(7, 0.3);
    const auto other = drop_trace(8, 0.3);
    CHECK(a == b);
    CHECK(a != other);
    // 2000 status messages in 4 s: about 30 % lost.
    CHECK(a.back() > 500);
    CHECK(a.back() < 700);
}

TEST_CASE("late status messages make the host's view stale") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->inject_extra_delay(LinkDirection::to_host, 50 * kMs).has_value());
    REQUIRE(h.run_for(200 * kMs));
    CHECK(h.now - h.link.last_message_at >= 0);
    CHECK(h.now - h.psm->measured_cp().measured_at >= c.telemetry_latency_ns + 50 * kMs);
    CHECK(h.now - h.psm->measured_cp().measured_at < c.telemetry_latency_ns + 50 * kMs + c.telemetry_period_ns);
    CHECK(h.link.messages_dropped == 0); // late is not lost
    REQUIRE(h.psm->inject_extra_delay(LinkDirection::to_host, 0).has_value());
    REQUIRE(h.run_for(100 * kMs));
    CHECK(h.now - h.psm->measured_cp().measured_at < c.telemetry_latency_ns + c.telemetry_period_ns);
}

TEST_CASE("late commands delay goals and late heartbeats trip the controller's timeout") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->inject_extra_delay(LinkDirection::to_controller, 60 * kMs).has_value());
    const Timestamp sent = h.now;
    REQUIRE(h.psm->servo_cp(pose_at(0, 0, 80)).has_value());
    REQUIRE(h.psm->advance(sent + c.command_latency_ns + 59 * kMs).has_value());
    CHECK(h.psm->true_velocity().isZero(0.0));
    REQUIRE(h.psm->advance(sent + c.command_latency_ns + 60 * kMs).has_value());
    CHECK_FALSE(h.psm->true_velocity().isZero(0.0));
    h.now = sent + c.command_latency_ns + 60 * kMs;
    // A lag spike longer than the heartbeat timeout: heartbeats keep being
    // sent (every 10 ms, so the 64-slot queue holds them) but the controller
    // sees none in time.
    REQUIRE(h.psm->inject_extra_delay(LinkDirection::to_controller, 300 * kMs).has_value());
    REQUIRE(h.run_for(400 * kMs, 10 * kMs));
    CHECK(h.psm->diagnostics().heartbeat_timeouts == 1);
    CHECK(h.link.operating_state == OperatingState::paused);
}

TEST_CASE("a forced FAULT is reported and cleared only by disable then enable") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(-90, -70, 10)).has_value());
    REQUIRE(h.run_for(1000 * kMs));
    h.psm->inject_fault();
    Eigen::Vector3d prev_v = h.psm->true_velocity();
    double max_a = 0;
    for (int i = 0; i < 400; ++i) {
        REQUIRE(h.step());
        max_a = std::max(max_a, (h.psm->true_velocity() - prev_v).norm() / 1e-3);
        prev_v = h.psm->true_velocity();
    }
    CHECK(h.link.operating_state == OperatingState::fault);
    CHECK_FALSE(h.link.is_busy); // at rest
    CHECK(max_a <= c.max_accel_mm_s2 * (1 + 1e-9));
    CHECK(h.psm->diagnostics().faults == 1);
    CHECK(h.psm->enable().error().code == Errc::device_fault);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).error().code == Errc::not_ready);
    REQUIRE(h.run_for(100 * kMs));
    CHECK(h.link.operating_state == OperatingState::fault);
    REQUIRE(h.psm->disable().has_value());
    REQUIRE(h.run_until(OperatingState::disabled));
    h.enable(); // homed already: power-up only
    CHECK(h.psm->controller_state() == OperatingState::enabled);
}

TEST_CASE("an enable that reaches a controller in FAULT is refused") {
    // The host's view is stale: it has not seen the FAULT yet.
    Harness h;
    h.enable();
    h.psm->inject_fault();
    REQUIRE(h.psm->enable().has_value());
    REQUIRE(h.run_for(100 * kMs));
    CHECK(h.psm->diagnostics().enables_refused == 1);
    CHECK(h.link.operating_state == OperatingState::fault);
}

TEST_CASE("a frozen arm stops moving while the controller still claims ENABLED") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(-90, -70, 10)).has_value());
    REQUIRE(h.run_for(500 * kMs));
    h.psm->freeze(true, false);
    REQUIRE(h.step());
    const Eigen::Vector3d stuck = h.psm->true_pose().position;
    REQUIRE(h.run_for(500 * kMs));
    CHECK(h.psm->true_pose().position == stuck);
    CHECK(h.link.operating_state == OperatingState::enabled);
    bool fresh = false; // status comes every other 1 ms poll
    for (int i = 0; i < 2; ++i) {
        REQUIRE(h.step());
        fresh = fresh || h.psm->measured_cp().is_fresh;
    }
    CHECK(fresh);
    CHECK((h.psm->measured_cp().pose.position - stuck).norm() == 0.0);
    CHECK(h.psm->servo_cp(pose_at(0, 0, 50)).has_value()); // accepted, not followed
    h.psm->freeze(false, false);
    REQUIRE(h.run_for(100 * kMs));
    CHECK(h.psm->true_pose().position != stuck);
}

TEST_CASE("frozen reports keep the state coming but no fresh pose") {
    PsmConfig c;
    Harness h(c);
    h.enable();
    REQUIRE(h.psm->servo_cp(pose_at(-90, -70, 10)).has_value());
    h.psm->freeze(false, true);
    REQUIRE(h.run_for(20 * kMs)); // reports from before the freeze drain
    const auto frozen = h.psm->measured_cp();
    REQUIRE(h.run_for(300 * kMs));
    const auto m = h.psm->measured_cp();
    CHECK_FALSE(m.is_fresh);
    CHECK(m.measured_at == frozen.measured_at);
    CHECK(m.pose.position == frozen.pose.position);
    CHECK(h.link.operating_state == OperatingState::enabled);
    CHECK(h.now - h.link.last_message_at < c.telemetry_latency_ns + c.telemetry_period_ns); // messages flow
    CHECK((h.psm->true_pose().position - m.pose.position).norm() > 5.0); // the arm moved on
    h.psm->freeze(false, false);
    REQUIRE(h.run_for(20 * kMs));
    CHECK(h.psm->measured_cp().measured_at > frozen.measured_at);
}

namespace {

struct Sample {
    sb::hal::Pose truth;
    sb::hal::MeasuredPose measured;
    std::uint32_t dropped;
};

bool same_bits(const Sample& a, const Sample& b) {
    return std::memcmp(a.truth.position.data(), b.truth.position.data(), 3 * sizeof(double)) == 0 &&
           std::memcmp(a.truth.orientation.coeffs().data(), b.truth.orientation.coeffs().data(), 4 * sizeof(double)) == 0 &&
           std::memcmp(a.measured.pose.position.data(), b.measured.pose.position.data(), 3 * sizeof(double)) == 0 &&
           std::memcmp(a.measured.pose.orientation.coeffs().data(), b.measured.pose.orientation.coeffs().data(),
                       4 * sizeof(double)) == 0 &&
           a.measured.measured_at == b.measured.measured_at && a.dropped == b.dropped;
}

// A scripted session: 10 ms host cycles, the world advanced in `world_step`
// chunks, noise and drops on.
std::vector<Sample> scripted_run(std::uint64_t seed, std::int64_t world_step_ns) {
    PsmConfig c;
    c.seed = seed;
    c.position_noise_mm = 0.05;
    c.orientation_noise_rad = 0.002;
    auto made = SimPsm::create(c);
    REQUIRE(made.has_value());
    SimPsm& psm = **made;
    REQUIRE(psm.open().has_value());
    REQUIRE(psm.inject_drop_probability(LinkDirection::to_host, 0.1).has_value());
    REQUIRE(psm.inject_drop_probability(LinkDirection::to_controller, 0.05).has_value());
    std::vector<Sample> out;
    Timestamp now{0};
    bool enable_sent = false;
    for (int cycle = 0; cycle < 600; ++cycle) {
        for (std::int64_t t = world_step_ns; t <= 10 * kMs; t += world_step_ns) REQUIRE(psm.advance(now + t).has_value());
        now = now + 10 * kMs;
        const auto link = psm.poll(now);
        if (link.operating_state != OperatingState::enabled && !link.is_busy && (!enable_sent || cycle % 50 == 0)) {
            (void)psm.enable();
            enable_sent = true;
        }
        if (link.operating_state == OperatingState::enabled && !link.is_busy) {
            const double s = 0.01 * cycle;
            (void)psm.servo_cp(pose_at(60 * std::sin(s), 20 + 50 * std::cos(1.3 * s), 80 + 40 * std::sin(0.7 * s)));
        }
        (void)psm.heartbeat(now);
        out.push_back(Sample{psm.true_pose(), psm.measured_cp(), link.messages_dropped});
    }
    CHECK(psm.controller_state() == OperatingState::enabled);
    return out;
}

} // namespace

TEST_CASE("two identical runs give identical trajectories bit for bit") {
    const auto a = scripted_run(42, kMs);
    const auto b = scripted_run(42, kMs);
    REQUIRE(a.size() == b.size());
    bool same = true;
    for (std::size_t i = 0; i < a.size(); ++i) same = same && same_bits(a[i], b[i]);
    CHECK(same);
    // How the world steps advance() does not change anything.
    const auto coarse = scripted_run(42, 5 * kMs);
    bool same_coarse = true;
    for (std::size_t i = 0; i < a.size(); ++i) same_coarse = same_coarse && same_bits(a[i], coarse[i]);
    CHECK(same_coarse);
    // The seed drives the noise and the drops.
    const auto other = scripted_run(43, kMs);
    CHECK_FALSE(same_bits(a.back(), other.back()));
    // The arm really moved, and the noise is small.
    CHECK((a.back().truth.position - a.front().truth.position).norm() > 10.0);
    // And what the run is, from its configuration alone: the goals move
    // faster than the arm may (up to 0.9 mm per ms), so it follows at its
    // speed limit: never more than 50 mm/s x 10 ms = 0.5 mm per host cycle,
    // and close to it while it chases the goal.
    const PsmConfig limits;
    const double max_step_mm = limits.max_speed_mm_s * 0.010;
    double longest = 0.0;
    for (std::size_t i = 1; i < a.size(); ++i) longest = std::max(longest, (a[i].truth.position - a[i - 1].truth.position).norm());
    CHECK(longest <= max_step_mm * (1.0 + 1e-9));
    CHECK(longest >= 0.9 * max_step_mm);
    // Drops: 10% of about 3,000 status messages (500 Hz for 6 s) seen as
    // sequence gaps, and 5% of the about 1,200 commands and heartbeats the
    // controller reports missing: about 360, binomial spread about 20.
    INFO("messages dropped: " << a.back().dropped);
    CHECK(a.back().dropped >= 280);
    CHECK(a.back().dropped <= 440);
}

TEST_CASE("measurement noise is small, zero mean and deterministic") {
    PsmConfig c;
    c.position_noise_mm = 0.05;
    Harness h(c);
    h.enable();
    const Eigen::Vector3d truth = h.psm->true_pose().position;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double sq = 0;
    int n = 0;
    for (int i = 0; i < 2000; ++i) {
        REQUIRE(h.step());
        if (!h.psm->measured_cp().is_fresh) continue;
        const Eigen::Vector3d e = h.psm->measured_cp().pose.position - truth;
        sum += e;
        sq += e.squaredNorm();
        ++n;
    }
    REQUIRE(n > 900);
    const double rms_per_axis = std::sqrt(sq / (3.0 * n));
    CHECK(rms_per_axis == Approx(0.05).epsilon(0.1));
    CHECK((sum / n).norm() < 0.01);
    CHECK(h.psm->true_pose().position == truth); // ground truth is exact
}

TEST_CASE("the cycle calls do not allocate") {
    REQUIRE(sb::diag::alloc_hook_active());
    PsmConfig c;
    c.position_noise_mm = 0.05;
    c.orientation_noise_rad = 0.001;
    Harness h(c);
    h.enable();
    bool ok = true;
    std::uint64_t allocations = 0;
    {
        sb::diag::AllocCounterScope scope;
        sb::NoHeapScope no_heap;
        ok = ok && h.psm->inject_drop_probability(LinkDirection::to_host, 0.2).has_value();
        ok = ok && h.psm->inject_drop_probability(LinkDirection::to_controller, 0.05).has_value();
        ok = ok && h.psm->inject_extra_delay(LinkDirection::to_host, 3 * kMs).has_value();
        for (int i = 0; i < 3000; ++i) {
            const double s = 0.002 * i;
            if (h.link.operating_state == OperatingState::enabled && !h.link.is_busy) {
                ok = ok && h.psm->servo_cp(pose_at(50 * std::sin(s), 30, 90)).has_value();
                ok = ok && h.psm->servo_jaw(0.5 + 0.5 * std::sin(s)).has_value();
            }
            ok = ok && h.step();
            const auto m = h.psm->measured_cp();
            ok = ok && m.pose.position.allFinite();
            if (i == 1000) h.psm->inject_fault();
            if (i == 1200) ok = ok && h.psm->disable().has_value();
            if (i == 1400) ok = ok && h.psm->enable().has_value();
            if (i == 2200) h.psm->freeze(true, true);
            if (i == 2300) h.psm->freeze(false, false);
            if (i == 2400) h.psm->inject_drop_next(LinkDirection::to_host, 5);
        }
        ok = ok && h.psm->advance(h.now + 2000 * kMs).has_value(); // a long world step
        h.psm->poll(h.now + 2000 * kMs);
        allocations = scope.thread_allocations();
    }
    CHECK(ok);
    CHECK(allocations == 0);
    CHECK(h.psm->diagnostics().faults == 1);
}

TEST_CASE("full link queues lose messages and say so") {
    Harness h;
    // Nothing drains the command queue while the world does not advance.
    bool all_sent = true;
    for (std::size_t i = 0; i < SimPsm::kCommandQueueCapacity; ++i)
        all_sent = all_sent && h.psm->heartbeat(h.now).has_value();
    CHECK(all_sent);
    const auto r = h.psm->heartbeat(h.now);
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().code == Errc::capacity_exceeded);
    CHECK(h.psm->diagnostics().queue_overflows == 1);
    REQUIRE(h.step(5 * kMs)); // the queue drains after the latency
    CHECK(h.psm->diagnostics().command_gaps_seen == 0); // the refused one took no sequence number
    // A host that stops polling for a second overflows the status queue; the
    // lost messages show as gaps once it polls again.
    const Timestamp until = h.now + 1000 * kMs;
    REQUIRE(h.psm->advance(until).has_value());
    h.now = until;
    REQUIRE(h.run_for(20 * kMs));
    const auto overflowed = h.psm->diagnostics().queue_overflows - 1;
    CHECK(overflowed > 300);
    CHECK(h.link.messages_dropped == overflowed);
}
