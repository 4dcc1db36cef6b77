#include <catch2/catch.hpp>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/hal/clock.hpp"

using sb::hal::Timestamp;

TEST_CASE("the monotonic clock never goes backwards and sleeps to an absolute deadline") {
    sb::hal::MonotonicClock clock;
    const Timestamp t0 = clock.now();
    const Timestamp deadline = t0 + 2'000'000; // 2 ms
    REQUIRE(clock.sleep_until(deadline).has_value());
    const Timestamp t1 = clock.now();
    CHECK(t1 >= deadline);
    // Generous upper bound: this is a behaviour check, not a latency test.
    CHECK(t1 - t0 < 2'000'000'000);
}

TEST_CASE("a deadline in the past returns at once") {
    sb::hal::MonotonicClock clock;
    const Timestamp t0 = clock.now();
    REQUIRE(clock.sleep_until(Timestamp{t0.ns - 1'000'000}).has_value());
    CHECK(clock.now() - t0 < 1'000'000'000);
}

TEST_CASE("a deadline before the clock's epoch has passed and returns at once") {
    sb::hal::MonotonicClock clock;
    CHECK(clock.sleep_until(Timestamp{-1}).has_value());
    CHECK(clock.sleep_until(Timestamp{-1'500'000'001}).has_value());
}

TEST_CASE("the lockstep clock moves only when advanced or slept") {
    sb::hal::LockstepClock clock(Timestamp{100});
    CHECK(clock.now() == Timestamp{100});
    clock.advance(50);
    CHECK(clock.now() == Timestamp{150});
    clock.advance(-10); // ignored: time never runs backwards
    CHECK(clock.now() == Timestamp{150});
    REQUIRE(clock.sleep_until(Timestamp{1000}).has_value());
    CHECK(clock.now() == Timestamp{1000});
    REQUIRE(clock.sleep_until(Timestamp{500}).has_value());
    CHECK(clock.now() == Timestamp{1000});
}

TEST_CASE("reading and sleeping on either clock allocates nothing") {
    REQUIRE(sb::diag::alloc_hook_active());
    sb::hal::MonotonicClock real;
    sb::hal::LockstepClock sim;
    sb::diag::AllocCounterScope scope;
    for (int i = 0; i < 100; ++i) {
        (void)real.now();
        (void)sim.sleep_until(sim.now() + 1000);
    }
    (void)real.sleep_until(real.now() + 1000);
    const auto count = scope.thread_allocations();
    CHECK(count == 0);
}
