// See alloc_counter.hpp. Two mechanisms, chosen at compile time:
//  - with AddressSanitizer, the sanitizer owns malloc, so we register its
//    documented hook (__sanitizer_install_malloc_and_free_hooks); no pool;
//  - otherwise (glibc), this file defines malloc & co. and free, and
//    forwards to glibc's exported __libc_* entry points (glibc documents this
//    replacement: "Replacing malloc" in its manual). The executable's
//    definitions win symbol resolution, so allocations from libstdc++, Eigen,
//    OpenCV and libc itself are counted, and served from the pool inside a
//    PoolAllocationScope.
//
// Everything below runs inside malloc: it allocates nothing, takes no lock
// but the pool's spinlock, touches only initial-exec TLS, and all of its
// state is constant-initialised (usable before main and after exit).
#include "suturebox/diagnostics/alloc_counter.hpp"

#include <atomic>
#include <bit>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define SB_ALLOC_VIA_SANITIZER 1
// Declared here because g++'s libasan ships the entry point without the header.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
#elif defined(__GLIBC__) || defined(__linux__)
#define SB_ALLOC_VIA_GLIBC 1
#include <dlfcn.h>    // dlsym(RTLD_NEXT): glibc's malloc_usable_size
#include <malloc.h>   // declares memalign, pvalloc, malloc_usable_size
#include <sched.h>    // sched_yield
#include <sys/mman.h> // mmap, mlock
#include <unistd.h>   // sysconf
#endif

namespace {

// initial-exec TLS: reading it never calls into the allocator, which matters
// because we are *inside* malloc when we touch it.
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t t_count = 0;
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t t_bytes = 0;
// Pool allocations of this thread: the pool's scope is process-wide, so a
// thread other than the scope's opener is served too; counted per thread,
// its allocations stay visible to a test of that thread's cycle.
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t t_pool_count = 0;
constinit std::atomic<std::uint64_t> g_count{0};
constinit std::atomic<bool> g_active{false};
constinit std::atomic<std::uint64_t> g_pool_allocs{0};
constinit std::atomic<std::uint64_t> g_pool_overflows{0};

inline void note_allocation(std::size_t size) noexcept {
    ++t_count;
    t_bytes += size;
    g_count.fetch_add(1, std::memory_order_relaxed);
}

#if SB_ALLOC_VIA_SANITIZER
void on_malloc(const volatile void*, std::size_t size) { note_allocation(size); }
void on_free(const volatile void*) {}
struct InstallHooks {
    InstallHooks() { g_active.store(__sanitizer_install_malloc_and_free_hooks(on_malloc, on_free) != 0); }
} install_hooks;
#endif

#if SB_ALLOC_VIA_GLIBC
// ---------------------------------------------------------------------------
// The pool (see the header for the design).

constexpr std::size_t kPage = sb::diag::kPoolPageBytes;
constexpr unsigned kPageShift = 16;
static_assert(std::size_t{1} << kPageShift == kPage);
constexpr unsigned kMinShift = 4;  // 16 B
constexpr unsigned kMaxShift = 22; // 4 MiB
static_assert(std::size_t{1} << kMinShift == sb::diag::kPoolMinBlock);
static_assert(std::size_t{1} << kMaxShift == sb::diag::kPoolMaxBlock);
constexpr unsigned kClasses = kMaxShift - kMinShift + 1;
constexpr std::uint8_t kUncarved = 0xff;
constexpr std::size_t kMaxPages = std::size_t{1} << 20; // 64 GiB
constexpr std::size_t kMallocAlign = alignof(std::max_align_t);

struct FreeBlock {
    FreeBlock* next;
};

/// The pool's state, guarded by g_lock. All zero: no pool.
struct Pool {
    unsigned char* base = nullptr;
    std::uint8_t* page_class = nullptr; // one entry per page: class index or kUncarved
    std::size_t pages = 0;
    std::size_t next_page = 0; // pages [0, next_page) are carved
    FreeBlock* free_list[kClasses] = {};
    unsigned char* bump[kClasses] = {};     // classes up to a page: the page being carved
    unsigned char* bump_end[kClasses] = {};
    std::size_t bytes_in_use = 0;
    std::size_t peak_bytes_in_use = 0;
    std::size_t blocks_in_use = 0;
    bool locked = false;
};

constinit Pool g_pool{};
constinit std::atomic_flag g_lock{}; // clear (C++20)
// Published after the region is ready; read without the lock by free and
// malloc_usable_size (a pool pointer cannot exist before they are set).
constinit std::atomic<std::uintptr_t> g_base{0};
constinit std::atomic<std::size_t> g_size{0};
constinit std::atomic<int> g_depth{0};         // PoolAllocationScopes alive, process-wide
constinit std::atomic<int> g_reserve_state{0}; // 0 none, 1 reserving, 2 reserved, 3 failed (may retry)

inline void cpu_relax() noexcept {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__) || defined(__arm__)
    asm volatile("yield");
#endif
}

