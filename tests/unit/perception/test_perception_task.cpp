// The perception rate group inside the fixed-rate loop (issue 7): the real
// U-Net (models/thread-unet.onnx) and the tracker (module 4) on simulated
// frames (the tracking-noloop scenario, rendered once at start-up and shown
// by a FakeStereoCamera), beside the fast group (link, command, supervise on
// a FakeRobotLink), in lockstep.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "suturebox/detection/network_detector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/geometry/segment_distance.hpp"
#include "suturebox/hal/fakes.hpp"
#include "suturebox/perception/perception_task.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/sim/scenarios.hpp"
#include "suturebox/sim/rectified_stereo_rig.hpp"

using sb::hal::FrameStatus;
using sb::hal::LockstepClock;
using sb::hal::Timestamp;
using sb::perception::PerceptionTask;
using sb::perception::PerceptionTaskConfig;
using sb::rt::Fault;

namespace {

constexpr int kW = 1280, kH = 720;
constexpr int kFrames = 8;                       ///< scenario frames, shown back and forth
constexpr std::int64_t kTick = 1'000'000;        ///< 1 kHz fast group
constexpr int kPerceptionDivider = 100;          ///< 10 Hz perception, the camera's rate
constexpr std::int64_t kCameraPeriod = kPerceptionDivider * kTick;

/// Rendered once for the whole test program: the scenario's frames, the
/// rectified pair, the camera's pose, the detector (loading the ONNX model
/// and its warm-up run at start-up, as on the rig).
struct Shared {
    std::vector<sb::ImageBuffer> left, right;
    sb::ImageBuffer flipped_left, flipped_right; ///< frame 0 upside down: the thread where no model predicts it
    std::vector<std::vector<Eigen::Vector3d>> truth; ///< centre line, left camera frame, mm
    std::optional<sb::RectifiedStereo> stereo;
    Eigen::Matrix4d T_world_camera = Eigen::Matrix4d::Identity();
    std::unique_ptr<sb::detect::NetworkDetector> detector;
};

Shared& shared() {
    static std::unique_ptr<Shared> s;
    if (s) return *s;
    s = std::make_unique<Shared>();
    // The allocation pool, reserved before the detector exists, as main() does.
    if (sb::diag::pool_supported() && !sb::diag::pool_available())
        REQUIRE(sb::diag::reserve_pool(std::size_t{32} << 20) == sb::diag::PoolReserveResult::ok);
    auto gen = sb::sim::ScenarioGenerator::create(sb::sim::ScenarioKind::tracking_noloop,
                                                  sb::sim::ScenarioOptions{400001, kFrames, 10.0});
    REQUIRE(gen);
    for (int i = 0; i < kFrames; ++i) {
        s->left.emplace_back(kW, kH, sb::PixelFormat::rgb8);
        s->right.emplace_back(kW, kH, sb::PixelFormat::rgb8);
        sb::sim::ScenarioFrame meta;
        const sb::sim::RenderTargets targets{s->left.back().view(), s->right.back().view(), {}, {}, {}, {}};
        const auto r = (*gen)->next(targets, meta);
        INFO((r ? "" : r.error().reason));
        REQUIRE(r);
        s->truth.push_back(meta.centre_line_camera);
    }
    // Both images flipped about the same row keep the rows aligned: still a
    // rectified pair of a thread, a valid 3D tracing, far from frame 0's.
    for (int c = 0; c < 2; ++c) {
        sb::ImageBuffer& src = c == 0 ? s->left[0] : s->right[0];
        sb::ImageBuffer dst(kW, kH, sb::PixelFormat::rgb8);
        for (int y = 0; y < kH; ++y)
            std::copy(src.view().row(kH - 1 - y), src.view().row(kH - 1 - y) + 3 * kW, dst.view().row(y));
        (c == 0 ? s->flipped_left : s->flipped_right) = std::move(dst);
    }
    const sb::sim::StereoCameraRig& cam = (*gen)->camera();
    REQUIRE(cam.width == kW);
    REQUIRE(cam.height == kH);
    auto stereo = sb::sim::rectified_stereo(cam);
    REQUIRE(stereo);
    s->stereo = *stereo;
    s->T_world_camera = cam.T_world_left.matrix();
    sb::detect::NetworkDetectorConfig dc;
    dc.model_path = std::string(SB_MODEL_DIR) + "/thread-unet.yml";
    dc.width = kW;
    dc.height = kH;
    dc.threads = 2; // OpenCV's worker threads as the product's detector.yml has them: their allocations count too
    dc.tracking_tiles = 32;
    auto det = sb::detect::NetworkDetector::create(dc);
    INFO((det ? "" : det.error().message()));
    REQUIRE(det);
    s->detector = std::move(*det);
    return *s;
}

/// The world in front of the camera: shows the scenario's frames back and
/// forth (0, 1, ..., 7, 6, ..., 1, 0, ...), one per perception activation,
/// and injects the camera faults a test asks for. Runs first in the
/// perception group.
struct SceneTask final : sb::rt::Task {
    sb::hal::FakeStereoCamera* camera = nullptr;
    std::array<sb::ImageView, kFrames> left{}, right{};
    int shown = 0;                      ///< the frame index on show in the last activation
    // Fault injection, by perception activation:
    std::uint64_t drop_at = std::numeric_limits<std::uint64_t>::max();
    std::uint32_t drop_count = 0;
    std::uint64_t corrupt_at = std::numeric_limits<std::uint64_t>::max();
    std::uint64_t wrong_size_at = std::numeric_limits<std::uint64_t>::max();
    std::uint64_t late_at = std::numeric_limits<std::uint64_t>::max();
    std::uint64_t late_from = std::numeric_limits<std::uint64_t>::max();    ///< every grab late from here on
    std::uint64_t corrupt_from = std::numeric_limits<std::uint64_t>::max(); ///< every frame corrupt from here on
    std::uint64_t dead_from = std::numeric_limits<std::uint64_t>::max();
    std::uint64_t flipped_at = std::numeric_limits<std::uint64_t>::max(); ///< show the flipped pair once
    sb::ImageView flipped_left{}, flipped_right{};

