// The allocation pool (alloc_counter.hpp): what it serves inside a
// PoolAllocationScope, where frees go, alignment, threads, boundedness,
// overflow and exhaustion; and that sanitizer builds, which have no pool,
// still work.
//
// Counts are read into locals before any CHECK and scopes are closed before
// checking: Catch2's own reporting allocates. volatile pointers keep the
// optimiser from eliding malloc/free pairs.
#include <catch2/catch.hpp>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <malloc.h>
#include <memory>
#include <new>
#include <thread>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"

namespace diag = sb::diag;

namespace {

constexpr std::size_t kTestPool = std::size_t{16} << 20;

/// Reserves the process's pool once; false (after a note) in builds without one.
bool with_pool() {
    if (!diag::pool_supported()) {
        WARN("no allocation pool in this build (sanitizer): pool behaviour not checked here");
        return false;
    }
    if (!diag::pool_available()) {
        const auto r = diag::reserve_pool(kTestPool);
        INFO(diag::to_string(r));
        REQUIRE(r == diag::PoolReserveResult::ok);
    }
    REQUIRE(diag::pool_available());
    return true;
}

bool aligned(const void* p, std::size_t a) { return reinterpret_cast<std::uintptr_t>(p) % a == 0; }

} // namespace

TEST_CASE("alloc pool is unavailable in sanitizer builds and everything still works") {
    REQUIRE(diag::alloc_hook_active());
    if (diag::pool_supported()) {
        CHECK(with_pool());
        return;
    }
    CHECK_FALSE(diag::pool_available());
    CHECK(diag::reserve_pool(kTestPool) == diag::PoolReserveResult::unsupported);
    CHECK_FALSE(diag::pool_available());
    void* volatile p = nullptr;
    void* volatile q = nullptr;
    std::uint64_t heap = 0, pooled = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool; // a no-op here
        p = std::malloc(100);
        q = std::realloc(p, 5000);
        heap = count.thread_allocations();
        pooled = count.pool_allocations();
    }
    CHECK(q != nullptr);
    CHECK_FALSE(diag::pool_contains(q));
    std::free(q);
    CHECK(heap == 2);
    CHECK(pooled == 0);
    CHECK(diag::pool_stats().reserved_bytes == 0);
}

TEST_CASE("alloc pool reserve_pool refuses inside a scope and reserves only once") {
    if (!diag::pool_supported()) return;
    if (!diag::pool_available()) {
        diag::PoolReserveResult in_scope;
        {
            diag::PoolAllocationScope pool;
            in_scope = diag::reserve_pool(kTestPool);
        }
        CHECK(in_scope == diag::PoolReserveResult::scope_active);
        CHECK(diag::reserve_pool(100) == diag::PoolReserveResult::bad_size);
        CHECK_FALSE(diag::pool_available());
    }
    REQUIRE(with_pool());
    CHECK(diag::reserve_pool(kTestPool) == diag::PoolReserveResult::already_reserved);
    CHECK(diag::reserve_pool(kTestPool * 2) == diag::PoolReserveResult::already_reserved);
    const auto s = diag::pool_stats();
    CHECK(s.reserved_bytes == kTestPool);
    CHECK(s.carved_bytes <= s.reserved_bytes);
    CHECK(std::string(diag::to_string(diag::PoolReserveResult::already_reserved)).find("once") != std::string::npos);
}

