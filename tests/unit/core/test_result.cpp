#include <catch2/catch.hpp>

#include <string>

#include "suturebox/core/result.hpp"
#include "suturebox/core/units.hpp"

using sb::Errc;

namespace {
sb::Result<int> halve(int x) {
    if (x % 2 != 0) return sb::fail(Errc::invalid_argument, "odd");
    return x / 2;
}
} // namespace

TEST_CASE("Result carries either a value or an error") {
    auto ok = halve(8);
    REQUIRE(ok.has_value());
    CHECK(*ok == 4);
    auto bad = halve(3);
    REQUIRE_FALSE(bad.has_value());
    CHECK(bad.error().code == Errc::invalid_argument);
    CHECK(std::string(bad.error().reason) == "odd");
    CHECK(std::string(sb::to_string(bad.error().code)) == "invalid_argument");
}

TEST_CASE("Result with a non-trivial value copies and moves and assigns") {
    sb::Result<std::string> a = std::string("thread");
    sb::Result<std::string> b = a;
    CHECK(*b == "thread");
    b = sb::Result<std::string>(sb::fail(Errc::io_error, "gone"));
    CHECK_FALSE(b.has_value());
    b = a;
    CHECK(*b == "thread");
    sb::Result<std::string> c = std::move(a);
    CHECK(*c == "thread");
}

TEST_CASE("Status is void on success") {
    sb::Status s;
    CHECK(s.has_value());
    sb::Status f = sb::fail(Errc::timeout, "late");
    CHECK(f.error().code == Errc::timeout);
}

TEST_CASE("length units convert through metres") {
    CHECK(sb::length_scale(sb::LengthUnit::m, sb::LengthUnit::mm) == Approx(1000.0));
    CHECK(sb::length_scale(sb::LengthUnit::mm, sb::LengthUnit::cm) == Approx(0.1));
    CHECK(sb::parse_length_unit("cm") == sb::LengthUnit::cm);
    CHECK_FALSE(sb::parse_length_unit("inch").has_value());
}