    sb::Status run(const sb::rt::CycleContext& c) noexcept override {
        const auto k = c.activation;
        const auto cycle = static_cast<std::uint64_t>(2 * kFrames - 2);
        const auto i = static_cast<int>(k % cycle);
        shown = i < kFrames ? i : static_cast<int>(cycle) - i;
        camera->left_image = k == flipped_at ? flipped_left : left[static_cast<std::size_t>(shown)];
        camera->right_image = k == flipped_at ? flipped_right : right[static_cast<std::size_t>(shown)];
        if (k == drop_at) camera->drop_next = drop_count;
        if (k == corrupt_at || k >= corrupt_from) camera->corrupt_next = true;
        if (k == wrong_size_at) camera->wrong_size_next = true;
        if (k == late_at || k >= late_from) camera->late_next = true;
        camera->dead = k >= dead_from;
        return {};
    }
};

const sb::rt::RateGroupSpec kGroups[] = {{"fast", 1, 0, -1}, {"perception", kPerceptionDivider, 0, -1}};
const sb::rt::TaskSpec kTasks[] = {{"link", 0, 200'000},       {"command", 0, 200'000}, {"supervise", 0, 200'000},
                                   {"scene", 1, 1'000'000},    {"perception", 1, 90'000'000}};

sb::rt::SafetyLimits limits() {
    sb::rt::SafetyLimits l;
    l.checkpoints = sb::rt::kFastCheckpoints;
    l.workspace = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-500.0), Eigen::Vector3d::Constant(500.0));
    return l; // perception timeout 500 ms, 5 bad frames in a row tolerated
}

