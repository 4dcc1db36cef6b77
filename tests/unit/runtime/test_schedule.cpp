#include <catch2/catch.hpp>

#include <string>

#include "suturebox/runtime/schedule.hpp"
#include "suturebox/runtime/timing_stats.hpp"

using sb::rt::RateGroupSpec;
using sb::rt::ScheduleProblem;
using sb::rt::ScheduleSpec;
using sb::rt::TaskSpec;

namespace {

std::string problem_of(const ScheduleSpec& spec) {
    ScheduleProblem p;
    if (sb::rt::validate(spec, p)) return "ok";
    return std::string(p.reason) + (p.name[0] ? std::string(" [") + p.name + "]" : std::string());
}

} // namespace

TEST_CASE("the schedule table is checked at start-up") {
    RateGroupSpec groups[] = {{"fast", 1, 80, -1}, {"perception", 33, 60, -1}};
    TaskSpec tasks[] = {{"link", 0, 200'000}, {"supervisor", 0, 100'000}, {"perception", 1, 30'000'000}};
    ScheduleSpec spec;
    spec.tick_ns = 1'000'000;
    spec.groups = groups;
    spec.tasks = tasks;
    CHECK(problem_of(spec) == "ok");

    SECTION("a fast group too slow for the arm's heartbeat") {
        spec.tick_ns = 20'000'000;
        CHECK(problem_of(spec) == "the fast group runs too seldom for the arm's heartbeat [fast]");
    }
    SECTION("the first group must run every tick") {
        groups[0].divider = 2;
        CHECK(problem_of(spec) == "the first (fast) group must run every tick (divider 1) [fast]");
    }
    SECTION("a zero divider") {
        groups[1].divider = 0;
        CHECK(problem_of(spec) == "a rate group's divider must be >= 1 [perception]");
    }
    SECTION("budgets that do not fit the period") {
        tasks[1].budget_ns = 900'000;
        CHECK(problem_of(spec) == "the group's task budgets add up to more than its period [fast]");
    }
    SECTION("a task in a group that does not exist") {
        tasks[2].group = 2;
        CHECK(problem_of(spec) == "a task names a rate group that does not exist [perception]");
    }
    SECTION("duplicate names") {
        tasks[1].name = "link";
        CHECK(problem_of(spec) == "two tasks have the same name [link]");
    }
    SECTION("a task without a budget") {
        tasks[0].budget_ns = 0;
        CHECK(problem_of(spec) == "a task's budget must be positive [link]");
    }
    SECTION("a priority out of range") {
        groups[1].priority = 120;
        CHECK(problem_of(spec) == "a rate group's priority must be 0..99 [perception]");
    }
    SECTION("a bad leak setting") {
        spec.overrun_limit = 2;
        CHECK(problem_of(spec) == "the overrun counter needs an increment >= 1 and a limit >= the increment");
    }
}

TEST_CASE("timing statistics keep min, mean, max and a power-of-two histogram") {
    sb::rt::TimingStats s;
    for (std::int64_t ns : {500ll, 1'500ll, 3'000ll, 3'999ll, 1'000'000'000'000ll}) s.add(ns);
    CHECK(s.count == 5);
    CHECK(s.min_ns == 500);
    CHECK(s.max_ns == 1'000'000'000'000);
    CHECK(s.histogram[0] == 1);                             // < 1 us
    CHECK(s.histogram[1] == 1);                             // [1, 2) us
    CHECK(s.histogram[2] == 2);                             // [2, 4) us
    CHECK(s.histogram[sb::rt::kHistogramBuckets - 1] == 1); // everything above
    CHECK(s.mean_ns() == Approx((500 + 1'500 + 3'000 + 3'999 + 1'000'000'000'000.0) / 5));
}
