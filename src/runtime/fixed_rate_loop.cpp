#include "suturebox/runtime/fixed_rate_loop.hpp"

#include <pthread.h>
#include <sched.h>

#include <cerrno>
#include <cstring>

namespace sb::rt {

FixedRateLoop::~FixedRateLoop() { stop(); }

Result<std::unique_ptr<FixedRateLoop>> FixedRateLoop::create(const ScheduleSpec& spec, std::span<Task* const> tasks,
                                                             SafetySink* sink, ScheduleProblem& problem) {
    if (!validate(spec, problem)) return fail(Errc::invalid_argument, problem.reason);
    if (tasks.size() != spec.tasks.size()) {
        problem = {"one task object per task of the table is needed", ""};
        return fail(Errc::invalid_argument, problem.reason);
    }
    for (std::size_t t = 0; t < tasks.size(); ++t)
        if (tasks[t] == nullptr) {
            problem = {"a task of the table has no task object", spec.tasks[t].name};
            return fail(Errc::invalid_argument, problem.reason);
        }
    std::unique_ptr<FixedRateLoop> loop(new FixedRateLoop());
    loop->spec_ = spec;
    loop->sink_ = sink;
    loop->groups_.resize(spec.groups.size());
    for (std::size_t g = 0; g < spec.groups.size(); ++g) {
        loop->groups_[g].spec = spec.groups[g];
        loop->groups_[g].tasks.reserve(spec.tasks.size());
    }
    loop->tasks_.resize(spec.tasks.size());
    for (std::size_t t = 0; t < spec.tasks.size(); ++t) {
        loop->tasks_[t].spec = spec.tasks[t];
        loop->tasks_[t].task = tasks[t];
        loop->groups_[static_cast<std::size_t>(spec.tasks[t].group)].tasks.push_back(static_cast<int>(t));
    }
    // The spans of the spec are not kept: everything needed was copied.
    loop->spec_.groups = {};
    loop->spec_.tasks = {};
    return loop;
}

hal::Timestamp FixedRateLoop::deadline_of(int g, std::uint64_t k) const noexcept {
    return start_ + static_cast<std::int64_t>(k) * period_ns(g);
}

bool FixedRateLoop::skip_stale(int g, hal::Timestamp now) noexcept {
    GroupSlot& group = groups_[static_cast<std::size_t>(g)];
    if (now < deadline_of(g, group.next + 1)) return true;
    const auto current = static_cast<std::uint64_t>((now - start_) / period_ns(g)); // now is in [d_current, d_current+1)
    group.stats.slips += current - group.next;
    group.next = current;
    return false;
}

void FixedRateLoop::activate(hal::Clock& clock, int g, hal::Timestamp woke, std::int64_t latency_ns) noexcept {
    GroupSlot& group = groups_[static_cast<std::size_t>(g)];
    const CycleContext cycle{deadline_of(g, group.next), woke, group.next, latency_ns};
    group.stats.wake_latency.add(latency_ns);
    hal::Timestamp t0 = woke;
    for (const int t : group.tasks) {
        TaskSlot& slot = tasks_[static_cast<std::size_t>(t)];
        const Status s = slot.task->run(cycle);
        const hal::Timestamp t1 = clock.now();
        const std::int64_t took = t1 - t0;
        t0 = t1;
        TaskStats& st = slot.stats;
        ++st.runs;
        st.duration.add(took);
        if (!s) {
            ++st.errors;
            st.last_error = s.error().reason;
            if (sink_) sink_->on_loop_fault(group.spec.name, slot.spec.name, "task error", t1);
        }
        if (took > slot.spec.budget_ns) {
            ++st.overruns;
            st.leak += spec_.overrun_increment;
            if (st.leak >= spec_.overrun_limit) {
                st.leak = spec_.overrun_limit;
                if (!st.leak_tripped && sink_) sink_->on_loop_fault(group.spec.name, slot.spec.name, "overrun limit", t1);
                st.leak_tripped = true;
            }
        } else if (st.leak > 0) {
            --st.leak;
            if (st.leak == 0) st.leak_tripped = false;
        }
    }
    ++group.stats.activations;
    group.stats.duration.add(t0 - woke);
    ++group.next;
}

Status FixedRateLoop::run_lockstep(hal::Clock& clock, std::uint64_t ticks) noexcept {
    if (running_) return fail(Errc::not_ready, "the loop's threads are running");
    if (!started_) {
        start_ = clock.now();
        started_ = true;
    }
    for (std::uint64_t n = 0; n < ticks; ++n) {
        const std::uint64_t tick = tick_++;
        if (Status s = clock.sleep_until(start_ + static_cast<std::int64_t>(tick) * spec_.tick_ns); !s) return s;
        for (int g = 0; g < group_count(); ++g) {
            const auto divider = static_cast<std::uint64_t>(group_spec(g).divider);
            if (tick % divider != 0) continue;
            GroupSlot& group = groups_[static_cast<std::size_t>(g)];
            if (tick / divider < group.next) continue; // skipped as stale
            const hal::Timestamp now = clock.now();
            const std::int64_t latency = now - deadline_of(g, group.next);
            if (!skip_stale(g, now)) continue; // runs when the loop reaches its current grid point
            activate(clock, g, now, latency);
        }
    }
    return {};
}

void FixedRateLoop::group_thread(hal::Clock* clock, int g) noexcept {
    GroupSlot& group = groups_[static_cast<std::size_t>(g)];
    while (!stop_requested_.load(std::memory_order_acquire)) {
        if (!clock->sleep_until(deadline_of(g, group.next))) break;
        const hal::Timestamp woke = clock->now();
        const std::int64_t latency = woke - deadline_of(g, group.next);
        skip_stale(g, woke);
        activate(*clock, g, woke, latency);
    }
}

Status FixedRateLoop::start(hal::Clock& clock) {
    if (running_) return fail(Errc::not_ready, "the loop is already running");
    warnings_.clear();
    start_ = clock.now() + spec_.tick_ns; // the first activation, a tick from now
    started_ = true;
    for (GroupSlot& group : groups_) group.next = 0;
    stop_requested_.store(false, std::memory_order_release);
    threads_.reserve(groups_.size());
    for (int g = 0; g < group_count(); ++g) {
        threads_.emplace_back(&FixedRateLoop::group_thread, this, &clock, g);
        const RateGroupSpec& rg = group_spec(g);
        const pthread_t handle = threads_.back().native_handle();
        if (rg.priority > 0) {
            sched_param param{};
            param.sched_priority = rg.priority;
            if (const int rc = pthread_setschedparam(handle, SCHED_FIFO, &param); rc != 0)
                warnings_.push_back(std::string("rate group ") + rg.name + ": SCHED_FIFO priority " +
                                    std::to_string(rg.priority) + " not granted (" + std::strerror(rc) +
                                    "); it runs at the default policy");
        }
        if (rg.cpu >= 0) {
            cpu_set_t set;
            CPU_ZERO(&set);
            CPU_SET(static_cast<unsigned>(rg.cpu), &set);
            if (const int rc = pthread_setaffinity_np(handle, sizeof set, &set); rc != 0)
                warnings_.push_back(std::string("rate group ") + rg.name + ": CPU " + std::to_string(rg.cpu) +
                                    " not granted (" + std::strerror(rc) + "); it runs on any CPU");
        }
    }
    running_ = true;
    return {};
}

void FixedRateLoop::stop() {
    stop_requested_.store(true, std::memory_order_release);
    for (std::thread& t : threads_)
        if (t.joinable()) t.join();
    threads_.clear();
    running_ = false;
}

} // namespace sb::rt
