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
    // Counts are read into locals before any CHECK: Catch2's own reporting allocates.
    // volatile pointers keep the optimiser from eliding malloc/free pairs.
    sb::diag::AllocCounterScope scope;
    auto p = std::make_unique<int>(3);
    const auto after_new = scope.thread_allocations();
    void* volatile m = std::malloc(64);
    const auto after_malloc = scope.thread_allocations();
    std::free(m);
    void* a = nullptr;
    const int rc = posix_memalign(&a, 64, 128);
    void* volatile a_kept = a;
    const auto after_memalign = scope.thread_allocations();
    std::free(a_kept);
    std::vector<double> v(100);
    const auto after_vector = scope.thread_allocations();
    const auto bytes = scope.thread_bytes();
    CHECK(*p == 3);
    CHECK(v.size() == 100);
    REQUIRE(rc == 0);
    CHECK(after_new == 1);
    CHECK(after_malloc == 2);
    CHECK(after_memalign == 3);
    CHECK(after_vector == 4);
    CHECK(bytes >= 64 + 128 + 100 * sizeof(double));
}

TEST_CASE("the allocation counter sees dynamic Eigen temporaries") {
    sb::diag::AllocCounterScope scope;
    Eigen::MatrixXd m = Eigen::MatrixXd::Random(20, 20);
    Eigen::MatrixXd n = m * m.transpose();
    const auto count = scope.thread_allocations();
    CHECK(count >= 2);
    CHECK(n.rows() == 20);
}

TEST_CASE("fixed-size Eigen arithmetic allocates nothing") {
    sb::diag::AllocCounterScope scope;
    sb::NoHeapScope no_heap;
    Eigen::Matrix4d a = Eigen::Matrix4d::Identity() * 2.0;
    Eigen::Vector4d b(1, 2, 3, 4);
    Eigen::Vector4d c = a.inverse() * b;
    const auto count = scope.thread_allocations();
    CHECK(c(3) == Approx(2.0));
    CHECK(count == 0);
}

TEST_CASE("the process-wide count includes other threads") {
    // std::thread allocates its state on this thread, so compare the
    // process count with this thread's own count: the difference is the
    // worker's allocation.
    std::thread t;
    sb::diag::AllocCounterScope scope;
    t = std::thread([] {
        auto q = std::make_unique<long[]>(1000);
        long* volatile keep = q.get();
        (void)keep;
    });
    t.join();
    const auto process = scope.process_allocations();
    const auto own = scope.thread_allocations();
    CHECK(process - own >= 1);
}
