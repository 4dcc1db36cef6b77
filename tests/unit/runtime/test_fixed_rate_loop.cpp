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
    LockstepClock clock;
    CostTask link(&clock, 100'000), perception(&clock, 80'000'000); // 80 ms work in a 33 ms period
    RecordingSink sink;
    auto loop = make_loop({&link, &perception}, &sink);
    REQUIRE(loop->run_lockstep(clock, 1000));
    const auto& fast = loop->group_stats(0);
    const auto& slow = loop->group_stats(1);
    // Each perception run (80 ms) overruns its 33 ms period: the activation
    // whose window has passed is skipped, the current one starts late within
    // its window; every grid point is run or skipped once, none twice.
    CHECK(slow.activations >= 10);
    CHECK(slow.slips >= slow.activations - 1);
    CHECK(slow.activations + slow.slips <= 1000 / 33 + 1);
    CHECK(loop->task_stats(1).overruns == slow.activations);
    const auto& runs = perception.starts();
    for (std::size_t i = 1; i < runs.size(); ++i) REQUIRE(runs[i] - runs[i - 1] >= 66'000'000);
    // One thread models one CPU: the fast group waits for perception, and
    // its missed ticks are skipped too, not run in a burst afterwards.
    CHECK(fast.slips > 0);
    const auto grid_points = static_cast<std::uint64_t>(clock.now().ns / 1'000'000) + 1; // time ran past the 1000 ticks
    CHECK(fast.activations + fast.slips <= grid_points);
    CHECK(fast.activations + fast.slips >= grid_points - 81);
    const auto& starts = link.starts();
    for (std::size_t i = 1; i < starts.size(); ++i) REQUIRE(starts[i] - starts[i - 1] >= 900'000);
    CHECK(fast.wake_latency.max_ns < 1'000'000); // a late start stays within its own period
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
        return out;
    };
    CHECK(run() == run());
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
    // The fast group's task does nothing; perception sleeps 60 ms in a 30 ms
    // period, as a stalled stage would.
    struct Idle final : sb::rt::Task {
        sb::Status run(const CycleContext&) noexcept override { return {}; }
    } link;
    struct Stall final : sb::rt::Task {
        sb::Status run(const CycleContext&) noexcept override {
            std::this_thread::sleep_for(std::chrono::milliseconds(60));
            return {};
        }
    } perception;
    RecordingSink sink;
    const RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", 30, 0, -1}};
    const TaskSpec tasks[] = {{"link", 0, 500'000}, {"perception", 1, 25'000'000}};
    ScheduleSpec spec = spec_1khz();
    spec.groups = groups;
    spec.tasks = tasks;
    auto loop = make_loop({&link, &perception}, &sink, spec);
    REQUIRE(loop->start(clock));
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
    loop->stop();
    const auto& fast = loop->group_stats(0);
    const auto& slow = loop->group_stats(1);
    // Generous bounds: about 400 fast activations and 6 perception ones.
    CHECK(fast.activations + fast.slips >= 300);
    CHECK(fast.activations >= 200);
    CHECK(slow.activations >= 3);
    CHECK(slow.activations <= 8);
    CHECK(slow.slips >= slow.activations - 1);
    CHECK(loop->task_stats(1).overruns >= 3);
}
