#pragma once
// What the control box asks of the operating system at start-up, after all
// allocation: memory locked (mlockall, so no page fault stalls a cycle) and
// a low CPU wake-up latency (/dev/cpu_dma_latency, held open for the
// process's life). A laptop without privileges still runs: what was not
// granted is said, one line each, and the run goes on.
#include <cstdint>
#include <string>
#include <vector>

namespace sb::rt {

/// The fast group's wake-up latency as this computer gives it now: a
/// thread at `priority` (SCHED_FIFO where permitted) sleeping to absolute
/// deadlines every `period_ns` on CLOCK_MONOTONIC for `duration_ns`
/// (start-up only: it creates a thread and blocks for the duration).
struct WakeupCalibration {
    std::int64_t samples = 0;
    std::int64_t max_ns = 0;
    std::int64_t p99_ns = 0;
    bool fifo_granted = false;
};
WakeupCalibration measure_wakeup_latency(int priority, std::int64_t period_ns, std::int64_t duration_ns);

/// The checkpoint window for real time, sized from the arm side's own
/// watchdog (`arm_watchdog_ns`: how long the arm's controller waits for the
/// host's heartbeat before it stops the arm; 30 ms on a dVRK): half of it,
/// less one tick, so that a fast cycle late by the whole window still gets
/// its heartbeat to the arm with the other half to spare. Not the measured
/// latency itself: a short calibration does not see this kind of computer's
/// tail (here, 1 s: a few ms; 60 s: 27 ms), and a window sized to it
/// stopped the arm at random. The measurement decides whether the computer
/// may drive the arm at all (realtime_unfit).
std::int64_t realtime_checkpoint_window_ns(std::int64_t arm_watchdog_ns, std::int64_t tick_ns) noexcept;
/// Empty when the calibration fits the window: twice its p99 plus a tick
/// within it (the computer's usual wake-ups, with margin), and no wake-up
/// beyond it (one would have stopped the arm there and then); otherwise why
/// not, with the figures. Not twice the worst: a single spike of a
/// calibration is what the window exists to absorb.
std::string realtime_unfit(const WakeupCalibration& c, std::int64_t window_ns, std::int64_t tick_ns);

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
