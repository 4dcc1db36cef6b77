#include "suturebox/runtime/realtime.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>

namespace sb::rt {

ProcessRealtime ProcessRealtime::acquire(bool lock_memory, int dma_latency_us) {
    ProcessRealtime r;
#if defined(__SANITIZE_ADDRESS__)
    // ASan's shadow memory is terabytes of reserved address space: locking
    // it is not what a sanitizer build is for.
    if (lock_memory) {
        r.warnings_.push_back("memory not locked: sanitizer build");
        lock_memory = false;
    }
#endif
    if (lock_memory) {
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) r.memory_locked_ = true;
        else r.warnings_.push_back(std::string("memory not locked (mlockall: ") + std::strerror(errno) +
                                   "); page faults may stall a cycle");
    }
    if (dma_latency_us >= 0) {
        const int fd = ::open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
        if (fd < 0) {
            r.warnings_.push_back(std::string("low CPU wake-up latency not granted (/dev/cpu_dma_latency: ") +
                                  std::strerror(errno) + ")");
        } else {
            const std::int32_t value = dma_latency_us;
            if (::write(fd, &value, sizeof value) != static_cast<ssize_t>(sizeof value)) {
                r.warnings_.push_back(std::string("low CPU wake-up latency not granted (write: ") + std::strerror(errno) + ")");
                ::close(fd);
            } else {
                r.dma_fd_ = fd; // the request holds while the file stays open
            }
        }
    }
    return r;
}

ProcessRealtime::ProcessRealtime(ProcessRealtime&& other) noexcept
    : memory_locked_(other.memory_locked_), dma_fd_(other.dma_fd_), warnings_(std::move(other.warnings_)) {
    other.dma_fd_ = -1;
    other.memory_locked_ = false;
}

ProcessRealtime::~ProcessRealtime() {
    if (dma_fd_ >= 0) ::close(dma_fd_);
    if (memory_locked_) munlockall();
}

} // namespace sb::rt