TEST_CASE("alloc pool serves malloc new calloc realloc aligned_alloc and posix_memalign inside a scope") {
    if (!with_pool()) return;
    const auto before = diag::pool_stats();
    void* volatile m = nullptr;
    int* volatile n = nullptr;
    void* volatile c = nullptr;
    void* volatile r = nullptr;
    void* volatile a = nullptr;
    void* pm = nullptr;
    int pm_rc = -1;
    bool zeroed = true, copied = true;
    std::uint64_t thread_heap = 0, process_heap = 0, pooled = 0, overflows = 0;
    std::size_t in_use = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        m = std::malloc(100);
        n = new int[25];
        // calloc zeroes a recycled block: dirty one of its class first.
        void* volatile dirty = std::malloc(80);
        std::memset(dirty, 0xab, 80);
        std::free(dirty);
        c = std::calloc(10, 8); // the same class: LIFO hands back the dirty block
        for (int i = 0; i < 80; ++i) zeroed = zeroed && static_cast<unsigned char*>(c)[i] == 0;
        void* volatile grow = std::malloc(40);
        std::memset(grow, 0x5a, 40);
        r = std::realloc(grow, 5000);
        for (int i = 0; i < 40; ++i) copied = copied && static_cast<unsigned char*>(r)[i] == 0x5a;
        a = aligned_alloc(64, 256);
        pm_rc = posix_memalign(&pm, 4096, 300);
        thread_heap = count.thread_allocations();
        process_heap = count.process_allocations();
        pooled = count.pool_allocations();
        overflows = count.pool_overflows();
        in_use = diag::pool_stats().blocks_in_use;
    }
    CHECK(thread_heap == 0);
    CHECK(process_heap == 0);
    CHECK(overflows == 0);
    CHECK(pooled == 8); // malloc, new, dirty malloc, calloc, malloc, realloc, aligned_alloc, posix_memalign
    CHECK(in_use == before.blocks_in_use + 6);
    REQUIRE(pm_rc == 0);
    for (const void* p : {static_cast<const void*>(m), static_cast<const void*>(n), static_cast<const void*>(c),
                          static_cast<const void*>(r), static_cast<const void*>(a), static_cast<const void*>(pm)})
        CHECK(diag::pool_contains(p));
    CHECK(zeroed);
    CHECK(copied);
    CHECK(malloc_usable_size(m) == 128);
    CHECK(malloc_usable_size(r) == 8192);
    CHECK(aligned(a, 64));
    CHECK(aligned(pm, 4096));
    std::free(m);
    delete[] n;
    std::free(c);
    std::free(r);
    std::free(a);
    std::free(pm);
    CHECK(diag::pool_stats().blocks_in_use == before.blocks_in_use);
}

TEST_CASE("alloc pool blocks freed outside the scope return to the pool") {
    if (!with_pool()) return;
    void* volatile kept = nullptr;
    {
        diag::PoolAllocationScope pool;
        kept = std::malloc(3000);
    }
    const auto held = diag::pool_stats();
    std::uint64_t heap_free = 0;
    {
        diag::AllocCounterScope count;
        std::free(kept); // outside any scope: still the pool's
        heap_free = count.process_allocations();
    }
    const auto after = diag::pool_stats();
    CHECK(heap_free == 0);
    CHECK(after.blocks_in_use == held.blocks_in_use - 1);
    CHECK(after.bytes_in_use == held.bytes_in_use - 4096);
    // LIFO: the next block of that class is the one just returned.
    void* volatile again = nullptr;
    {
        diag::PoolAllocationScope pool;
        again = std::malloc(4000);
    }
    CHECK(again == kept);
    // Outside a scope, realloc moves a pool block to the heap (counted).
    void* volatile moved = nullptr;
    std::uint64_t heap = 0;
    {
        diag::AllocCounterScope count;
        moved = std::realloc(again, 10);
        heap = count.thread_allocations();
    }
    CHECK(heap == 1);
    CHECK_FALSE(diag::pool_contains(moved));
    std::free(moved);
    CHECK(diag::pool_stats().blocks_in_use == held.blocks_in_use - 1);
}

TEST_CASE("alloc pool sends heap blocks freed or grown inside a scope to glibc") {
    if (!with_pool()) return;
    void* volatile heap_block = std::malloc(200);
    void* volatile heap_grown = std::malloc(64);
    std::memset(heap_grown, 0x33, 64);
    REQUIRE_FALSE(diag::pool_contains(heap_block));
    const auto before = diag::pool_stats();
    void* volatile grown = nullptr;
    std::size_t in_use_after_free = 0;
    std::uint64_t heap = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        std::free(heap_block); // glibc's: the pool is not touched
        in_use_after_free = diag::pool_stats().blocks_in_use;
        grown = std::realloc(heap_grown, 1000); // moves into the pool; glibc frees the old block
        heap = count.process_allocations();
    }
    CHECK(in_use_after_free == before.blocks_in_use);
    CHECK(heap == 0);
    CHECK(diag::pool_contains(grown));
    bool copied = true;
    for (int i = 0; i < 64; ++i) copied = copied && static_cast<unsigned char*>(grown)[i] == 0x33;
    CHECK(copied);
    std::free(grown);
    CHECK(diag::pool_stats().blocks_in_use == before.blocks_in_use);
}

