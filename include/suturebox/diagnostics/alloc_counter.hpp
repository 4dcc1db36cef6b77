#pragma once
// Heap-allocation counter: the proof that cycle code does not allocate.
//
// Linking sb_alloc_counter interposes the C allocator (malloc, calloc,
// realloc, the aligned variants, valloc/pvalloc; operator new goes through
// malloc) or, in sanitizer builds, registers ASan's malloc hook. Every
// allocation bumps a process-wide and a per-thread count; a scope reads the
// difference. A realloc counts as an allocation even when it shrinks in
// place: the counter errs towards reporting.
//
//   sb::diag::AllocCounterScope scope;
//   run_one_cycle();
//   REQUIRE(scope.thread_allocations() == 0);
#include <cstdint>

namespace sb::diag {

/// True when the hook is linked in and counting. Tests require it, so a
/// platform where interposition silently fails cannot pass vacuously.
bool alloc_hook_active() noexcept;

/// Allocations made so far by the calling thread / by the whole process.
std::uint64_t thread_allocation_count() noexcept;
std::uint64_t process_allocation_count() noexcept;
std::uint64_t thread_allocated_bytes() noexcept;

class AllocCounterScope {
public:
    AllocCounterScope() noexcept
        : thread_start_(thread_allocation_count()),
          process_start_(process_allocation_count()),
          bytes_start_(thread_allocated_bytes()) {}

    /// Allocations by this thread since the scope began.
    std::uint64_t thread_allocations() const noexcept { return thread_allocation_count() - thread_start_; }
    /// Allocations by any thread since the scope began (worker pools included).
    std::uint64_t process_allocations() const noexcept { return process_allocation_count() - process_start_; }
    /// Bytes requested by this thread since the scope began.
    std::uint64_t thread_bytes() const noexcept { return thread_allocated_bytes() - bytes_start_; }

private:
    std::uint64_t thread_start_;
    std::uint64_t process_start_;
    std::uint64_t bytes_start_;
};

} // namespace sb::diag
