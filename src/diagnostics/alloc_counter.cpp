// See alloc_counter.hpp. Two mechanisms, chosen at compile time:
//  - with AddressSanitizer, the sanitizer owns malloc, so we register its
//    documented hook (__sanitizer_install_malloc_and_free_hooks);
//  - otherwise (glibc), this file defines malloc & co. and forwards to glibc's
//    exported __libc_* entry points. The executable's definitions win symbol
//    resolution, so allocations from libstdc++, Eigen and OpenCV are counted.
#include "suturebox/diagnostics/alloc_counter.hpp"

#include <atomic>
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
#include <malloc.h> // declares memalign, pvalloc
#include <unistd.h> // sysconf
#include <cstdlib>
#endif

namespace {

// initial-exec TLS: reading it never calls into the allocator, which matters
// because we are *inside* malloc when we touch it.
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t t_count = 0;
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t t_bytes = 0;
std::atomic<std::uint64_t> g_count{0};
std::atomic<bool> g_active{false};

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

} // namespace

#if SB_ALLOC_VIA_GLIBC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t size) {
    note_allocation(size);
    return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
    note_allocation(n * size);
    return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
    note_allocation(size);
    return __libc_realloc(p, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
    note_allocation(size);
    return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
    note_allocation(size);
    return __libc_memalign(alignment, size);
}
void* valloc(std::size_t size) {
    note_allocation(size);
    return __libc_memalign(static_cast<std::size_t>(sysconf(_SC_PAGESIZE)), size);
}
void* pvalloc(std::size_t size) {
    const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    note_allocation(size);
    return __libc_memalign(page, (size + page - 1) / page * page);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
    if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
    note_allocation(size);
    void* p = __libc_memalign(alignment, size);
    if (p == nullptr) return ENOMEM;
    *out = p;
    return 0;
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
    library_delete(library_new(1));
    const std::uint64_t after_new = t_count;
    char* copy = library_strdup("x");
    const std::uint64_t after_strdup = t_count;
    std::free(copy);
#if SB_ALLOC_VIA_SANITIZER
    if (!g_active.load()) return false;
#endif
    return after_new != before && after_strdup != after_new;
}

std::uint64_t thread_allocation_count() noexcept { return t_count; }
std::uint64_t process_allocation_count() noexcept { return g_count.load(std::memory_order_relaxed); }
std::uint64_t thread_allocated_bytes() noexcept { return t_bytes; }

} // namespace sb::diag