TEST_CASE("alloc pool honours alignments of 64 and 4096 and sends larger ones to the heap") {
    if (!with_pool()) return;
    struct alignas(64) Line { char bytes[64]; };
    void* p64 = nullptr;
    void* p4096 = nullptr;
    void* volatile a4096 = nullptr;
    void* volatile v = nullptr;
    Line* volatile line = nullptr;
    void* big_align = nullptr;
    int rc64 = -1, rc4096 = -1, rc_big = -1;
    std::uint64_t heap_served = 1, heap = 0, overflows = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        rc64 = posix_memalign(&p64, 64, 24);      // small size, larger alignment: class 64
        rc4096 = posix_memalign(&p4096, 4096, 8); // class 4096
        a4096 = aligned_alloc(4096, 4096 * 3);    // class 16 KiB
        v = valloc(100);
        line = new Line; // aligned operator new
        heap_served = count.thread_allocations();
        rc_big = posix_memalign(&big_align, std::size_t{1} << 17, 64); // above a page: the heap
        overflows = count.pool_overflows();
        heap = count.thread_allocations() - heap_served;
    }
    REQUIRE(rc64 == 0);
    REQUIRE(rc4096 == 0);
    REQUIRE(rc_big == 0);
    CHECK(aligned(p64, 64));
    CHECK(aligned(p4096, 4096));
    CHECK(aligned(a4096, 4096));
    CHECK(aligned(v, 4096));
    CHECK(aligned(line, 64));
    CHECK(aligned(big_align, std::size_t{1} << 17));
    for (const void* p : {p64, p4096, static_cast<void*>(a4096), static_cast<void*>(v), static_cast<void*>(line)})
        CHECK(diag::pool_contains(p));
    CHECK_FALSE(diag::pool_contains(big_align));
    CHECK(heap_served == 0);
    CHECK(heap == 1);      // the overflow counts as a heap allocation
    CHECK(overflows == 1); // and as an overflow
    std::free(p64);
    std::free(p4096);
    std::free(a4096);
    std::free(v);
    delete line;
    std::free(big_align);
}

TEST_CASE("alloc pool serves a std::thread allocating inside the scope") {
    if (!with_pool()) return;
    std::uint64_t process_heap = 0, pooled = 0, worker_heap = 1;
    bool worker_in_pool = false;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        std::thread t([&] {
            const auto own = diag::thread_allocation_count();
            auto q = std::make_unique<long[]>(1000);
            std::vector<int> v(100);
            worker_in_pool = diag::pool_contains(q.get()) && diag::pool_contains(v.data());
            worker_heap = diag::thread_allocation_count() - own;
        });
        t.join();
        process_heap = count.process_allocations();
        pooled = count.pool_allocations();
    }
    CHECK(worker_in_pool);
    CHECK(worker_heap == 0);
    CHECK(process_heap == 0); // the thread's own state and TLS included
    CHECK(pooled >= 3);
}

TEST_CASE("alloc pool: another thread's allocation while a scope is alive is no heap allocation, but it shows in that thread's pool count") {
    // The blind spot of issue 25: the scope is process-wide, so a thread that
    // allocates while the perception group's forward holds a scope (a
    // fast-group bug, say) is served from the pool and counted as no heap
    // allocation. Its own thread's pool count shows it.
    if (!with_pool()) return;
    std::uint64_t heap = 1, any = 0, pooled_here = 1;
    bool in_pool = false;
    {
        diag::PoolAllocationScope pool; // held on this thread, as the detector's forward does
        std::thread fast([&] {
            const diag::AllocCounterScope count;
            auto q = std::make_unique<int[]>(64); // the "bug"
            in_pool = diag::pool_contains(q.get());
            heap = count.thread_allocations();
            any = count.thread_any_allocations();
        });
        const diag::AllocCounterScope here;
        fast.join();
        pooled_here = here.thread_pool_allocations();
    }
    CHECK(in_pool);
    CHECK(heap == 0);  // what the heap count alone says: nothing
    CHECK(any == 1);   // what the thread's own count says
    CHECK(pooled_here == 0); // and the scope's thread made none of it
}

