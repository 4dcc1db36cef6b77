// Real time's start-up: the fast group's wake-up latency measured, and the
// checkpoint window sized from the arm's own watchdog, which the measured
// latency must fit before the arm may be enabled.
#include <catch2/catch.hpp>

#include <string>

#include "suturebox/runtime/realtime.hpp"

TEST_CASE("real time: the checkpoint window is half the arm's watchdog less a tick, never below a tick") {
    constexpr std::int64_t kMs = 1'000'000;
    CHECK(sb::rt::realtime_checkpoint_window_ns(30 * kMs, kMs) == 14 * kMs);  // a dVRK
    CHECK(sb::rt::realtime_checkpoint_window_ns(100 * kMs, kMs) == 49 * kMs); // the simulated arm
    CHECK(sb::rt::realtime_checkpoint_window_ns(kMs, kMs) == kMs);
}

TEST_CASE("real time: a computer whose wake-ups do not fit the window is refused with its figures") {
    constexpr std::int64_t kMs = 1'000'000;
    sb::rt::WakeupCalibration c;
    c.samples = 1000;
    c.max_ns = 14 * kMs;        // one spike within the window: fits
    c.p99_ns = 6 * kMs + 500'000; // 2 x 6.5 + 1 = 14: fits a dVRK's 14 ms exactly
    c.fifo_granted = true;
    CHECK(sb::rt::realtime_unfit(c, 14 * kMs, kMs).empty());
    c.p99_ns += 1; // the usual wake-ups without their margin
    std::string why = sb::rt::realtime_unfit(c, 14 * kMs, kMs);
    CHECK(why.find("up to 14.000 ms late (p99 6.500 ms") != std::string::npos);
    CHECK(why.find("window the arm's watchdog allows is 14.000 ms") != std::string::npos);
    CHECK(why.find("SCHED_FIFO granted") != std::string::npos);
    c.p99_ns = 50'000;
    c.max_ns = 14 * kMs + 1; // a wake-up beyond the window would have stopped the arm
    CHECK_FALSE(sb::rt::realtime_unfit(c, 14 * kMs, kMs).empty());
    // No measurement is no fit.
    CHECK_FALSE(sb::rt::realtime_unfit(sb::rt::WakeupCalibration{}, 14 * kMs, kMs).empty());
}

TEST_CASE("real time: the wake-up calibration sleeps to absolute deadlines and counts every wake-up") {
    // Priority 0: no SCHED_FIFO asked (the test runs without privileges
    // too). 200 ms at 1 ms: about 200 wake-ups, fewer only where a late one
    // skipped the stale deadlines (at least one wake-up per 10 ms here).
    const sb::rt::WakeupCalibration c = sb::rt::measure_wakeup_latency(0, 1'000'000, 200'000'000);
    CHECK(c.samples <= 200);
    CHECK(c.samples >= 20);
    CHECK(c.max_ns >= c.p99_ns);
    CHECK(c.p99_ns >= 0);
    CHECK_FALSE(c.fifo_granted);
}
