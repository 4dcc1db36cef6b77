#pragma once
// FixedRateLoop: the control box's statically allocated fixed-rate loop.
//
// One tick, the schedule as data (schedule.hpp). Every activation of a rate
// group has an absolute deadline on the group's grid, start + k * period;
// the group waits for it with Clock::sleep_until (clock_nanosleep with
// TIMER_ABSTIME on the rig), runs its tasks in table order, and times each
// with the same clock. Per task: runs, errors, overruns (a run longer than
// its budget), a leaky overrun counter, timing statistics; per group:
// activations, wake-up latency, duration, and slips: an activation whose
// deadline has already passed when the previous one ends is skipped, not
// run late and not made up by bursting. A task's leaky counter reaching its
// limit, or a task returning an error, is reported to the SafetySink (the
// supervisor latches the safe stop; the loop goes on, so that it can keep
// commanding the hold and kicking the watchdog).
//
// Two ways to run the same tables and tasks:
//   - run_lockstep(clock, ticks): one thread, tick by tick, every group on
//     its divider, fast group first; with a LockstepClock (the simulator's
//     or a recording's time) the run is bit-identical run after run;
//   - start()/stop(): one thread per group, created at start(), each with
//     its SCHED_FIFO priority and CPU where permitted (realtime.hpp), so
//     the fast group is never held up by perception.
//
// create() allocates everything; after it the loop does not touch the heap.
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/runtime/schedule.hpp"
#include "suturebox/runtime/timing_stats.hpp"

namespace sb::rt {

/// What a task is told about its activation.
struct CycleContext {
    hal::Timestamp deadline;     ///< the activation's place on the group's grid
    hal::Timestamp woke;         ///< when the group woke for it
    std::uint64_t activation = 0; ///< of the task's group, from 0
    /// woke - the deadline the group waited for (before any stale
    /// activations were skipped): the wake-up latency, as cyclictest's.
    std::int64_t wake_latency_ns = 0;
};

class Task {
public:
    virtual ~Task() = default;
    /// One bounded run; no heap, no unbounded wait. An error is a safety event.
    virtual Status run(const CycleContext& cycle) noexcept = 0;
};

/// Where the loop reports timing and sequence faults (the safety supervisor).
class SafetySink {
public:
    virtual ~SafetySink() = default;
    /// `what` is a static string: "overrun limit", "task error".
    virtual void on_loop_fault(const char* group, const char* task, const char* what, hal::Timestamp now) noexcept = 0;
};

struct TaskStats {
    std::uint64_t runs = 0;
    std::uint64_t overruns = 0;
    std::uint64_t errors = 0;
    int leak = 0;                 ///< the leaky overrun counter now
    bool leak_tripped = false;    ///< it reached the limit (reported once until it drains to 0)
    const char* last_error = "";
    TimingStats duration;
};

struct GroupStats {
    std::uint64_t activations = 0;
    std::uint64_t slips = 0;      ///< activations skipped because their deadline had passed
    TimingStats wake_latency;     ///< woke - the deadline waited for (CycleContext::wake_latency_ns)
    TimingStats duration;         ///< all of the group's tasks
};

class FixedRateLoop {
public:
    /// Start-up: checks the table (`problem` says what is wrong) and takes
    /// one task per TaskSpec, in the table's order; the tasks and the sink
    /// must outlive the loop. Allocates all statistics.
    static Result<std::unique_ptr<FixedRateLoop>> create(const ScheduleSpec& spec, std::span<Task* const> tasks,
                                                         SafetySink* sink, ScheduleProblem& problem);
    ~FixedRateLoop();

    /// Lockstep: runs `ticks` ticks on `clock` in the calling thread, from
    /// the clock's present (the first call) or where the last call stopped.
    Status run_lockstep(hal::Clock& clock, std::uint64_t ticks) noexcept;

    /// Real time: one thread per group on `clock` (which must be thread
    /// safe, as MonotonicClock is); applies each group's priority and CPU
    /// where permitted and records what it could not get (warnings()).
    /// Start-up code: creates the threads.
    Status start(hal::Clock& clock);
    /// Stops the threads and waits for them (each finishes its activation).
    void stop();
    bool running() const noexcept { return running_; }

    int group_count() const noexcept { return static_cast<int>(groups_.size()); }
    int task_count() const noexcept { return static_cast<int>(tasks_.size()); }
    const RateGroupSpec& group_spec(int g) const noexcept { return groups_[static_cast<std::size_t>(g)].spec; }
    const TaskSpec& task_spec(int t) const noexcept { return tasks_[static_cast<std::size_t>(t)].spec; }
    /// Statistics; while threads run, read them only after stop().
    const GroupStats& group_stats(int g) const noexcept { return groups_[static_cast<std::size_t>(g)].stats; }
    const TaskStats& task_stats(int t) const noexcept { return tasks_[static_cast<std::size_t>(t)].stats; }
    std::int64_t period_ns(int g) const noexcept { return spec_.tick_ns * group_spec(g).divider; }
    /// What start() could not get (priority, affinity), one line each.
    const std::vector<std::string>& warnings() const noexcept { return warnings_; }

private:
    struct TaskSlot {
        TaskSpec spec;
        Task* task = nullptr;
        TaskStats stats;
    };
    struct GroupSlot {
        RateGroupSpec spec;
        std::vector<int> tasks; ///< indices into tasks_, in table order
        GroupStats stats;
        std::uint64_t next = 0; ///< index of the next activation on the group's grid
    };
    FixedRateLoop() = default;
    /// Activation k may start late within its own period, [d_k, d_k+1);
    /// at `now` past that, the group's stale activations are skipped and
    /// counted as slips. Returns true when activation `next` may run now.
    bool skip_stale(int g, hal::Timestamp now) noexcept;
    /// Runs activation `next` of group `g`, woken at `woke` with the given latency.
    void activate(hal::Clock& clock, int g, hal::Timestamp woke, std::int64_t latency_ns) noexcept;
    hal::Timestamp deadline_of(int g, std::uint64_t k) const noexcept;
    void group_thread(hal::Clock* clock, int g) noexcept;

    ScheduleSpec spec_{};
    std::vector<TaskSlot> tasks_;
    std::vector<GroupSlot> groups_;
    SafetySink* sink_ = nullptr;
    bool started_ = false;
    hal::Timestamp start_{};
    std::uint64_t tick_ = 0; ///< lockstep: the next tick
    std::atomic<bool> stop_requested_{false};
    bool running_ = false;
    std::vector<std::thread> threads_;
    std::vector<std::string> warnings_;
};

} // namespace sb::rt