struct SpinGuard {
    SpinGuard() noexcept {
        for (unsigned spins = 0; g_lock.test_and_set(std::memory_order_acquire);) {
            while (g_lock.test(std::memory_order_relaxed)) {
                if (++spins < 64) cpu_relax();
                else sched_yield();
            }
        }
    }
    ~SpinGuard() { g_lock.clear(std::memory_order_release); }
    SpinGuard(const SpinGuard&) = delete;
    SpinGuard& operator=(const SpinGuard&) = delete;
};

inline bool in_scope() noexcept { return g_depth.load(std::memory_order_relaxed) > 0; }

inline bool is_pool(const void* p) noexcept {
    // g_size first: it is published after g_base, so a non-zero size implies
    // the matching base (and before reservation size 0 matches nothing).
    const std::size_t size = g_size.load(std::memory_order_acquire);
    const auto u = reinterpret_cast<std::uintptr_t>(p);
    return u - g_base.load(std::memory_order_relaxed) < size;
}

inline std::size_t class_bytes(unsigned cls) noexcept { return std::size_t{1} << (cls + kMinShift); }

/// The class serving `size` bytes at `align`, or kClasses when none can.
inline unsigned class_for(std::size_t size, std::size_t align) noexcept {
    if (align > kPage || (align & (align - 1)) != 0) return kClasses;
    std::size_t need = size > align ? size : align;
    if (need > sb::diag::kPoolMaxBlock) return kClasses;
    if (need < sb::diag::kPoolMinBlock) need = sb::diag::kPoolMinBlock;
    const unsigned shift = static_cast<unsigned>(std::bit_width(need - 1)); // ceil(log2(need))
    return shift - kMinShift;
}

/// One block of class `cls`, or nullptr (no pool or exhausted). Counts it.
void* pool_take(unsigned cls) noexcept {
    SpinGuard guard;
    Pool& p = g_pool;
    if (p.base == nullptr) return nullptr;
    const std::size_t bytes = class_bytes(cls);
    void* out = nullptr;
    if (FreeBlock* b = p.free_list[cls]) {
        p.free_list[cls] = b->next;
        out = b;
    } else if (bytes <= kPage) {
        if (p.bump[cls] == p.bump_end[cls]) {
            if (p.next_page >= p.pages) return nullptr;
            p.page_class[p.next_page] = static_cast<std::uint8_t>(cls);
            p.bump[cls] = p.base + p.next_page * kPage;
            p.bump_end[cls] = p.bump[cls] + kPage;
            ++p.next_page;
        }
        out = p.bump[cls];
        p.bump[cls] += bytes;
    } else {
        const std::size_t run = bytes / kPage;
        if (p.pages - p.next_page < run) return nullptr;
        for (std::size_t i = 0; i < run; ++i) p.page_class[p.next_page + i] = static_cast<std::uint8_t>(cls);
        out = p.base + p.next_page * kPage;
        p.next_page += run;
    }
    p.bytes_in_use += bytes;
    if (p.bytes_in_use > p.peak_bytes_in_use) p.peak_bytes_in_use = p.bytes_in_use;
    ++p.blocks_in_use;
    g_pool_allocs.fetch_add(1, std::memory_order_relaxed);
    ++t_pool_count;
    return out;
}

