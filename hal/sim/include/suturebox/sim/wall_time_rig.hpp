#pragma once
// WallTimeRig: the simulated rig stepped by wall time, for the control box's
// real-time mode (`suturebox run --realtime`). In lockstep the loop's one
// thread advances the SimRig before every tick; here the world has a thread
// of its own and three threads share the rig:
//
//   world thread (created by start()):  every `step_ns`, advances the rig to
//       the clock's now, one chunk per lock, and exposes a camera frame at
//       every frame time (a value snapshot, FrameSnapshot, taken under the
//       lock at exactly that instant);
//   fast group, through link():  each RobotLink call under the lock (a
//       poll, a command, a heartbeat: microseconds);
//   perception group, through camera():  grab() takes the newest exposed
//       frame not yet delivered (a copy under the lock), or waits for the
//       next exposure, never past its deadline; it renders the copy with
//       the lock released, so the fast group's 1 ms tick never waits for
//       the tens of milliseconds of a render. Only this camera renders.
//
// The lock is a priority-inheriting mutex (PTHREAD_PRIO_INHERIT), so a
// SCHED_FIFO fast group waiting for it lends its priority to the holder.
// Everything is allocated by the constructor and start(); the world's
// steps, the link's calls and grab() do not touch the heap.
#include <pthread.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/sim/sim_rig.hpp"

namespace sb::sim {

/// A mutex with priority inheritance (BasicLockable, for std::lock_guard).
class PiMutex {
public:
    PiMutex() noexcept;
    ~PiMutex();
    PiMutex(const PiMutex&) = delete;
    PiMutex& operator=(const PiMutex&) = delete;
    void lock() noexcept { (void)pthread_mutex_lock(&m_); }
    void unlock() noexcept { (void)pthread_mutex_unlock(&m_); }

private:
    pthread_mutex_t m_;
};

struct WallTimeRigConfig {
    std::int64_t step_ns = 1'000'000; ///< how often the world thread wakes to catch up with the clock
    /// The camera's frame period (0: the camera rig's, e.g. 30 FPS). Frames
    /// are exposed on the grid start() + k * period whether or not anyone
    /// grabs them, as a free-running camera's are.
    std::int64_t frame_period_ns = 0;
    int priority = 0; ///< the world thread's SCHED_FIFO priority (0: the default policy)
};

/// What the world thread did (read after stop(), or through inspect()).
struct WallTimeRigStats {
    std::uint64_t wakeups = 0;
    std::uint64_t chunks = 0;          ///< lock-held advance steps
    std::uint64_t frames_exposed = 0;
    std::int64_t max_lag_ns = 0;       ///< the clock's now less the rig's time, at a wake-up
    std::uint64_t late_wakeups = 0;    ///< wake-ups more than 5 ms behind the clock
    double min_true_tail_mm = 1e300;   ///< the thread's tail, lowest after any chunk
};

class WallTimeRig {
public:
    /// `rig` and `clock` must outlive this; `clock` must be thread safe and
    /// on the rig's time line (OffsetMonotonicClock at the rig's now()).
    WallTimeRig(SimRig& rig, hal::Clock& clock, const WallTimeRigConfig& config);
    ~WallTimeRig();
    WallTimeRig(const WallTimeRig&) = delete;
    WallTimeRig& operator=(const WallTimeRig&) = delete;

    /// Creates the world thread (start-up code); what the OS refused
    /// (SCHED_FIFO) is in warnings().
    Status start();
    /// Stops the world thread and waits for it.
    void stop() noexcept;

    /// The arm's RobotLink, each call under the rig's lock.
    hal::RobotLink& link() noexcept;
    /// The wall-time camera.
    hal::StereoCamera& camera() noexcept;
    /// The arm's state as its last poll() through link() saw it (any thread).
    hal::LinkState last_link_state() const noexcept;

    /// Runs `f(const SimRig&)` under the rig's lock (the simulator's truth
    /// for a progress line; keep it short).
    template <class F>
    decltype(auto) inspect(F&& f) const {
        std::lock_guard<PiMutex> g(mutex_);
        return f(static_cast<const SimRig&>(rig_));
    }
    /// Runs `f(SimRig&)` under the rig's lock (fault injection).
    template <class F>
    decltype(auto) modify(F&& f) {
        std::lock_guard<PiMutex> g(mutex_);
        return f(rig_);
    }

    /// Why the world stopped stepping ("": it did not): a static string.
    const char* failure() const noexcept { return failure_.load(std::memory_order_acquire); }
    WallTimeRigStats stats() const noexcept;
    const std::vector<std::string>& warnings() const noexcept { return warnings_; }

    class Link;
    class Camera;

private:
    void world_thread() noexcept;
    /// Advances the rig to `t` one chunk per lock, exposing frames on the way.
    bool catch_up(hal::Timestamp t) noexcept;

    SimRig& rig_;
    hal::Clock& clock_;
    WallTimeRigConfig config_;
    mutable PiMutex mutex_;
    std::unique_ptr<Link> link_;
    std::unique_ptr<Camera> camera_;
    // Under mutex_:
    std::unique_ptr<FrameSnapshot> exposed_; ///< the newest exposed frame
    std::uint64_t exposed_count_ = 0;        ///< frames exposed so far (exposed_ is frame exposed_count_ - 1)
    hal::Timestamp next_exposure_{};
    WallTimeRigStats stats_;
    // The world thread:
    std::atomic<bool> stop_{false};
    std::atomic<const char*> failure_{""};
    std::thread thread_;
    std::vector<std::string> warnings_;
};

} // namespace sb::sim
