#include <catch2/catch.hpp>

#include <chrono>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/tracking/thread_tracker.hpp"
#include "thread_maps.hpp"

using sb::hal::LockstepClock;
using sb::hal::Timestamp;
using sb::rt::CycleContext;
using sb::rt::FixedRateLoop;
using sb::rt::RateGroupSpec;
using sb::rt::ScheduleProblem;
using sb::rt::ScheduleSpec;
using sb::rt::TaskSpec;

namespace {

/// A task whose run costs `cost_ns` of simulated time (it advances the
/// lockstep clock), and records when it ran.
class CostTask final : public sb::rt::Task {
public:
    CostTask(LockstepClock* clock, std::int64_t cost_ns) : clock_(clock), cost_ns_(cost_ns) { starts_.reserve(100'000); }
    sb::Status run(const CycleContext& c) noexcept override {
        if (starts_.size() < starts_.capacity()) starts_.push_back(c.woke.ns);
        if (clock_) clock_->advance(next_cost_ns >= 0 ? next_cost_ns : cost_ns_);
        next_cost_ns = -1;
        if (fail_next) {
            fail_next = false;
            return sb::fail(sb::Errc::device_fault, "injected");
        }
        return {};
    }
    const std::vector<std::int64_t>& starts() const { return starts_; }
    std::int64_t next_cost_ns = -1; ///< >= 0: the next run costs this instead
    bool fail_next = false;

private:
    LockstepClock* clock_;
    std::int64_t cost_ns_;
    std::vector<std::int64_t> starts_;
};

struct RecordingSink final : sb::rt::SafetySink {
    struct Fault {
        std::string group, task, what;
        std::int64_t ns;
    };
    std::vector<Fault> faults;
    RecordingSink() { faults.reserve(64); }
    void on_loop_fault(const char* group, const char* task, const char* what, Timestamp now) noexcept override {
        if (faults.size() < faults.capacity()) faults.push_back({group, task, what, now.ns});
    }
};

const RateGroupSpec kGroups[] = {{"fast", 1, 0, -1}, {"perception", 33, 0, -1}};
const TaskSpec kTasks[] = {{"link", 0, 300'000}, {"perception", 1, 25'000'000}};

ScheduleSpec spec_1khz() {
    ScheduleSpec spec;
    spec.tick_ns = 1'000'000;
    spec.groups = kGroups;
    spec.tasks = kTasks;
    return spec;
}

std::unique_ptr<FixedRateLoop> make_loop(std::vector<sb::rt::Task*> tasks, sb::rt::SafetySink* sink,
                                         const ScheduleSpec& spec = spec_1khz()) {
    ScheduleProblem problem;
    auto loop = FixedRateLoop::create(spec, tasks, sink, problem);
    INFO(problem.reason);
    REQUIRE(loop.has_value());
    return std::move(*loop);
}

/// The link (0.1 ms a tick) and a perception task of the given cost on
/// the 1 kHz table, run `ticks` ticks in lockstep.
struct LinkAndPerception {
    LockstepClock clock;
    CostTask link, perception;
    RecordingSink sink;
    std::unique_ptr<FixedRateLoop> loop;
    LinkAndPerception(std::int64_t perception_ns, std::uint64_t ticks) : link(&clock, 100'000), perception(&clock, perception_ns) {
        loop = make_loop({&link, &perception}, &sink);
        REQUIRE(loop->run_lockstep(clock, ticks));
    }
};

} // namespace

TEST_CASE("lockstep: every group runs on its divider at its deadline") {
    LockstepClock clock(Timestamp{5'000});
    // Both fit in one tick: one thread models one CPU, so a longer perception
    // run would hold the fast group up (the next test).
    CostTask link(&clock, 100'000), perception(&clock, 500'000);
    RecordingSink sink;
    auto loop = make_loop({&link, &perception}, &sink);
    REQUIRE(loop->run_lockstep(clock, 660));
    CHECK(loop->group_stats(0).activations == 660);
    CHECK(loop->group_stats(1).activations == 20);
    CHECK(loop->group_stats(0).slips == 0);
    CHECK(loop->group_stats(1).slips == 0);
    // The fast group's tick 33 k shares its tick with perception and runs first, on time.
    CHECK(link.starts()[33] == 5'000 + 33'000'000);
    CHECK(perception.starts()[1] == 5'000 + 33'000'000 + 100'000);
    CHECK(loop->task_stats(1).duration.max_ns == 500'000);
    CHECK(loop->task_stats(0).overruns == 0);
    CHECK(sink.faults.empty());
    // A second call goes on where the first stopped.
    REQUIRE(loop->run_lockstep(clock, 33));
    CHECK(loop->group_stats(1).activations == 21);
}

TEST_CASE("lockstep: an injected overrun is counted, and the leaky counter's limit is a safety event") {
    LockstepClock clock;
    CostTask link(&clock, 100'000), perception(&clock, 1'000'000);
    RecordingSink sink;
    auto loop = make_loop({&link, &perception}, &sink);
    link.next_cost_ns = 400'000; // one run over its 300 us budget
    REQUIRE(loop->run_lockstep(clock, 10));
    CHECK(loop->task_stats(0).overruns == 1);
    CHECK(loop->task_stats(0).leak == 0); // 4, then drained by 9 on-time runs... down to 0
    CHECK(sink.faults.empty());
    // Overruns every run: +4 each, the limit of 20 after 5 runs; reported once.
    std::int64_t cost = 400'000;
    for (int i = 0; i < 8; ++i) {
        link.next_cost_ns = cost;
        REQUIRE(loop->run_lockstep(clock, 1));
    }
    CHECK(loop->task_stats(0).overruns == 9);
    REQUIRE(sink.faults.size() == 1);
    CHECK(sink.faults[0].task == "link");
    CHECK(sink.faults[0].what == "overrun limit");
    CHECK(loop->task_stats(0).leak_tripped);
}

TEST_CASE("lockstep: missed cycles are skipped, never burst") {
    // One thread models one CPU: a task that runs long holds the other
    // group up, and every grid point it made a group miss is skipped and
    // counted as a slip, not run late in a burst. The figures below are
    // worked out by hand from the rule in FixedRateLoop's header (an
    // activation may start late within its own period; past it, the stale
    // ones are skipped), tick by tick.
    SECTION("perception (80 ms) overruns its 33 ms period") {
        LinkAndPerception run(80'000'000, 1000);
        const auto& fast = run.loop->group_stats(0);
        const auto& slow = run.loop->group_stats(1);
        const CostTask& perception = run.perception;
        // Perception's run j starts where run j-1 ended, 0.1 ms + 80 j ms
        // (the link's 0.1 ms at tick 0 first), because that instant still
        // lies in the window of grid point floor((0.1 + 80 j) / 33): points
        // 0, 2, 4, 7, 9, 12, 14, 16, 19, 21, 24, 26, 29 run (13), the other
        // 18 of 0..30 (tick 990 is the last of the 1000) are skipped.
        CHECK(slow.activations == 13);
        CHECK(slow.slips == 18);
        REQUIRE(perception.starts().size() == 13);
        for (std::size_t j = 0; j < 13; ++j) CHECK(perception.starts()[j] == 100'000 + 80'000'000 * static_cast<std::int64_t>(j));
        CHECK(run.loop->task_stats(1).overruns == 13);
        // The fast group: each time its tick comes round, perception has
        // started again, so it runs at tick 0 only; its grid points 1..1039
        // (the clock ends at 1040.1 ms) are all skipped.
        CHECK(fast.activations == 1);
        CHECK(fast.slips == 1039);
        CHECK(run.clock.now().ns == 1'040'100'000);
    }
    SECTION("perception (20 ms) fits its period, the fast group waits for it") {
        LinkAndPerception run(20'000'000, 1000);
        const auto& fast = run.loop->group_stats(0);
        const auto& slow = run.loop->group_stats(1);
        // Every 33 ms: the link at 33 k, perception 33 k + 0.1 to + 20.1;
        // the fast ticks 33 k + 1 .. + 19 have passed (19 slips); tick
        // 33 k + 20 runs late within its period (at + 20.1, latency 0.1 ms),
        // then 21 .. 32 on time: 14 runs. 30 such blocks up to tick 989;
        // tick 990 runs, perception to 1010.1, and 991 .. 1009 are skipped.
        CHECK(slow.activations == 31);
        CHECK(slow.slips == 0);
        CHECK(fast.activations == 30 * 14 + 1);
        CHECK(fast.slips == 30 * 19 + 19);
        CHECK(fast.wake_latency.max_ns == 100'000);
        CHECK(fast.wake_latency.count == fast.activations);
        // Never a burst: the closest two fast runs are tick 33 k + 20's late
        // start (+ 20.1) and tick + 21's on-time one.
        const auto& starts = run.link.starts();
        std::int64_t closest = 1'000'000;
        for (std::size_t i = 1; i < starts.size(); ++i) closest = std::min(closest, starts[i] - starts[i - 1]);
        CHECK(closest == 900'000);
        CHECK(starts[0] == 0);
        CHECK(starts[1] == 20'100'000); // tick 20, late within its period
        CHECK(starts[2] == 21'000'000); // tick 21, on time
        CHECK(run.sink.faults.empty());
    }
}

TEST_CASE("lockstep: a task error is reported and the loop goes on") {
    LockstepClock clock;
    CostTask link(&clock, 100'000), perception(&clock, 1'000'000);
    RecordingSink sink;
    auto loop = make_loop({&link, &perception}, &sink);
    perception.fail_next = true;
    REQUIRE(loop->run_lockstep(clock, 100));
    REQUIRE(sink.faults.size() == 1);
    CHECK(sink.faults[0].what == "task error");
    CHECK(sink.faults[0].group == "perception");
    CHECK(loop->task_stats(1).errors == 1);
    CHECK(std::string(loop->task_stats(1).last_error) == "injected");
    CHECK(loop->group_stats(0).activations == 100);
}

TEST_CASE("lockstep runs are bit-identical run after run") {
    const auto run = [] {
        LockstepClock clock;
        CostTask link(&clock, 120'000), perception(&clock, 40'000'000);
        auto loop = make_loop({&link, &perception}, nullptr);
        REQUIRE(loop->run_lockstep(clock, 2000));
        std::vector<std::uint64_t> out;
        for (int g = 0; g < 2; ++g) {
            const auto& s = loop->group_stats(g);
            out.insert(out.end(), {s.activations, s.slips, static_cast<std::uint64_t>(s.wake_latency.sum_ns),
                                   static_cast<std::uint64_t>(s.duration.max_ns)});
            out.insert(out.end(), s.wake_latency.histogram.begin(), s.wake_latency.histogram.end());
        }
        out.insert(out.end(), link.starts().begin(), link.starts().end());
        out.insert(out.end(), perception.starts().begin(), perception.starts().end());
        return out;
    };
    const std::vector<std::uint64_t> first = run();
    CHECK(first == run());
    // And what the run is, worked out by hand (the rule of "missed cycles
    // are skipped" above): perception's runs follow each other back to back
    // from 0.12 ms (after the link's tick 0), 40 ms each; the fast group
    // gets its tick only when a run ends inside the tick on which the next
    // perception grid point falls: 0.12 + 40 n = 33 k + 0.12 first for
    // n = 33, at 1320.12 ms. After it perception goes on from 1320.24 ms.
    // Runs by tick 1999: 33 + 18 perception (grid points 0..60), 2 fast.
    const auto field = [&](int g, int i) { return first[static_cast<std::size_t>(g * (4 + sb::rt::kHistogramBuckets) + i)]; };
    CHECK(field(0, 0) == 2);    // fast activations
    CHECK(field(0, 1) == 1998); // fast slips: its grid points up to 1999 (2000.24 ms when it last looked)
    CHECK(field(1, 0) == 51);   // perception activations
    CHECK(field(1, 1) == 10);   // perception slips: 61 grid points, 51 run
    const std::size_t starts_at = 2 * (4 + sb::rt::kHistogramBuckets);
    REQUIRE(first.size() == starts_at + 2 + 51);
    CHECK(first[starts_at] == 0);
    CHECK(first[starts_at + 1] == 1'320'120'000);
    for (std::size_t j = 0; j < 33; ++j) CHECK(first[starts_at + 2 + j] == 120'000 + 40'000'000 * j);
    for (std::size_t i = 0; i < 18; ++i) CHECK(first[starts_at + 2 + 33 + i] == 1'320'240'000 + 40'000'000 * i);
}

TEST_CASE("10,000 lockstep cycles of the link and the tracker touch the heap zero times") {
    // Perception: the 3D tracker (module 4) on two frames of a thread moving
    // back and forth; the fast group: a task standing in for the robot link.
    const sb::RectifiedStereo stereo = sb::test::zed_mini_like_stereo();
    const auto thread = [](double shift) {
        return [shift](double s) {
            return Eigen::Vector3d(-60.0 + 120.0 * s + shift, 40.0 - 70.0 * s + 15.0 * std::sin(4.0 * s), 260.0 + 30.0 * s);
        };
    };
    sb::ImageBuffer maps[2][2] = {{{1280, 720, sb::PixelFormat::gray8}, {1280, 720, sb::PixelFormat::gray8}},
                                  {{1280, 720, sb::PixelFormat::gray8}, {1280, 720, sb::PixelFormat::gray8}}};
    REQUIRE(sb::test::draw_thread_pair(stereo, thread(0.0), maps[0][0], maps[0][1]));
    REQUIRE(sb::test::draw_thread_pair(stereo, thread(1.5), maps[1][0], maps[1][1]));
    auto tracker = sb::track::ThreadTracker::create(stereo, {}, {}, {}, 1280, 720, std::nullopt);
    REQUIRE(tracker.has_value());
    auto model = std::make_unique<sb::recon::ThreadModel>();

    struct TrackerTask final : sb::rt::Task {
        sb::track::ThreadTracker* tracker;
        sb::ImageBuffer (*maps)[2];
        sb::recon::ThreadModel* model;
        std::uint64_t tracked = 0;
        sb::Status run(const CycleContext& c) noexcept override {
            auto& pair = maps[c.activation % 2];
            const auto r = tracker->step(pair[0].view(), pair[1].view(), *model);
            if (!r.has_model()) return sb::fail(sb::Errc::not_converged, "no thread model");
            tracked += r.state == sb::track::TrackState::tracked ? 1 : 0;
            return {};
        }
    } perception;
    perception.tracker = tracker->get();
    perception.maps = maps;
    perception.model = model.get();
    LockstepClock clock;
    CostTask link(&clock, 50'000);
    RecordingSink sink;
    const RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", 50, 0, -1}};
    const TaskSpec tasks[] = {{"link", 0, 300'000}, {"tracking", 1, 40'000'000}};
    ScheduleSpec spec = spec_1khz();
    spec.groups = groups;
    spec.tasks = tasks;
    auto loop = make_loop({&link, &perception}, &sink, spec);
    REQUIRE(loop->run_lockstep(clock, 50)); // the first frame initialises (start-up)
    sb::diag::AllocCounterScope scope;
    REQUIRE(loop->run_lockstep(clock, 10'000));
    CHECK(scope.thread_allocations() == 0);
    CHECK(loop->group_stats(0).activations == 10'050);
    CHECK(perception.tracked == 200);
    CHECK(sink.faults.empty());
}

TEST_CASE("real time: the fast group is not held up by a stalled perception task") {
    sb::hal::MonotonicClock clock;
    // Each task records the grid point it ran for and its wake-up latency,
    // so that every grid point can be accounted for: run once, or counted
    // as a slip, never both, never twice.
    struct Record {
        std::uint64_t activation;
        std::int64_t latency_ns;
    };
    struct RecordingTask : sb::rt::Task {
        std::vector<Record> runs;
        std::int64_t sleep_ms = 0;
        RecordingTask() { runs.reserve(10'000); }
        sb::Status run(const CycleContext& c) noexcept override {
            if (runs.size() < runs.capacity()) runs.push_back({c.activation, c.wake_latency_ns});
            if (sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
            return {};
        }
    } link, perception;
    // The fast group's task does nothing; perception sleeps 60 ms in a 30 ms
    // period, as a stalled stage would.
    perception.sleep_ms = 60;
    RecordingSink sink;
    const RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", 30, 0, -1}};
    const TaskSpec tasks[] = {{"link", 0, 500'000}, {"perception", 1, 25'000'000}};
    ScheduleSpec spec = spec_1khz();
    spec.groups = groups;
    spec.tasks = tasks;
    auto loop = make_loop({&link, &perception}, &sink, spec);
    const Timestamp before = clock.now();
    REQUIRE(loop->start(clock));
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
    loop->stop();
    const std::int64_t elapsed_ns = clock.now() - before;

    // Exact, whatever the machine's load: a run that woke L after its grid
    // point comes after exactly floor(L / period) skipped points, every
    // slip is such a skipped point, and nothing ever ran early.
    const auto accounted = [&](const RecordingTask& task, int g) {
        const sb::rt::GroupStats& st = loop->group_stats(g);
        const std::int64_t period = loop->period_ns(g);
        REQUIRE(task.runs.size() == st.activations);
        REQUIRE_FALSE(task.runs.empty());
        std::uint64_t skipped = 0;
        int wrong = 0;
        for (std::size_t i = 0; i < task.runs.size(); ++i) {
            const std::uint64_t expected_next = i == 0 ? 0 : task.runs[i - 1].activation + 1;
            const Record& r = task.runs[i];
            wrong += r.latency_ns < 0;
            wrong += r.activation < expected_next;
            wrong += r.activation - expected_next != static_cast<std::uint64_t>(r.latency_ns / period);
            skipped += r.activation - expected_next;
        }
        CHECK(wrong == 0);
        CHECK(skipped == st.slips);
        CHECK(st.wake_latency.count == st.activations);
        CHECK(st.wake_latency.min_ns >= 0);
    };
    accounted(link, 0);
    accounted(perception, 1);

    const auto& fast = loop->group_stats(0);
    const auto& slow = loop->group_stats(1);
    // Every grid point from the start to the last one run is accounted for,
    // and there are as many as the time the loop ran (1 ms each, the first
    // a tick after start()).
    const std::uint64_t points = fast.activations + fast.slips;
    CHECK(points == link.runs.back().activation + 1);
    CHECK(static_cast<std::int64_t>(points) * 1'000'000 <= elapsed_ns);
    CHECK(static_cast<std::int64_t>(points) >= 400 - 5);
    // Perception's stall (60 ms in its 30 ms period) never held the fast
    // group up: generous bounds for a loaded machine, but not half the
    // ticks lost: at least three quarters of them ran, and the median
    // wake-up came within the period.
    CHECK(fast.activations * 4 >= points * 3);
    std::uint64_t within_period = 0;
    for (const auto& r : link.runs) within_period += r.latency_ns < 1'000'000;
    CHECK(within_period * 2 >= fast.activations);
    // Every perception run (at least 60 ms) misses the next grid point.
    CHECK(slow.activations >= 3);
    CHECK(slow.activations <= 8);
    CHECK(slow.slips >= slow.activations - 1);
    CHECK(loop->task_stats(1).overruns == slow.activations);
    // The leaky overrun counter reaches its limit at the fifth overrun in a
    // row (+4 each, limit 20), and says so once.
    CHECK(sink.faults.size() == (slow.activations >= 5 ? 1u : 0u));
}
