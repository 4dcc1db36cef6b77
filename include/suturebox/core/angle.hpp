#pragma once
// Angle helpers shared by the tracing and geometry code.
#include <cmath>
#include <limits>

namespace sb {

/// `a` wrapped into (-pi, pi]. Bounded for every input: a non-finite angle
/// gives NaN (a loop of 2 pi steps never ends on an infinity, nor on a
/// magnitude whose ulp exceeds 2 pi), a large one is reduced by fmod first.
/// Within a few turns it is plain subtraction, as the tracer always did, so
/// its results stay bit-identical.
inline double wrap_angle(double a) noexcept {
    constexpr double pi = 3.14159265358979323846;
    if (!std::isfinite(a)) return std::numeric_limits<double>::quiet_NaN();
    if (std::abs(a) > 64.0 * pi) a = std::fmod(a, 2.0 * pi);
    while (a > pi) a -= 2.0 * pi;
    while (a <= -pi) a += 2.0 * pi;
    return a;
}

} // namespace sb
