#include "suturebox/runtime/realtime.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <thread>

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

namespace {

std::int64_t monotonic_ns() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

} // namespace

WakeupCalibration measure_wakeup_latency(int priority, std::int64_t period_ns, std::int64_t duration_ns) {
    WakeupCalibration c;
    if (period_ns <= 0 || duration_ns <= 0) return c;
    std::vector<std::int64_t> late;
    late.reserve(static_cast<std::size_t>(duration_ns / period_ns) + 1);
    std::thread t([&] {
        if (priority > 0) {
            sched_param sp{};
            sp.sched_priority = priority;
            c.fifo_granted = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
        }
        std::int64_t next = monotonic_ns() + period_ns;
        const std::int64_t end = next + duration_ns;
        while (next < end) {
            const timespec ts{static_cast<time_t>(next / 1'000'000'000), static_cast<long>(next % 1'000'000'000)};
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
            }
            const std::int64_t woke = monotonic_ns();
            late.push_back(std::max<std::int64_t>(0, woke - next));
            // As the loop does: a late wake-up skips the stale deadlines.
            next += period_ns;
            if (woke >= next) next += ((woke - next) / period_ns + 1) * period_ns;
        }
    });
    t.join();
    c.samples = static_cast<std::int64_t>(late.size());
    if (late.empty()) return c;
    std::sort(late.begin(), late.end());
    c.max_ns = late.back();
    c.p99_ns = late[static_cast<std::size_t>(0.99 * static_cast<double>(late.size() - 1))];
    return c;
}

std::int64_t realtime_checkpoint_window_ns(std::int64_t arm_watchdog_ns, std::int64_t tick_ns) noexcept {
    return std::max<std::int64_t>(tick_ns, arm_watchdog_ns / 2 - tick_ns);
}

std::string realtime_unfit(const WakeupCalibration& c, std::int64_t window_ns, std::int64_t tick_ns) {
    if (c.samples > 0 && 2 * c.p99_ns + tick_ns <= window_ns && c.max_ns <= window_ns) return {};
    char text[320];
    std::snprintf(text, sizeof text,
                  "this computer woke the fast group up to %.3f ms late (p99 %.3f ms, %lld wake-ups, SCHED_FIFO %s) in its "
                  "start-up calibration; the checkpoint window the arm's watchdog allows is %.3f ms, and needs twice the "
                  "p99 plus a tick and every wake-up within it: a PREEMPT_RT kernel, an isolated core, or a quieter computer",
                  static_cast<double>(c.max_ns) * 1e-6, static_cast<double>(c.p99_ns) * 1e-6,
                  static_cast<long long>(c.samples), c.fifo_granted ? "granted" : "refused",
                  static_cast<double>(window_ns) * 1e-6);
    return text;
}

} // namespace sb::rt

