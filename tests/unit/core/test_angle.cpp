#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "suturebox/core/angle.hpp"

TEST_CASE("wrap_angle: into -pi..pi, bounded for infinities, NaN and huge magnitudes") {
    constexpr double pi = 3.14159265358979323846;
    CHECK(sb::wrap_angle(0.0) == 0.0);
    CHECK(sb::wrap_angle(pi) == pi);
    CHECK(sb::wrap_angle(-pi) == pi);
    CHECK(sb::wrap_angle(3.0 * pi) == Approx(pi));
    CHECK(sb::wrap_angle(-0.5 * pi - 4.0 * pi) == Approx(-0.5 * pi));
    // The tracer's own arithmetic within a few turns: one subtraction.
    CHECK(sb::wrap_angle(4.0) == 4.0 - 2.0 * pi);
    // These looped forever (issue 25): an infinity never leaves the loop,
    // and above ~1e16 a 2 pi step does not change the number.
    CHECK(std::isnan(sb::wrap_angle(std::numeric_limits<double>::infinity())));
    CHECK(std::isnan(sb::wrap_angle(-std::numeric_limits<double>::infinity())));
    CHECK(std::isnan(sb::wrap_angle(std::nan(""))));
    const double huge = sb::wrap_angle(1e300);
    CHECK(huge > -pi);
    CHECK(huge <= pi);
    CHECK(sb::wrap_angle(-1e18) > -pi);
}