/// One control box: the fast group on a FakeRobotLink and a FakeWatchdog,
/// the perception group on a FakeStereoCamera showing the scenario.
struct Box {
    LockstepClock clock;
    sb::hal::FakeStereoCamera camera{clock, sb::hal::CameraInfo{kW, kH, sb::PixelFormat::rgb8, kCameraPeriod}};
    sb::hal::FakeRobotLink link;
    sb::hal::FakeWatchdog watchdog;
    sb::rt::SafetySupervisor supervisor{limits()};
    sb::rt::FastGroupContext fast{};
    std::unique_ptr<sb::rt::LinkTask> link_task;
    std::unique_ptr<sb::rt::CommandTask> command_task;
    std::unique_ptr<sb::rt::SuperviseTask> supervise_task;
    SceneTask scene;
    std::unique_ptr<sb::track::ThreadTracker> tracker;
    std::unique_ptr<PerceptionTask> perception;
    std::unique_ptr<sb::rt::FixedRateLoop> loop;

    Timestamp now() const { return clock.now(); }
};

std::unique_ptr<Box> make_box(const PerceptionTaskConfig& config) {
    Shared& s = shared();
    auto b = std::make_unique<Box>();
    b->fast = {&b->clock, &b->link, &b->supervisor, &b->watchdog, nullptr};
    b->link_task = std::make_unique<sb::rt::LinkTask>(b->fast);
    b->command_task = std::make_unique<sb::rt::CommandTask>(b->fast);
    b->supervise_task = std::make_unique<sb::rt::SuperviseTask>(b->fast);
    REQUIRE(b->watchdog.arm(100'000'000));
    for (int i = 0; i < kFrames; ++i) {
        b->scene.left[static_cast<std::size_t>(i)] = s.left[static_cast<std::size_t>(i)].view();
        b->scene.right[static_cast<std::size_t>(i)] = s.right[static_cast<std::size_t>(i)].view();
    }
    b->scene.flipped_left = s.flipped_left.view();
    b->scene.flipped_right = s.flipped_right.view();
    b->scene.camera = &b->camera;
    auto tracker = sb::track::ThreadTracker::create(*s.stereo, {}, {}, {}, kW, kH, s.T_world_camera);
    REQUIRE(tracker);
    b->tracker = std::move(*tracker);
    auto task = PerceptionTask::create(b->clock, b->camera, *s.detector, *b->tracker, b->supervisor, config);
    INFO((task ? "" : task.error().reason));
    REQUIRE(task);
    b->perception = std::move(*task);
    // The camera's first frame is due one period after start(); the loop
    // starts there, so every perception activation finds a frame due.
    REQUIRE(b->camera.start());
    b->clock.advance(kCameraPeriod);
    sb::rt::ScheduleSpec spec;
    spec.tick_ns = kTick;
    spec.groups = kGroups;
    spec.tasks = kTasks;
    sb::rt::Task* tasks[] = {b->link_task.get(), b->command_task.get(), b->supervise_task.get(), &b->scene,
                             b->perception.get()};
    sb::rt::ScheduleProblem problem;
    auto loop = sb::rt::FixedRateLoop::create(spec, tasks, &b->supervisor, problem);
    INFO(problem.reason << " " << problem.name);
    REQUIRE(loop);
    b->loop = std::move(*loop);
    return b;
}

/// A full pass spread over two activations (one image each).
PerceptionTaskConfig spread_config() {
    PerceptionTaskConfig c;
    c.grab_timeout_ns = 2'000'000;
    c.full_batches_per_activation = shared().detector->full_batches();
    return c;
}

