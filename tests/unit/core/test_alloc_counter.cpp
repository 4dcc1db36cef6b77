#include <catch2/catch.hpp>

#include <cstdlib>
#include <memory>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#include "suturebox/core/no_heap.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

TEST_CASE("the allocation counter is linked in and counting") {
    REQUIRE(sb::diag::alloc_hook_active());
}

TEST_CASE("the allocation counter sees new and malloc and aligned and container allocations") {
    sb::diag::AllocCounterScope scope;
    auto p = std::make_unique<int>(3);
    CHECK(scope.thread_allocations() == 1);
    void* m = std::malloc(64);
    CHECK(scope.thread_allocations() == 2);
    std::free(m);
    void* a = nullptr;
    REQUIRE(posix_memalign(&a, 64, 128) == 0);
    std::free(a);
    CHECK(scope.thread_allocations() == 3);
    std::vector<double> v(100);
    CHECK(scope.thread_allocations() == 4);
    CHECK(scope.thread_bytes() >= 64 + 128 + 100 * sizeof(double));
}

TEST_CASE("the allocation counter sees dynamic Eigen temporaries") {
    sb::diag::AllocCounterScope scope;
    Eigen::MatrixXd m = Eigen::MatrixXd::Random(20, 20);
    Eigen::MatrixXd n = m * m.transpose();
    CHECK(scope.thread_allocations() >= 2);
    CHECK(n.rows() == 20);
}

TEST_CASE("fixed-size Eigen arithmetic allocates nothing") {
    sb::diag::AllocCounterScope scope;
    sb::NoHeapScope no_heap;
    Eigen::Matrix4d a = Eigen::Matrix4d::Identity() * 2.0;
    Eigen::Vector4d b(1, 2, 3, 4);
    Eigen::Vector4d c = a.inverse() * b;
    CHECK(c(3) == Approx(2.0));
    CHECK(scope.thread_allocations() == 0);
}

TEST_CASE("the process-wide count includes other threads") {
    sb::diag::AllocCounterScope scope;
    std::thread t([] { auto q = std::make_unique<long[]>(1000); (void)q; });
    t.join();
    CHECK(scope.process_allocations() >= 1);
}
