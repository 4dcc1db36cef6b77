#pragma once
// Clock HAL: the only way the product reads or waits for time.
//
// Code above the HAL never calls std::chrono or clock_gettime itself: it is
// handed time (as CANopenNode's CO_process is), so the same loop runs against
// the rig's monotonic clock, or in lockstep with the simulator faster than
// real time, and replays bit for bit.
#include <cstdint>

#include "suturebox/core/result.hpp"

namespace sb::hal {

/// A point on a monotonic time line, in nanoseconds since an arbitrary epoch
/// (boot for the real clock, 0 for a simulation).
struct Timestamp {
    std::int64_t ns = 0;
    friend constexpr bool operator==(Timestamp, Timestamp) = default;
    friend constexpr auto operator<=>(Timestamp, Timestamp) = default;
};

constexpr std::int64_t operator-(Timestamp a, Timestamp b) noexcept { return a.ns - b.ns; }
constexpr Timestamp operator+(Timestamp a, std::int64_t dt_ns) noexcept { return Timestamp{a.ns + dt_ns}; }

class Clock {
public:
    virtual ~Clock() = default;
    /// Current time. Never goes backwards.
    virtual Timestamp now() const noexcept = 0;
    /// Blocks until `deadline` (returns at once when it has passed). Bounded
    /// by the deadline: a lockstep clock advances to it instead of waiting.
    virtual Status sleep_until(Timestamp deadline) noexcept = 0;
};

/// The rig's clock: CLOCK_MONOTONIC, absolute-deadline sleeps (clock_nanosleep
/// with TIMER_ABSTIME, so a late wake-up does not accumulate drift).
class MonotonicClock final : public Clock {
public:
    Timestamp now() const noexcept override;
    Status sleep_until(Timestamp deadline) noexcept override;
};

/// CLOCK_MONOTONIC moved onto another time line: now() = `origin` + the
/// time elapsed on CLOCK_MONOTONIC since construction. A simulator stepped
/// by wall time keeps its own epoch (its scene's start) and the loop still
/// sleeps with clock_nanosleep(TIMER_ABSTIME) on the mapped deadline. Const
/// after start-up, so any number of threads may use it.
class OffsetMonotonicClock final : public Clock {
public:
    explicit OffsetMonotonicClock(Timestamp origin) noexcept;
    /// Start-up only, before any other thread reads the clock: now() is
    /// `origin` again from this instant (the tasks hold the clock from
    /// their construction; the time line starts when the threads do).
    void rebase(Timestamp origin) noexcept;
    Timestamp now() const noexcept override;
    Status sleep_until(Timestamp deadline) noexcept override;

private:
    Timestamp origin_;
    Timestamp monotonic_at_origin_; ///< CLOCK_MONOTONIC when now() was `origin_`
    MonotonicClock monotonic_;
};

/// Simulated time for lockstep runs and tests: time moves only when the owner
/// (the simulator, or a test) advances it, or when the loop sleeps.
class LockstepClock final : public Clock {
public:
    explicit LockstepClock(Timestamp start = Timestamp{0}) noexcept : now_(start) {}
    Timestamp now() const noexcept override { return now_; }
    /// Jumps to the deadline (if it is in the future) and returns.
    Status sleep_until(Timestamp deadline) noexcept override {
        if (deadline > now_) now_ = deadline;
        return {};
    }
    /// Advances time by `dt_ns` (>= 0), e.g. to model the cost of a cycle.
    void advance(std::int64_t dt_ns) noexcept {
        if (dt_ns > 0) now_ = now_ + dt_ns;
    }

private:
    Timestamp now_;
};

} // namespace sb::hal