/// The class of a pool block (the caller checked is_pool).
inline unsigned pool_class_of(const void* ptr) noexcept {
    const std::size_t page = (reinterpret_cast<std::uintptr_t>(ptr) - g_base.load(std::memory_order_acquire)) >> kPageShift;
    return g_pool.page_class[page]; // set under the lock before the block was handed out; never changes
}

void pool_give_back(void* ptr) noexcept {
    const unsigned cls = pool_class_of(ptr);
    SpinGuard guard;
    Pool& p = g_pool;
    auto* b = static_cast<FreeBlock*>(ptr);
    b->next = p.free_list[cls];
    p.free_list[cls] = b;
    p.bytes_in_use -= class_bytes(cls);
    --p.blocks_in_use;
}

/// Pool allocation by the scope rule: a block, or nullptr after counting an
/// overflow (the caller then allocates from the heap and counts that).
inline void* pool_alloc_in_scope(std::size_t size, std::size_t align) noexcept {
    const unsigned cls = class_for(size, align);
    if (cls < kClasses)
        if (void* p = pool_take(cls)) return p;
    g_pool_overflows.fetch_add(1, std::memory_order_relaxed);
    return nullptr;
}

// glibc exports no __libc_malloc_usable_size; its malloc_usable_size is
// found once behind ours (dlsym may allocate: it is called at load time and
// from reserve_pool, both outside the cycle, and lazily as a last resort).
using UsableSizeFn = std::size_t (*)(void*);
constinit std::atomic<UsableSizeFn> g_libc_usable{nullptr};

UsableSizeFn libc_usable_size() noexcept {
    UsableSizeFn f = g_libc_usable.load(std::memory_order_acquire);
    if (f == nullptr) {
        f = reinterpret_cast<UsableSizeFn>(dlsym(RTLD_NEXT, "malloc_usable_size"));
        g_libc_usable.store(f, std::memory_order_release);
    }
    return f;
}

__attribute__((constructor)) void resolve_libc_usable_size() { (void)libc_usable_size(); }
#endif // SB_ALLOC_VIA_GLIBC

} // namespace

#if SB_ALLOC_VIA_GLIBC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {

/// The allocation rule for every entry point: the pool inside a scope, else
/// (or on overflow) the heap, counted. `align` is a power of two.
void* allocate(std::size_t size, std::size_t align) noexcept {
    if (in_scope())
        if (void* p = pool_alloc_in_scope(size, align)) return p;
    note_allocation(size);
    return align <= kMallocAlign ? __libc_malloc(size) : __libc_memalign(align, size);
}

} // namespace

extern "C" {

void* malloc(std::size_t size) { return allocate(size, kMallocAlign); }

void free(void* p) {
    if (is_pool(p)) pool_give_back(p);
    else __libc_free(p);
}

void* calloc(std::size_t n, std::size_t size) {
    std::size_t bytes = 0;
    if (__builtin_mul_overflow(n, size, &bytes)) {
        errno = ENOMEM;
        return nullptr;
    }
    if (in_scope())
        if (void* p = pool_alloc_in_scope(bytes, kMallocAlign)) return std::memset(p, 0, bytes);
    note_allocation(bytes);
    return __libc_calloc(n, size);
}

void* realloc(void* p, std::size_t size) {
    if (p == nullptr) return allocate(size, kMallocAlign);
    const bool from_pool = is_pool(p);
    if (!from_pool && !in_scope()) {
        note_allocation(size);
        return __libc_realloc(p, size);
    }
    if (size == 0) { // glibc's realloc(p, 0) frees p and returns nullptr
        free(p);
        return nullptr;
    }
    std::size_t old_size = 0;
    if (from_pool) {
        old_size = class_bytes(pool_class_of(p));
    } else {
        const UsableSizeFn usable = libc_usable_size();
        if (usable == nullptr) { // cannot copy safely: let glibc move it (counted as an overflow)
            g_pool_overflows.fetch_add(1, std::memory_order_relaxed);
            note_allocation(size);
            return __libc_realloc(p, size);
        }
        old_size = usable(p);
    }
    void* q = allocate(size, kMallocAlign);
    if (q == nullptr) return nullptr; // p stays valid, as realloc requires
    std::memcpy(q, p, old_size < size ? old_size : size);
    free(p);
    return q;
}

void* reallocarray(void* p, std::size_t n, std::size_t size) {
    std::size_t bytes = 0;
    if (__builtin_mul_overflow(n, size, &bytes)) {
        errno = ENOMEM;
        return nullptr;
    }
    return realloc(p, bytes);
}

void* memalign(std::size_t alignment, std::size_t size) {
    // glibc rounds a non-power-of-two alignment up; so do we.
    std::size_t a = alignment < kMallocAlign ? kMallocAlign : alignment;
    if ((a & (a - 1)) != 0) a = std::bit_ceil(a);
    return allocate(size, a);
}

void* aligned_alloc(std::size_t alignment, std::size_t size) { return memalign(alignment, size); }

void* valloc(std::size_t size) { return allocate(size, static_cast<std::size_t>(sysconf(_SC_PAGESIZE))); }

void* pvalloc(std::size_t size) {
    const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    return allocate((size + page - 1) / page * page, page);
}

int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
    if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
    void* p = allocate(size, alignment < kMallocAlign ? kMallocAlign : alignment);
    if (p == nullptr) return ENOMEM;
    *out = p;
    return 0;
}

