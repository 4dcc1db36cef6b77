#include "suturebox/runtime/schedule.hpp"

#include <cstring>

namespace sb::rt {

namespace {
bool problem_is(ScheduleProblem& p, const char* reason, const char* name) noexcept {
    p.reason = reason;
    p.name = name ? name : "";
    return false;
}
bool named(const char* s) noexcept { return s != nullptr && s[0] != '\0'; }
} // namespace

bool validate(const ScheduleSpec& spec, ScheduleProblem& p) noexcept {
    p = {};
    if (!(spec.tick_ns > 0)) return problem_is(p, "the tick must be positive", "");
    if (spec.groups.empty() || spec.groups.size() > static_cast<std::size_t>(kMaxGroups))
        return problem_is(p, "the schedule needs 1 to 8 rate groups", "");
    if (spec.tasks.empty() || spec.tasks.size() > static_cast<std::size_t>(kMaxTasks))
        return problem_is(p, "the schedule needs 1 to 32 tasks", "");
    if (spec.overrun_increment < 1 || spec.overrun_limit < spec.overrun_increment)
        return problem_is(p, "the overrun counter needs an increment >= 1 and a limit >= the increment", "");
    for (std::size_t g = 0; g < spec.groups.size(); ++g) {
        const RateGroupSpec& rg = spec.groups[g];
        if (!named(rg.name)) return problem_is(p, "a rate group has no name", "");
        if (rg.divider < 1) return problem_is(p, "a rate group's divider must be >= 1", rg.name);
        if (rg.priority < 0 || rg.priority > 99) return problem_is(p, "a rate group's priority must be 0..99", rg.name);
        if (rg.cpu < -1 || rg.cpu > 1023) return problem_is(p, "a rate group's cpu must be -1 (any) or 0..1023", rg.name);
        for (std::size_t h = 0; h < g; ++h)
            if (std::strcmp(spec.groups[h].name, rg.name) == 0) return problem_is(p, "two rate groups have the same name", rg.name);
    }
    if (spec.groups[0].divider != 1) return problem_is(p, "the first (fast) group must run every tick (divider 1)", spec.groups[0].name);
    if (spec.tick_ns > spec.max_fast_period_ns)
        return problem_is(p, "the fast group runs too seldom for the arm's heartbeat", spec.groups[0].name);
    std::int64_t budget[kMaxGroups] = {};
    for (std::size_t t = 0; t < spec.tasks.size(); ++t) {
        const TaskSpec& ts = spec.tasks[t];
        if (!named(ts.name)) return problem_is(p, "a task has no name", "");
        if (ts.group < 0 || ts.group >= static_cast<int>(spec.groups.size()))
            return problem_is(p, "a task names a rate group that does not exist", ts.name);
        if (!(ts.budget_ns > 0)) return problem_is(p, "a task's budget must be positive", ts.name);
        for (std::size_t u = 0; u < t; ++u)
            if (std::strcmp(spec.tasks[u].name, ts.name) == 0) return problem_is(p, "two tasks have the same name", ts.name);
        budget[ts.group] += ts.budget_ns;
    }
    for (std::size_t g = 0; g < spec.groups.size(); ++g)
        if (budget[g] > spec.tick_ns * spec.groups[g].divider)
            return problem_is(p, "the group's task budgets add up to more than its period", spec.groups[g].name);
    return true;
}

} // namespace sb::rt