TEST_CASE("alloc pool 100k alloc and free cycles keep the high-water mark constant") {
    if (!with_pool()) return;
    const auto sizes = {8, 24, 100, 1000, 5000, 70000, 300000};
    const auto cycle = [&] {
        void* volatile held[8] = {};
        int i = 0;
        for (int s : sizes) held[i++] = std::malloc(static_cast<std::size_t>(s));
        held[i] = std::realloc(std::calloc(3, 50), 400);
        for (void* p : held) std::free(p);
    };
    std::size_t carved_warm = 0, peak_warm = 0, in_use_warm = 0;
    std::size_t carved_end = 0, peak_end = 0, in_use_end = 0;
    std::uint64_t heap = 0, overflows = 0, pooled = 0;
    {
        diag::PoolAllocationScope pool;
        cycle();
        cycle();
        diag::reset_pool_peak();
        cycle();
        auto s = diag::pool_stats();
        carved_warm = s.carved_bytes, peak_warm = s.peak_bytes_in_use, in_use_warm = s.blocks_in_use;
        diag::AllocCounterScope count;
        for (int k = 0; k < 100000; ++k) cycle();
        heap = count.process_allocations();
        overflows = count.pool_overflows();
        pooled = count.pool_allocations();
        s = diag::pool_stats();
        carved_end = s.carved_bytes, peak_end = s.peak_bytes_in_use, in_use_end = s.blocks_in_use;
    }
    CHECK(heap == 0);
    CHECK(overflows == 0);
    CHECK(pooled == 100000u * 9u);
    CHECK(carved_end == carved_warm);
    CHECK(peak_end == peak_warm);
    CHECK(in_use_end == in_use_warm);
}

TEST_CASE("alloc pool sends requests above its largest block to the heap and counts them") {
    if (!with_pool()) return;
    void* volatile big = nullptr;
    std::uint64_t heap = 0, overflows = 0, pooled = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        big = std::malloc(diag::kPoolMaxBlock + 1);
        heap = count.thread_allocations();
        overflows = count.pool_overflows();
        pooled = count.pool_allocations();
    }
    CHECK_FALSE(diag::pool_contains(big));
    CHECK(heap == 1);
    CHECK(overflows == 1);
    CHECK(pooled == 0);
    std::free(big);
}

// Last: exhausting the pool gives its remaining pages to the largest class
// for good, so later cases in the same process would have no room.
TEST_CASE("alloc pool falls back to the heap when exhausted and counts it") {
    if (!with_pool()) return;
    constexpr int kMax = static_cast<int>(kTestPool / diag::kPoolMaxBlock) + 2;
    void* blocks[kMax] = {};
    int served = 0;
    std::uint64_t heap = 0, overflows = 0;
    void* volatile spill = nullptr;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        while (served < kMax) {
            void* p = std::malloc(diag::kPoolMaxBlock);
            if (!diag::pool_contains(p)) {
                spill = p;
                break;
            }
            blocks[served++] = p;
        }
        heap = count.thread_allocations();
        overflows = count.pool_overflows();
    }
    REQUIRE(spill != nullptr);
    CHECK(served >= 1);
    CHECK(served < kMax - 1);
    CHECK(heap == 1);
    CHECK(overflows == 1);
    std::free(spill);
    for (int i = 0; i < served; ++i) std::free(blocks[i]);
    // The freed runs serve the same requests again, without the heap.
    std::uint64_t heap_again = 0;
    {
        diag::AllocCounterScope count;
        diag::PoolAllocationScope pool;
        for (int i = 0; i < served; ++i) blocks[i] = std::malloc(diag::kPoolMaxBlock);
        heap_again = count.thread_allocations();
    }
    CHECK(heap_again == 0);
    for (int i = 0; i < served; ++i) std::free(blocks[i]);
}
