#pragma once
// The control box's schedule as data (F Prime's rate groups, ArduPilot's
// scheduler table): one tick; rate groups that run every `divider` ticks,
// each with its own thread priority and CPU in real-time mode; tasks that
// belong to one group, run in table order, each with a time budget. The
// table is checked once at start-up (validate); the loop never interprets
// anything else at run time.
#include <cstdint>
#include <span>

#include "suturebox/core/result.hpp"

namespace sb::rt {

inline constexpr int kMaxGroups = 8;
inline constexpr int kMaxTasks = 32;

struct RateGroupSpec {
    const char* name = "";
    int divider = 1;   ///< runs every `divider` ticks (group 0, the fast group, must have 1)
    int priority = 0;  ///< SCHED_FIFO priority in real-time mode (1..99; 0: leave the default policy)
    int cpu = -1;      ///< CPU to pin the group's thread to in real-time mode; -1: any
};

struct TaskSpec {
    const char* name = "";
    int group = 0;             ///< index into ScheduleSpec::groups
    std::int64_t budget_ns = 0; ///< a run that takes longer is an overrun
};

struct ScheduleSpec {
    std::int64_t tick_ns = 1'000'000; ///< the fast group's period
    std::span<const RateGroupSpec> groups;
    std::span<const TaskSpec> tasks;
    /// Leaky overrun counter per task: an overrun adds `overrun_increment`,
    /// an on-time run takes one away (down to 0); reaching `overrun_limit`
    /// is a safety event (a task that overruns now and then is tolerated, a
    /// task that overruns more often than 1 in `overrun_increment` is not).
    int overrun_increment = 4;
    int overrun_limit = 20;
    /// The fast group must run at least this often (the dVRK's controllers
    /// cut power after 30 ms without their loop).
    std::int64_t max_fast_period_ns = 10'000'000;
};

/// What validate() found wrong: the reason, and the group or task it is
/// about ("" when it is about the whole table).
struct ScheduleProblem {
    const char* reason = "";
    const char* name = "";
};

/// Checks the table: a positive tick; 1..kMaxGroups groups with names,
/// dividers >= 1, group 0's divider 1 and its period <= max_fast_period_ns,
/// priorities 0..99; 1..kMaxTasks tasks with names, a valid group, a
/// positive budget; names unique; each group's budgets summed within its
/// period (a group whose tasks cannot all run in their period is
/// overcommitted by design); positive leak settings. Returns true when the
/// table is usable, else false with `problem` filled.
bool validate(const ScheduleSpec& spec, ScheduleProblem& problem) noexcept;

} // namespace sb::rt
