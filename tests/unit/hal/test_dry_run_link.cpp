// The dry-run arm of a replay: an ideal follower that sends nothing anywhere.
#include <catch2/catch.hpp>

#include <cmath>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/hal/dry_run_link.hpp"

using namespace sb;
using namespace sb::hal;

TEST_CASE("dry-run link: reports the start pose, then the pose last commanded, journals every command, sends nothing") {
    Pose start;
    start.position = Eigen::Vector3d(0.0, 40.0, 100.0);
    DryRunRobotLink link(start, 3);
    STATIC_REQUIRE(DryRunRobotLink::is_dry_run());
    CHECK(link.measured_cp().pose.position == start.position);
    CHECK_FALSE(link.measured_cp().is_fresh); // nothing polled yet
    LinkState s = link.poll(Timestamp{1'000'000});
    CHECK(s.operating_state == OperatingState::disabled);
    CHECK(s.last_message_at.ns == 1'000'000);
    CHECK(link.measured_cp().is_fresh);
    CHECK(link.measured_cp().measured_at.ns == 1'000'000);
    // A controller refuses motion while disabled; so does the dry run.
    Pose goal;
    goal.position = Eigen::Vector3d(1.0, 41.0, 101.0);
    CHECK_FALSE(link.servo_cp(goal));
    CHECK(link.servo_refused() == 1);
    REQUIRE(link.enable());
    s = link.poll(Timestamp{2'000'000});
    CHECK(s.operating_state == OperatingState::enabled);
    CHECK(s.is_homed);
    CHECK_FALSE(s.is_busy);
    sb::diag::AllocCounterScope scope;
    for (int i = 0; i < 5; ++i) {
        (void)link.poll(Timestamp{3'000'000 + i * 1'000'000LL});
        goal.position.z() = 101.0 + i;
        REQUIRE(link.servo_cp(goal));
        REQUIRE(link.heartbeat(Timestamp{3'000'000 + i * 1'000'000LL}));
        CHECK(link.measured_cp().pose.position.z() == 101.0 + i); // the ideal follower
    }
    CHECK(scope.thread_allocations() == 0);
    CHECK(link.servo_commands() == 5);
    CHECK(link.heartbeats() == 5);
    CHECK(link.journal_lost() == 2); // room for 3
    DryRunRobotLink::Command c;
    REQUIRE(link.take(c));
    CHECK(c.at.ns == 3'000'000);
    CHECK(c.goal.position.z() == 101.0);
    REQUIRE(link.take(c));
    REQUIRE(link.take(c));
    CHECK(c.goal.position.z() == 103.0);
    CHECK_FALSE(link.take(c));
    // Room again once read.
    REQUIRE(link.servo_cp(goal));
    REQUIRE(link.take(c));
    CHECK(c.goal.position.z() == 105.0);
    Pose bad = goal;
    bad.position.x() = std::nan("");
    CHECK_FALSE(link.servo_cp(bad));
    CHECK(link.measured_cp().pose.position.allFinite());
    REQUIRE(link.disable());
    CHECK(link.poll(Timestamp{9'000'000}).operating_state == OperatingState::disabled);
    CHECK(DryRunRobotLink::transport_sends() == 0);
}
