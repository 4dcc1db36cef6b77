#include <cerrno>
#include <ctime>

#include "suturebox/hal/clock.hpp"

namespace sb::hal {

namespace {
constexpr std::int64_t kNsPerSecond = 1'000'000'000;
}

Timestamp MonotonicClock::now() const noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return Timestamp{static_cast<std::int64_t>(ts.tv_sec) * kNsPerSecond + ts.tv_nsec};
}

Status MonotonicClock::sleep_until(Timestamp deadline) noexcept {
    // CLOCK_MONOTONIC never reads below 0, so such a deadline has passed
    // (and timespec cannot hold a negative time).
    if (deadline.ns <= 0) return {};
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(deadline.ns / kNsPerSecond);
    ts.tv_nsec = static_cast<long>(deadline.ns % kNsPerSecond);
    // Absolute deadline: an interrupted or late sleep never stretches the period.
    int rc = 0;
    do {
        rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    } while (rc == EINTR);
    if (rc != 0) return fail(Errc::invalid_argument, "clock_nanosleep refused the deadline");
    return {};
}

} // namespace sb::hal
