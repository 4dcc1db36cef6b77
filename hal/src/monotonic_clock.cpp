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

OffsetMonotonicClock::OffsetMonotonicClock(Timestamp origin) noexcept
    : origin_(origin), monotonic_at_origin_(MonotonicClock{}.now()) {}

void OffsetMonotonicClock::rebase(Timestamp origin) noexcept {
    origin_ = origin;
    monotonic_at_origin_ = monotonic_.now();
}

Timestamp OffsetMonotonicClock::now() const noexcept { return origin_ + (monotonic_.now() - monotonic_at_origin_); }

Status OffsetMonotonicClock::sleep_until(Timestamp deadline) noexcept {
    return monotonic_.sleep_until(monotonic_at_origin_ + (deadline - origin_));
}

} // namespace sb::hal
