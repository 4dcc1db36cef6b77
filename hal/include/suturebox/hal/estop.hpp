#pragma once
// Emergency-stop input HAL: the rig's e-stop button as the control box reads
// it, every fast cycle.
//
// The dVRK's own e-stop chain cuts its controllers' power in hardware, and
// stays the arm's last line. This input is the control box's: a button by
// the rig computer that makes the supervisor latch a stop and disable the
// arm through the link (docs/safety.md), so that the software knows the
// stop happened and never resumes on its own.
//
// Fail-safe reading: a button that cannot be read (unplugged, its device
// gone, an error) is `unknown`, and the supervisor treats unknown as
// pressed. The latch is the supervisor's: a button released again does not
// clear the stop; the operator's reset does, and only once the button reads
// released.
#include <cstdint>

#include "suturebox/hal/clock.hpp"

namespace sb::hal {

enum class EStopState : std::uint8_t { released, pressed, unknown };

constexpr const char* to_string(EStopState s) noexcept {
    switch (s) {
        case EStopState::released: return "released";
        case EStopState::pressed: return "pressed";
        case EStopState::unknown: return "unknown";
    }
    return "unknown";
}

class EStopInput {
public:
    virtual ~EStopInput() = default;
    /// The button's state now. Bounded and non-blocking (the fast group
    /// calls it every cycle); never throws.
    virtual EStopState read(Timestamp now) noexcept = 0;
};

} // namespace sb::hal