/// Mean and max distance (mm) of the model's points to the true centre line,
/// and the fraction of the true centre line within 3 mm of the model.
struct ModelError {
    double mean = 0.0, max = 0.0, coverage = 0.0;
};
ModelError model_error(const sb::recon::ThreadModel& model, const std::vector<Eigen::Vector3d>& truth) {
    constexpr int kSamples = 200;
    std::vector<Eigen::Vector3d> pts;
    const double u0 = model.curve.u_min(), u1 = model.curve.u_max();
    for (int i = 0; i < kSamples; ++i) pts.push_back(model.curve.point(u0 + (u1 - u0) * i / (kSamples - 1)));
    ModelError e;
    for (const Eigen::Vector3d& p : pts) {
        double d = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j + 1 < truth.size(); ++j) d = std::min(d, sb::geo::segment_distance(p, truth[j], truth[j + 1]));
        e.mean += d / kSamples;
        e.max = std::max(e.max, d);
    }
    int near = 0;
    for (const Eigen::Vector3d& q : truth) {
        double d = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j + 1 < pts.size(); ++j) d = std::min(d, sb::geo::segment_distance(q, pts[j], pts[j + 1]));
        near += d <= 3.0 ? 1 : 0;
    }
    e.coverage = static_cast<double>(near) / static_cast<double>(truth.size());
    return e;
}

} // namespace

