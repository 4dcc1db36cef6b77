#pragma once
// What the control box asks of the operating system at start-up, after all
// allocation: memory locked (mlockall, so no page fault stalls a cycle) and
// a low CPU wake-up latency (/dev/cpu_dma_latency, held open for the
// process's life). A laptop without privileges still runs: what was not
// granted is said, one line each, and the run goes on.
#include <string>
#include <vector>

namespace sb::rt {

class ProcessRealtime {
public:
    /// `dma_latency_us` < 0: do not ask.
    static ProcessRealtime acquire(bool lock_memory, int dma_latency_us);
    ProcessRealtime(ProcessRealtime&& other) noexcept;
    ProcessRealtime& operator=(ProcessRealtime&&) = delete;
    ~ProcessRealtime();

    bool memory_locked() const noexcept { return memory_locked_; }
    bool dma_latency_held() const noexcept { return dma_fd_ >= 0; }
    const std::vector<std::string>& warnings() const noexcept { return warnings_; }

private:
    ProcessRealtime() = default;
    bool memory_locked_ = false;
    int dma_fd_ = -1;
    std::vector<std::string> warnings_;
};

} // namespace sb::rt
