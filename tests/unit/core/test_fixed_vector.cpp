#include <catch2/catch.hpp>

#include "suturebox/core/fixed_vector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

TEST_CASE("FixedVector refuses to grow past its capacity") {
    sb::FixedVector<int, 3> v;
    static_assert(decltype(v)::capacity() == 3);
    REQUIRE(v.push_back(1).has_value());
    REQUIRE(v.push_back(2).has_value());
    REQUIRE(v.push_back(3).has_value());
    auto s = v.push_back(4);
    REQUIRE_FALSE(s.has_value());
    CHECK(s.error().code == sb::Errc::capacity_exceeded);
    CHECK(v.size() == 3);
    CHECK(v.back() == 3);
    CHECK_FALSE(v.resize(4).has_value());
    REQUIRE(v.resize(1).has_value());
    CHECK(v.size() == 1);
    int sum = 0;
    for (int x : v) sum += x;
    CHECK(sum == 1);
}

TEST_CASE("FixedVector never touches the heap") {
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    sb::FixedVector<double, 256> v;
    for (int i = 0; i < 300; ++i) (void)v.push_back(i);
    v.clear();
    const auto count = scope.thread_allocations();
    CHECK(count == 0);
}
