#pragma once
// Heap-allocation counter: the proof that cycle code does not allocate; and
// the bounded allocation pool that serves third-party code which cannot be
// kept from calling malloc (OpenCV dnn's forward).
//
// Linking sb_alloc_counter interposes the C allocator (malloc, calloc,
// realloc, reallocarray, the aligned variants, valloc/pvalloc, free,
// malloc_usable_size; operator new/delete go through them) or, in sanitizer
// builds, registers ASan's malloc hook. Every heap allocation bumps a
// process-wide and a per-thread count; a scope reads the difference. A
// realloc counts as an allocation even when it shrinks in place: the counter
// errs towards reporting.
//
//   sb::diag::AllocCounterScope scope;
//   run_one_cycle();
//   REQUIRE(scope.thread_allocations() == 0);
//
// ---------------------------------------------------------------------------
// The allocation pool (glibc builds only)
//
// Some library code allocates a fixed amount per call and offers no form
// that does not (OpenCV 4.6's Net::forward: Mat headers of 4-D blobs,
// std::vector temporaries, parallel_for_ bodies). The pool takes those
// allocations off the heap, the way an embedded system gives a third-party
// stack a fixed memory partition:
//
//   - reserve_pool(bytes) once at start-up, before the cycle: one mmap,
//     prefaulted (every page written) and, where RLIMIT_MEMLOCK allows,
//     mlock'ed, so the cycle takes no page faults in it;
//   - while a PoolAllocationScope is alive *anywhere in the process* (the
//     depth is one process-wide atomic, not thread-local, so library worker
//     threads are covered too), every malloc & co. of every thread is served
//     from the pool, never from glibc's heap;
//   - free() returns a pool block to the pool whenever it is called, inside
//     a scope or not (blocks may outlive the scope that made them, e.g. Mat
//     headers kept in an output vector); everything else goes to glibc;
//   - what the pool cannot serve (larger than kPoolMaxBlock, an alignment
//     above kPoolPageBytes, or the pool exhausted) falls back to the heap
//     *and is counted as a heap allocation* (so allocation tests fail), plus
//     once in pool_overflow_count().
//
// Design, O(1) and deterministic: the region is split into kPoolPageBytes
// pages; power-of-two size classes from kPoolMinBlock to kPoolMaxBlock; a
// page (a run of pages for classes above a page) is given to a class when the
// class first needs more room, and keeps it; each class has a LIFO free list
// threaded through its free blocks; a page table (one byte per page) maps a
// page to its class, so free needs no block header. Blocks are aligned to
// min(class size, page size), so an alignment request up to that is met by
// rounding the size up to the alignment. Nothing is ever coalesced or reset:
// after a warm-up that reaches a workload's peak, every later call of the same
// workload is served from the free lists and carved_bytes stays constant.
// A std::atomic_flag spinlock guards the pool. Its hold time is bounded: the
// critical section is a handful of loads and stores (carving a run marks at
// most kPoolMaxBlock / kPoolPageBytes page-table entries) with no system call
// and no allocation; a waiter spins with a CPU pause and, after 64 tries,
// sched_yield()s so that a preempted holder of equal priority can finish. (A
// SCHED_FIFO thread spinning on the core of a lower-priority holder would
// still wait for it to be scheduled: keep pool users on one priority, or on
// separate cores.)
//
// Sanitizer builds: AddressSanitizer owns malloc and cannot be redirected, so
// the pool does not exist there: pool_supported() and pool_available() are
// false, reserve_pool() returns PoolReserveResult::unsupported, a
// PoolAllocationScope does nothing, and allocations go to ASan's heap and are
// counted as heap allocations, as before.
//
// Everything here is usable before main: the state is zero-initialised
// (constinit), the counters live in initial-exec TLS or in atomics.
#include <cstddef>
#include <cstdint>