TEST_CASE("runtime perception: 10,000 lockstep ticks of the fast group and the U-Net + tracker touch the heap zero times") {
    auto b = make_box(spread_config());
    PerceptionTask& p = *b->perception;
    // Start-up: the first frame's full pass (two activations, one image
    // each), then a few tracked frames, so that every code path and the
    // allocation pool are warm.
    REQUIRE(b->loop->run_lockstep(b->clock, 6 * kPerceptionDivider));
    REQUIRE(p.counters().init == 1);
    REQUIRE(p.counters().tracked >= 3);
    const auto before = p.counters();

    // What one bare forward of OpenCV dnn allocates from the heap (0 with
    // the pool), measured as tests/unit/detection does.
    sb::detect::NetworkDetector& det = *shared().detector;
    REQUIRE(det.forward_allocation_probe());
    // Process-wide: with OpenCV's two worker threads a forward's allocations
    // are split between the calling thread and the workers.
    std::uint64_t per_forward = 0;
    {
        sb::diag::AllocCounterScope probe;
        const bool probed = det.forward_allocation_probe().has_value();
        per_forward = probe.process_allocations();
        REQUIRE(probed);
    }
    const std::uint64_t forwards_before = det.forwards();
    std::uint64_t thread_allocs = 0, process_allocs = 0, overflows = 0, pooled = 0;
    bool ran = false;
    {
        // No Catch assertion inside the scope (its reporting allocates).
        sb::diag::AllocCounterScope scope;
        ran = b->loop->run_lockstep(b->clock, 10'000).has_value();
        thread_allocs = scope.thread_allocations();
        process_allocs = scope.process_allocations();
        overflows = scope.pool_overflows();
        pooled = scope.pool_allocations();
    }
    REQUIRE(ran);
    const std::uint64_t forwards = det.forwards() - forwards_before;
    const auto& k = p.counters();
    const std::uint64_t frames = k.activations - before.activations;
    INFO("perception: " << frames << " activations, tracked " << k.tracked - before.tracked << ", reinit "
                        << k.reinit - before.reinit << ", lost " << k.lost - before.lost << ", detector forwards "
                        << forwards);
    if (sb::diag::pool_supported()) {
        CHECK(thread_allocs == 0);
        CHECK(process_allocs == 0);
        CHECK(overflows == 0);
        CHECK(pooled > 0); // OpenCV dnn's forwards ran inside the scope, served by the pool
    } else {
        // Sanitizer builds have no allocation pool: OpenCV dnn's forward
        // allocates from the heap there, so the zero check is skipped. What
        // is still checked: every heap allocation is one of the forwards'
        // own (a fixed count per forward), nothing else in the cycle allocates.
        WARN("no allocation pool in this build (sanitizer): the zero-allocation check is skipped; "
             << process_allocs << " heap allocations = " << forwards << " forwards x " << per_forward
             << " (OpenCV dnn's own, on its calling and worker threads)");
        CHECK(per_forward > 0);
        CHECK(process_allocs == forwards * per_forward);
        CHECK(thread_allocs <= process_allocs);
    }
    CHECK(forwards == 100 * 2 * static_cast<std::uint64_t>(det.tracking_batches()));
    // The loop: every fast tick ran and kicked the watchdog, nothing slipped.
    CHECK(b->loop->group_stats(0).activations == 10'600);
    CHECK(b->loop->group_stats(0).slips == 0);
    CHECK(b->loop->group_stats(1).activations == 106);
    CHECK(b->fast.kicks == 10'600);
    CHECK_FALSE(b->supervisor.stopped());
    CHECK(b->supervisor.latched().fault == Fault::none);
    // Perception: a good frame every activation, a model from every one of them.
    CHECK(frames == 100);
    CHECK(k.frames_ok == k.activations);
    CHECK(k.frames_timeout + k.frames_dropped + k.frames_corrupt + k.frames_device_fault == 0);
    CHECK(k.models_delivered - before.models_delivered == 100);
    CHECK(k.tracked - before.tracked >= 95);
    CHECK(k.lost == 0);
    CHECK(k.along_passes - before.along_passes >= 95);
    // The last activation (105) ran at tick 10,500 of a loop that started one camera period in.
    CHECK(k.last_delivery == Timestamp{kCameraPeriod + 10'500 * kTick});
    // The model follows the thread: the last frame's model against the truth.
    REQUIRE(p.has_model());
    const ModelError e = model_error(p.model(), shared().truth[static_cast<std::size_t>(b->scene.shown)]);
    INFO("model vs truth, frame " << b->scene.shown << ": mean " << e.mean << " mm, max " << e.max << " mm, coverage "
                                  << e.coverage);
    CHECK(e.mean < 1.5);
    CHECK(e.max < 8.0);
    CHECK(e.coverage > 0.9);
    const auto& stats = b->loop->task_stats(4);
    CHECK(stats.runs == 106);
    CHECK(stats.errors == 0);

    // Re-initialisations inside the counted scope: the thread jumps where no
    // model predicts it (the flipped pair), the tiles lose it, the full pass
    // and a fresh 3D tracing run, and the model comes back on the normal
    // frames after it (another loss and re-initialisation). Nothing of that
    // may touch the heap either.
    const auto before_reinit = k;
    b->scene.flipped_at = k.activations + 3;
    std::uint64_t reinit_thread = 1, reinit_process = 1, reinit_overflows = 1;
    bool reinit_ran = false;
    {
        sb::diag::AllocCounterScope scope;
        reinit_ran = b->loop->run_lockstep(b->clock, 30 * kPerceptionDivider).has_value();
        reinit_thread = scope.thread_allocations();
        reinit_process = scope.process_allocations();
        reinit_overflows = scope.pool_overflows();
    }
    REQUIRE(reinit_ran);
    INFO("reinit " << k.reinit - before_reinit.reinit << ", full passes " << k.full_passes - before_reinit.full_passes);
    CHECK(k.reinit - before_reinit.reinit >= 1);
    CHECK(k.full_passes - before_reinit.full_passes >= 1);
    if (sb::diag::pool_supported()) {
        CHECK(reinit_thread == 0);
        CHECK(reinit_process == 0);
        CHECK(reinit_overflows == 0);
    }
    CHECK_FALSE(b->supervisor.stopped());
}

TEST_CASE("runtime perception: dropped, corrupt, wrong-sized and late frames are counted and tracking goes on") {
    auto b = make_box(spread_config());
    PerceptionTask& p = *b->perception;
    b->scene.drop_at = 6;
    b->scene.drop_count = 3;
    b->scene.corrupt_at = 8;
    b->scene.wrong_size_at = 10;
    b->scene.late_at = 12;
    REQUIRE(b->loop->run_lockstep(b->clock, 20 * kPerceptionDivider));
    const auto& k = p.counters();
    CHECK(k.frames_dropped == 1);
    CHECK(k.frames_lost == 3);
    CHECK(k.frames_corrupt == 2);
    CHECK(k.frames_timeout == 1);
    CHECK(k.frames_device_fault == 0);
    CHECK(k.frames_ok == k.activations - 4);
    // One bad grab at a time is within what the supervisor tolerates.
    CHECK_FALSE(b->supervisor.stopped());
    // A model came from every good frame after the start-up pass (2 activations).
    CHECK(k.models_delivered == k.frames_ok - 1);
    CHECK(k.tracked >= 12);
    CHECK(b->loop->task_stats(4).errors == 0);

    SECTION("failed grabs in a row: at 10 Hz the perception timeout latches before the sixth failure") {
        const std::uint64_t from = k.activations;
        const Timestamp last = k.last_delivery;
        b->scene.corrupt_from = from;
        REQUIRE(b->loop->run_lockstep(b->clock, 10 * kPerceptionDivider));
        // The fifth corrupt frame comes 500 ms after the last model; the
        // first fast tick after that latches the timeout (the sixth failure
        // would have latched the camera fault 100 ms later).
        CHECK(b->supervisor.latched().fault == Fault::perception_timeout);
        CHECK(b->supervisor.latched().at == last + (500'000'000 + kTick));
        CHECK(k.frames_corrupt == 2 + 10);
        CHECK(k.models_delivered == k.frames_ok - 1);
        CHECK(b->fast.held > 0);
        // The late grab held the one lockstep CPU 2 ms: those fast ticks were skipped, not burst.
        CHECK(b->loop->group_stats(0).activations + b->loop->group_stats(0).slips == 30 * kPerceptionDivider);
    }
}

TEST_CASE("runtime perception: without the perception requirement, six failed grabs in a row latch the camera fault") {
    PerceptionTaskConfig c = spread_config();
    c.require_after_first_model = false;
    auto b = make_box(c);
    const auto& k = b->perception->counters();
    REQUIRE(b->loop->run_lockstep(b->clock, 5 * kPerceptionDivider));
    REQUIRE(k.models_delivered == 4);
    const std::uint64_t from = k.activations;
    b->scene.corrupt_from = from;
    REQUIRE(b->loop->run_lockstep(b->clock, 10 * kPerceptionDivider));
    CHECK(b->supervisor.latched().fault == Fault::camera_fault);
    // The sixth failed grab is activation from + 5, at (from + 6) camera periods.
    CHECK(b->supervisor.latched().at == Timestamp{kCameraPeriod * static_cast<std::int64_t>(from + 6)});
    CHECK(k.frames_corrupt == 10);
    CHECK(k.models_delivered == 4);
    CHECK(b->fast.held > 0);
    CHECK(b->loop->task_stats(4).errors == 0);
}

TEST_CASE("runtime perception: a camera that stops delivering trips the perception timeout within its deadline") {
    auto b = make_box(spread_config());
    PerceptionTask& p = *b->perception;
    REQUIRE(b->loop->run_lockstep(b->clock, 10 * kPerceptionDivider));
    REQUIRE(p.counters().models_delivered >= 8);
    REQUIRE_FALSE(b->supervisor.stopped());
    // Every grab from now on times out (the camera has stopped streaming).
    b->scene.late_from = p.counters().activations;
    const Timestamp last = p.counters().last_delivery;
    const std::uint64_t delivered = p.counters().models_delivered;
    for (int i = 0; i < 2000 && !b->supervisor.stopped(); ++i) REQUIRE(b->loop->run_lockstep(b->clock, 1));
    const auto latched = b->supervisor.latched();
    CHECK(latched.fault == Fault::perception_timeout);
    CHECK(p.counters().models_delivered == delivered);
    CHECK(p.counters().frames_timeout >= 4);
    // docs/safety.md: 500 ms + one perception period.
    CHECK(latched.at - last > 500'000'000);
    CHECK(latched.at - last <= 500'000'000 + kCameraPeriod);
    // In lockstep: the fifth late grab (500 ms after the last model) waits
    // its 2 ms on the one CPU, and the next fast tick latches: 502 ms.
    INFO("tripped " << (latched.at - last) / 1e6 << " ms after the last model");
    CHECK(latched.at - last == 502'000'000);
}

TEST_CASE("runtime perception: a camera that goes dead latches the camera fault at the failing grab") {
    auto b = make_box(spread_config());
    PerceptionTask& p = *b->perception;
    REQUIRE(b->loop->run_lockstep(b->clock, 5 * kPerceptionDivider));
    REQUIRE_FALSE(b->supervisor.stopped());
    const std::uint64_t dead_at = p.counters().activations;
    b->scene.dead_from = dead_at;
    REQUIRE(b->loop->run_lockstep(b->clock, 3 * kPerceptionDivider));
    CHECK(b->supervisor.latched().fault == Fault::camera_fault);
    // The loop started one camera period in; activation k runs at (k + 1) periods.
    CHECK(b->supervisor.latched().at == Timestamp{kCameraPeriod * static_cast<std::int64_t>(dead_at + 1)});
    CHECK(p.counters().frames_device_fault == 3);
    CHECK(b->loop->task_stats(4).errors == 0);
}

TEST_CASE("runtime perception: the whole full pass in one activation initialises on the first frame") {
    PerceptionTaskConfig c;
    c.full_batches_per_activation = 0;
    auto b = make_box(c);
    REQUIRE(b->loop->run_lockstep(b->clock, 1));
    const auto& k = b->perception->counters();
    CHECK(k.full_passes == 1);
    CHECK(k.init == 1);
    CHECK(k.models_delivered == 1);
    CHECK(b->perception->has_model());
    CHECK(model_error(b->perception->model(), shared().truth[0]).mean < 1.5);
}

TEST_CASE("runtime perception: a model lost on the tiles is replaced by a fresh tracing whose report says why") {
    PerceptionTaskConfig c;
    c.full_batches_per_activation = 0;
    auto b = make_box(c);
    const auto& k = b->perception->counters();
    REQUIRE(b->loop->run_lockstep(b->clock, 6 * kPerceptionDivider));
    REQUIRE(k.tracked >= 4);
    REQUIRE(k.reinit == 0);
    // The thread jumps to where no model predicts it: the tiles along the
    // model find no mask, the whole frame does.
    b->scene.flipped_at = k.activations;
    REQUIRE(b->loop->run_lockstep(b->clock, kPerceptionDivider));
    CHECK(k.reinit == 1);
    const sb::track::TrackingReport& r = b->perception->last_report();
    CHECK(r.state == sb::track::TrackState::reinit);
    // The reason is the tiles' loss, not an empty string the log cannot use.
    const std::string reason = r.reason_text();
    INFO(reason);
    CHECK_THAT(reason, Catch::Matchers::Contains("mask"));
}

TEST_CASE("runtime perception: bad start-up settings are refused with a reason") {
    Shared& s = shared();
    LockstepClock clock;
    sb::rt::SafetySupervisor supervisor{limits()};
    auto tracker = sb::track::ThreadTracker::create(*s.stereo, {}, {}, {}, kW, kH, s.T_world_camera);
    REQUIRE(tracker);
    const auto error = [&](sb::hal::CameraInfo info, PerceptionTaskConfig c) {
        sb::hal::FakeStereoCamera camera(clock, info);
        auto t = PerceptionTask::create(clock, camera, *s.detector, **tracker, supervisor, c);
        REQUIRE_FALSE(t);
        return std::string(t.error().reason);
    };
    using Catch::Matchers::Contains;
    CHECK_THAT(error({640, 360, sb::PixelFormat::rgb8, kCameraPeriod}, {}), Contains("size differs"));
    CHECK_THAT(error({kW, kH, sb::PixelFormat::gray8, kCameraPeriod}, {}), Contains("rgb8"));
    PerceptionTaskConfig bad;
    bad.full_batches_per_activation = -1;
    CHECK_THAT(error({kW, kH, sb::PixelFormat::rgb8, kCameraPeriod}, bad), Contains("full_batches_per_activation"));
    bad = {};
    bad.grab_timeout_ns = -5;
    CHECK_THAT(error({kW, kH, sb::PixelFormat::rgb8, kCameraPeriod}, bad), Contains("grab_timeout_ns"));
}
