#pragma once
// Safety watchdog HAL: the last line of defence when the control loop hangs.
//
// Once armed, the watchdog must be kicked before its timeout or it trips and
// the safety stop fires (the rig's /dev/watchdog reboots the box and the
// dVRK's controllers cut motor power on their own heartbeat loss). It is
// supervised by time only; the loop's deadline monitor (counting overruns)
// and the sequence checks sit above it. Linux's /dev/watchdog has a
// resolution of seconds: it is the last line, not the deadline monitor.
//
// Backends: the Linux /dev/watchdog driver, a software watchdog with its own
// thread and time base, and test fakes.
#include <cstdint>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"

namespace sb::hal {

class SafetyWatchdog {
public:
    virtual ~SafetyWatchdog() = default;

    /// Starts supervision with the given timeout. Start-up only.
    virtual Status arm(std::int64_t timeout_ns) = 0;

    /// Proves liveness. Cycle code: bounded, no allocation.
    virtual Status kick(Timestamp now) noexcept = 0;

    /// Stops supervision on an orderly shutdown (for /dev/watchdog this is the
    /// "magic close"). Not to be called when the loop is in trouble.
    virtual Status disarm() noexcept = 0;

    /// True once the watchdog has tripped (a backend that reboots the machine
    /// never gets to report true).
    virtual bool has_tripped() const noexcept = 0;
};

} // namespace sb::hal