std::size_t malloc_usable_size(void* p) noexcept {
    if (p == nullptr) return 0;
    if (is_pool(p)) return class_bytes(pool_class_of(p));
    const UsableSizeFn usable = libc_usable_size();
    return usable != nullptr ? usable(p) : 0;
}

} // extern "C"
#endif

namespace sb::diag {

bool alloc_hook_active() noexcept {
    // Prove the hook sees allocations made *elsewhere*, rather than assume
    // it: a call to our own malloc from this file could be inlined and count
    // even where interposition fails (e.g. a link that hides the symbols).
    // libstdc++'s operator new and libc's strdup both allocate through the
    // dynamic linker's malloc; called through volatile pointers so that the
    // compiler cannot elide the pair.
    void* (*volatile library_new)(std::size_t) = &::operator new;
    void (*volatile library_delete)(void*) noexcept = &::operator delete;
    char* (*volatile library_strdup)(const char*) = &::strdup;
    const std::uint64_t before = t_count;
    const std::uint64_t pool_before = g_pool_allocs.load(std::memory_order_relaxed);
    library_delete(library_new(1));
    const std::uint64_t after_new = t_count;
    char* copy = library_strdup("x");
    const std::uint64_t after_strdup = t_count;
    std::free(copy);
    const std::uint64_t pooled = g_pool_allocs.load(std::memory_order_relaxed) - pool_before;
#if SB_ALLOC_VIA_SANITIZER
    if (!g_active.load()) return false;
#endif
    if (pooled != 0) return pooled >= 2; // called inside a PoolAllocationScope: the pool saw them
    return after_new != before && after_strdup != after_new;
}

std::uint64_t thread_allocation_count() noexcept { return t_count; }
std::uint64_t process_allocation_count() noexcept { return g_count.load(std::memory_order_relaxed); }
std::uint64_t thread_allocated_bytes() noexcept { return t_bytes; }
std::uint64_t thread_pool_allocation_count() noexcept { return t_pool_count; }

std::uint64_t pool_allocation_count() noexcept { return g_pool_allocs.load(std::memory_order_relaxed); }
std::uint64_t pool_overflow_count() noexcept { return g_pool_overflows.load(std::memory_order_relaxed); }

const char* to_string(PoolReserveResult r) noexcept {
    switch (r) {
        case PoolReserveResult::ok: return "ok";
        case PoolReserveResult::unsupported: return "the allocation pool is not available in this build (sanitizer or non-glibc)";
        case PoolReserveResult::already_reserved: return "the allocation pool is already reserved (reserve_pool is called once)";
        case PoolReserveResult::scope_active: return "a PoolAllocationScope is active";
        case PoolReserveResult::bad_size: return "the pool size must be between one 64 KiB page and 64 GiB";
        case PoolReserveResult::mapping_failed: return "mmap could not reserve the pool";
    }
    return "unknown";
}

#if SB_ALLOC_VIA_GLIBC

bool pool_supported() noexcept { return true; }
bool pool_available() noexcept { return g_size.load(std::memory_order_acquire) != 0; }
bool pool_contains(const void* p) noexcept { return is_pool(p); }

PoolReserveResult reserve_pool(std::size_t bytes) noexcept {
    if (bytes < kPage || bytes > kMaxPages * kPage) return PoolReserveResult::bad_size;
    int expected = 0;
    if (!g_reserve_state.compare_exchange_strong(expected, 1) &&
        !(expected == 3 && g_reserve_state.compare_exchange_strong(expected, 1)))
        return PoolReserveResult::already_reserved;
    if (in_scope()) {
        g_reserve_state.store(3);
        return PoolReserveResult::scope_active;
    }
    (void)libc_usable_size(); // resolved now, before any cycle
    const std::size_t pages = (bytes + kPage - 1) / kPage;
    const std::size_t data_bytes = pages * kPage;
    const auto sys_page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    const std::size_t table_bytes = (pages + sys_page - 1) / sys_page * sys_page;
    // One mapping: the page table, then the data region aligned to kPage.
    const std::size_t map_bytes = table_bytes + kPage + data_bytes;
    void* map = mmap(nullptr, map_bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    if (map == MAP_FAILED) {
        g_reserve_state.store(3);
        return PoolReserveResult::mapping_failed;
    }
    auto* table = static_cast<std::uint8_t*>(map);
    const auto data_at = (reinterpret_cast<std::uintptr_t>(table) + table_bytes + kPage - 1) & ~(std::uintptr_t{kPage} - 1);
    auto* data = reinterpret_cast<unsigned char*>(data_at);
    // Prefault: write every byte once, so no page fault happens in the cycle.
    std::memset(table, kUncarved, table_bytes);
    std::memset(data, 0, data_bytes);
    const bool locked = mlock(map, map_bytes) == 0;
    {
        SpinGuard guard;
        g_pool.base = data;
        g_pool.page_class = table;
        g_pool.pages = pages;
        g_pool.next_page = 0;
        g_pool.locked = locked;
    }
    g_base.store(data_at, std::memory_order_release);
    g_size.store(data_bytes, std::memory_order_release);
    g_reserve_state.store(2);
    return PoolReserveResult::ok;
}

PoolStats pool_stats() noexcept {
    SpinGuard guard;
    PoolStats s;
    s.reserved_bytes = g_pool.pages * kPage;
    s.carved_bytes = g_pool.next_page * kPage;
    s.bytes_in_use = g_pool.bytes_in_use;
    s.peak_bytes_in_use = g_pool.peak_bytes_in_use;
    s.blocks_in_use = g_pool.blocks_in_use;
    s.allocations = g_pool_allocs.load(std::memory_order_relaxed);
    s.overflows = g_pool_overflows.load(std::memory_order_relaxed);
    s.locked = g_pool.locked;
    return s;
}

void reset_pool_peak() noexcept {
    SpinGuard guard;
    g_pool.peak_bytes_in_use = g_pool.bytes_in_use;
}

PoolAllocationScope::PoolAllocationScope() noexcept { g_depth.fetch_add(1, std::memory_order_acq_rel); }
PoolAllocationScope::~PoolAllocationScope() { g_depth.fetch_sub(1, std::memory_order_acq_rel); }

#else // sanitizer builds: no pool

bool pool_supported() noexcept { return false; }
bool pool_available() noexcept { return false; }
bool pool_contains(const void*) noexcept { return false; }
PoolReserveResult reserve_pool(std::size_t) noexcept { return PoolReserveResult::unsupported; }
PoolStats pool_stats() noexcept { return {}; }
void reset_pool_peak() noexcept {}
PoolAllocationScope::PoolAllocationScope() noexcept = default;
PoolAllocationScope::~PoolAllocationScope() = default;

#endif

} // namespace sb::diag