namespace sb::diag {

/// True when the hook is linked in and counting. Tests require it, so a
/// platform where interposition silently fails cannot pass vacuously.
bool alloc_hook_active() noexcept;

/// Heap allocations made so far by the calling thread / by the whole process.
/// Allocations served by the pool are not heap allocations and are not
/// counted here (see pool_allocation_count); pool overflows are.
std::uint64_t thread_allocation_count() noexcept;
std::uint64_t process_allocation_count() noexcept;
std::uint64_t thread_allocated_bytes() noexcept;
/// Allocations the pool served to the calling thread. The pool's scope is
/// process-wide (OpenCV's worker threads must be covered), so an allocation
/// of *another* thread while a scope is alive, a fast-group bug during a
/// forward say, is served from the pool and is no heap allocation; a test of
/// a cycle that must not allocate at all checks this count too.
std::uint64_t thread_pool_allocation_count() noexcept;

// --- the allocation pool ---------------------------------------------------

inline constexpr std::size_t kPoolPageBytes = std::size_t{64} << 10; ///< 64 KiB
inline constexpr std::size_t kPoolMinBlock = 16;
inline constexpr std::size_t kPoolMaxBlock = std::size_t{4} << 20;  ///< 4 MiB
/// Sizing slack: each size class up to a page may hold one partly used page.
inline constexpr std::size_t kPoolClassSlackBytes = 13 * kPoolPageBytes;

/// The build can interpose malloc (glibc, no sanitizer).
bool pool_supported() noexcept;
/// A pool has been reserved: PoolAllocationScopes take effect.
bool pool_available() noexcept;

enum class PoolReserveResult {
    ok,
    unsupported,      ///< sanitizer build (or not glibc)
    already_reserved, ///< reserve_pool is called once per process
    scope_active,     ///< a PoolAllocationScope is alive
    bad_size,         ///< fewer than one page, or more than the page table can map
    mapping_failed,   ///< mmap refused the region
};
const char* to_string(PoolReserveResult r) noexcept;

/// Reserves the pool: `bytes` rounded up to whole pages. Start-up only.
PoolReserveResult reserve_pool(std::size_t bytes) noexcept;

struct PoolStats {
    std::size_t reserved_bytes = 0;    ///< the region (whole pages)
    std::size_t carved_bytes = 0;      ///< pages given to size classes: the pool's high-water mark (never falls)
    std::size_t bytes_in_use = 0;      ///< live blocks, by class size
    std::size_t peak_bytes_in_use = 0; ///< high-water mark of bytes_in_use (see reset_pool_peak)
    std::size_t blocks_in_use = 0;
    std::uint64_t allocations = 0;     ///< allocations the pool served, ever
    std::uint64_t overflows = 0;       ///< allocations in a scope that went to the heap
    bool locked = false;               ///< mlock succeeded
};
PoolStats pool_stats() noexcept;
/// Sets peak_bytes_in_use to bytes_in_use, to measure one workload's peak.
void reset_pool_peak() noexcept;
/// Allocations served by the pool / overflows to the heap, process-wide.
std::uint64_t pool_allocation_count() noexcept;
std::uint64_t pool_overflow_count() noexcept;
/// True when `p` lies in the reserved region.
bool pool_contains(const void* p) noexcept;

/// While alive, every allocation in the process comes from the pool (see
/// above). Nests. Without a reserved pool, every allocation in the scope is
/// an overflow (heap, counted). A no-op in sanitizer builds.
class PoolAllocationScope {
public:
    PoolAllocationScope() noexcept;
    ~PoolAllocationScope();
    PoolAllocationScope(const PoolAllocationScope&) = delete;
    PoolAllocationScope& operator=(const PoolAllocationScope&) = delete;
};

// --- scopes ------------------------------------------------------------------

class AllocCounterScope {
public:
    AllocCounterScope() noexcept
        : thread_start_(thread_allocation_count()),
          process_start_(process_allocation_count()),
          bytes_start_(thread_allocated_bytes()),
          pool_start_(pool_allocation_count()),
          overflow_start_(pool_overflow_count()),
          thread_pool_start_(thread_pool_allocation_count()) {}

    /// Heap allocations by this thread since the scope began.
    std::uint64_t thread_allocations() const noexcept { return thread_allocation_count() - thread_start_; }
    /// Heap allocations by any thread since the scope began (worker pools included).
    std::uint64_t process_allocations() const noexcept { return process_allocation_count() - process_start_; }
    /// Bytes requested from the heap by this thread since the scope began.
    std::uint64_t thread_bytes() const noexcept { return thread_allocated_bytes() - bytes_start_; }
    /// Allocations served by the pool (any thread) since the scope began.
    std::uint64_t pool_allocations() const noexcept { return pool_allocation_count() - pool_start_; }
    /// Pool overflows (any thread) since the scope began.
    std::uint64_t pool_overflows() const noexcept { return pool_overflow_count() - overflow_start_; }
    /// Allocations the pool served to this thread since the scope began.
    std::uint64_t thread_pool_allocations() const noexcept { return thread_pool_allocation_count() - thread_pool_start_; }
    /// Every allocation of this thread since the scope began, the heap's
    /// and the pool's: what a cycle that must allocate nothing is held to.
    std::uint64_t thread_any_allocations() const noexcept { return thread_allocations() + thread_pool_allocations(); }

private:
    std::uint64_t thread_start_;
    std::uint64_t process_start_;
    std::uint64_t bytes_start_;
    std::uint64_t pool_start_;
    std::uint64_t overflow_start_;
    std::uint64_t thread_pool_start_;
};

} // namespace sb::diag
