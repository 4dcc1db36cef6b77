#pragma once
// NoHeapScope: while alive, Eigen refuses to allocate (in builds with
// EIGEN_RUNTIME_NO_MALLOC, i.e. the debug preset), so a hidden temporary in
// cycle code asserts loudly instead of silently touching the heap. The
// allocation counter in tests/support proves the same for everything else.
//
// Include this header before any Eigen header so the hook is compiled in.
//
// Eigen 3.4 keeps the flag in one process-wide static, not per thread: a
// scope on one thread also forbids Eigen allocations on every other thread,
// and scopes on two threads at once would restore each other's state. Use
// it on one thread at a time (the cycle's); the allocation counter is the
// per-thread proof.
#include <Eigen/Core>

namespace sb {

class NoHeapScope {
public:
    NoHeapScope() noexcept {
#ifdef EIGEN_RUNTIME_NO_MALLOC
        previous_ = Eigen::internal::is_malloc_allowed();
        Eigen::internal::set_is_malloc_allowed(false);
#endif
    }
    ~NoHeapScope() {
#ifdef EIGEN_RUNTIME_NO_MALLOC
        Eigen::internal::set_is_malloc_allowed(previous_);
#endif
    }
    NoHeapScope(const NoHeapScope&) = delete;
    NoHeapScope& operator=(const NoHeapScope&) = delete;

private:
    [[maybe_unused]] bool previous_ = true;
};

} // namespace sb
