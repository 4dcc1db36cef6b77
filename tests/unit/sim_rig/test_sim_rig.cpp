// The simulated rig assembled: the needle in the jaws, the thread's needle
// end following the arm, and the camera HAL backend.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include <catch2/catch.hpp>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/sim/scenario_layout.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/sim/sim_rig.hpp"
#include "suturebox/sim/wall_time_rig.hpp"

using namespace sb::sim;

namespace {

/// A 320x240 window of the rig's camera (same focal length, same pose), so
/// the tests render quickly.
StereoCameraRig small_camera() {
    StereoCameraRig c = default_camera_rig();
    c.width = 320;
    c.height = 240;
    c.cx = 160.0;
    c.cy = 120.0;
    return c;
}

SimRigConfig small_rig_config() {
    SimRigConfig cfg;
    cfg.camera = small_camera();
    cfg.thread.length_mm = 120.0;
    const Eigen::Quaterniond q = jaws_down_orientation(0.3);
    const Eigen::Vector3d wound = cfg.scene.phantom.wound_world() + Eigen::Vector3d(0.0, 0.0, 0.19);
    const Eigen::Vector3d swage = wound + Eigen::Vector3d(5.0, 10.0, 40.0);
    cfg.psm.home_position = tip_for_swage(swage, q, cfg.grip).translation();
    cfg.psm.home_orientation = q;
    cfg.psm.home_jaw_rad = cfg.jaw_closed_rad;
    cfg.psm.homing_ns = 0;
    cfg.psm.power_up_ns = 100'000'000;
    return cfg;
}

/// Needle side from the swage to the wound, tail on the pad.
std::vector<Eigen::Vector3d> layout_for(const SimRigConfig& cfg, const SimRig& rig) {
    const Phantom& pad = cfg.scene.phantom;
    const Eigen::Vector3d wound = pad.wound_world() + Eigen::Vector3d(0.0, 0.0, 0.5 * cfg.thread.diameter_mm);
    const Eigen::Vector3d swage = needle_swage_point(rig.needle());
    auto pts = layout_needle_side(pad, swage, wound, (swage - wound).norm() + 10.0, Eigen::Vector3d(1.0, 0.0, -0.5),
                                  0.5, 1.0);
    const double needle_side = polyline_length(pts);
    Rng rng(3);
    TailShape tail;
    tail.length = cfg.thread.length_mm - needle_side + 5.0;
    tail.heading = -1.2;
    const auto t = layout_tail(pad, wound, tail, 1.0, rng);
    pts.insert(pts.end(), t.begin() + 1, t.end());
    return pts;
}

std::unique_ptr<SimRig> make_rig(const SimRigConfig& cfg) {
    auto rig = SimRig::create(cfg);
    REQUIRE(rig);
    const auto pts = layout_for(cfg, **rig);
    const auto reset = (*rig)->reset_thread(pts);
    INFO((reset ? "" : reset.error().reason));
    REQUIRE(reset);
    return std::move(*rig);
}

std::uint64_t hash_image(const sb::ImageBuffer& b) {
    return fnv1a(kFnvOffset, b.data(), b.size_bytes());
}

} // namespace

TEST_CASE("sim rig needle sits in the jaws and tip_for_swage inverts it") {
    NeedleGrip grip;
    const Eigen::Quaterniond q = jaws_down_orientation(0.4);
    const Eigen::Vector3d swage(3.0, -4.0, 50.0);
    const Eigen::Isometry3d tip = tip_for_swage(swage, q, grip);
    const NeedlePose n = needle_in_jaws(tip, grip);
    CHECK((needle_swage_point(n) - swage).norm() < 1e-9);
    // The arc's middle is the held point, grip_depth along the jaws.
    const Eigen::Vector3d held = tip * Eigen::Vector3d(0.0, 0.0, grip.grip_depth_mm);
    const double mid = 0.5 * grip.arc_rad;
    const Eigen::Vector3d arc_mid = n.T_world_needle * Eigen::Vector3d(grip.radius_mm * std::cos(mid),
                                                                         grip.radius_mm * std::sin(mid), 0.0);
    CHECK((arc_mid - held).norm() < 1e-9);
    // Jaws point down: the needle hangs below the pivot.
    CHECK(n.T_world_needle.translation().z() < tip.translation().z());
    CHECK(std::abs(n.T_world_needle.linear().determinant() - 1.0) < 1e-12);
}

TEST_CASE("sim rig refuses a thread that does not start in the jaws and bad configurations") {
    SimRigConfig cfg = small_rig_config();
    auto rig = SimRig::create(cfg);
    REQUIRE(rig);
    CHECK((*rig)->advance_to(sb::hal::Timestamp{1'000'000}).error().code == sb::Errc::not_ready);
    auto pts = layout_for(cfg, **rig);
    for (auto& p : pts) p.x() += 5.0;
    CHECK_FALSE((*rig)->reset_thread(pts));
    cfg.chunk_s = 0.0;
    CHECK_FALSE(SimRig::create(cfg));
    cfg = small_rig_config();
    cfg.thread.length_mm = 50.0; // below the 10 cm a suture has
    CHECK_FALSE(SimRig::create(cfg));
}

TEST_CASE("sim rig thread needle end follows the arm through the robot link") {
    SimRigConfig cfg = small_rig_config();
    cfg.with_renderer = false;
    auto rig = make_rig(cfg);
    SimPsm& arm = rig->arm();
    REQUIRE(arm.open());
    arm.poll(rig->now());
    REQUIRE(arm.enable());
    std::int64_t t = 0;
    const auto run = [&](std::int64_t until, const sb::hal::Pose* goal) {
        while (t < until) {
            t += 10'000'000;
            REQUIRE(rig->advance_to(sb::hal::Timestamp{t}));
            const auto st = arm.poll(sb::hal::Timestamp{t});
            REQUIRE(arm.heartbeat(sb::hal::Timestamp{t}));
            if (goal && st.operating_state == sb::hal::OperatingState::enabled && !st.is_busy)
                REQUIRE(arm.servo_cp(*goal));
        }
    };
    run(300'000'000, nullptr);
    REQUIRE(arm.controller_state() == sb::hal::OperatingState::enabled);
    sb::hal::Pose goal = arm.true_pose();
    goal.position += Eigen::Vector3d(-20.0, 0.0, 10.0);
    run(1'500'000'000, &goal);
    CHECK((arm.true_pose().position - goal.position).norm() < 0.1);
    CHECK((rig->thread().nodes()[0] - needle_swage_point(rig->needle())).norm() < 0.5);
    CHECK(rig->thread().wound_engaged());
    CHECK(rig->thread().polyline_length() == Approx(cfg.thread.length_mm).epsilon(0.01));
}

TEST_CASE("sim camera delivers frames on its period and reports timeouts drops and bad buffers") {
    SimRigConfig cfg = small_rig_config();
    auto rig = make_rig(cfg);
    SimStereoCamera cam(*rig);
    const sb::hal::CameraInfo info = cam.info();
    CHECK(info.width == 320);
    CHECK(info.nominal_period_ns == 33'333'333);
    sb::ImageBuffer l(320, 240, sb::PixelFormat::rgb8), r(320, 240, sb::PixelFormat::rgb8);
    sb::ImageBuffer small(160, 240, sb::PixelFormat::rgb8);
    const sb::hal::Timestamp far{10'000'000'000};
    CHECK(cam.grab(l.view(), r.view(), far).status == sb::hal::FrameStatus::device_fault); // not started
    REQUIRE(cam.start());
    CHECK(cam.grab(small.view(), r.view(), far).status == sb::hal::FrameStatus::corrupt);

    auto m0 = cam.grab(l.view(), r.view(), far);
    REQUIRE(m0.status == sb::hal::FrameStatus::ok);
    CHECK(m0.frame_number == 0);
    // The next frame is due one period later: a deadline before it times out
    // without moving the world.
    const sb::hal::Timestamp before = rig->now();
    CHECK(cam.grab(l.view(), r.view(), m0.capture_time + 1'000'000).status == sb::hal::FrameStatus::timeout);
    CHECK(rig->now() == before);
    auto m1 = cam.grab(l.view(), r.view(), far);
    REQUIRE(m1.status == sb::hal::FrameStatus::ok);
    CHECK(m1.capture_time - m0.capture_time == info.nominal_period_ns);
    CHECK(rig->now() == m1.capture_time);

    cam.inject_drop_next(2);
    auto dropped = cam.grab(l.view(), r.view(), far);
    CHECK(dropped.status == sb::hal::FrameStatus::dropped);
    CHECK(dropped.frames_dropped == 2);
    auto m2 = cam.grab(l.view(), r.view(), far);
    REQUIRE(m2.status == sb::hal::FrameStatus::ok);
    CHECK(m2.frame_number == 4);
    CHECK(m2.capture_time - m1.capture_time == 3 * info.nominal_period_ns);
}

TEST_CASE("sim camera frames are deterministic and do not allocate") {
    REQUIRE(sb::diag::alloc_hook_active());
    const SimRigConfig cfg = small_rig_config();
    auto a = make_rig(cfg);
    auto b = make_rig(cfg);
    SimStereoCamera ca(*a), cb(*b);
    REQUIRE(ca.start());
    REQUIRE(cb.start());
    sb::ImageBuffer la(320, 240, sb::PixelFormat::rgb8), ra(320, 240, sb::PixelFormat::rgb8);
    sb::ImageBuffer lb(320, 240, sb::PixelFormat::rgb8), rb(320, 240, sb::PixelFormat::rgb8);
    const sb::hal::Timestamp far{10'000'000'000};
    std::uint64_t allocations = 0;
    sb::hal::Timestamp first_capture{};
    for (int k = 0; k < 3; ++k) {
        sb::diag::AllocCounterScope scope;
        const auto ma = ca.grab(la.view(), ra.view(), far);
        allocations += scope.thread_allocations();
        const auto mb = cb.grab(lb.view(), rb.view(), far);
        REQUIRE(ma.status == sb::hal::FrameStatus::ok);
        REQUIRE(mb.status == sb::hal::FrameStatus::ok);
        CHECK(hash_image(la) == hash_image(lb));
        CHECK(hash_image(ra) == hash_image(rb));
        // And when it is: frame k at k camera periods (30 fps) after the first.
        CHECK(ma.frame_number == static_cast<std::uint64_t>(k));
        if (k == 0) first_capture = ma.capture_time;
        CHECK(ma.capture_time - first_capture == k * 33'333'333);
    }
    CHECK(allocations == 0);
    CHECK(a->thread().state_hash() == b->thread().state_hash());
    // The thread of 120 mm keeps its length through the frames (a stiff
    // rope: within 1%).
    CHECK(a->thread().polyline_length() == Approx(120.0).epsilon(0.01));
}

namespace {

/// SimRig::render as it was before it was split into capture_frame() and
/// render(snapshot): the live rig straight into the renderer.
sb::Status render_live(SimRig& rig, std::uint64_t frame_number, const RenderTargets& targets) {
    const SimRigConfig& c = rig.config();
    Rng rng(c.seed ^ hash64(frame_number + 0x51D));
    const double t = static_cast<double>(rig.now().ns) * 1e-9;
    const double phase = static_cast<double>(hash64(c.seed) % 6283) * 1e-3;
    const double drift = 0.7 * std::sin(2.0 * M_PI * t / 5.3 + phase) + 0.3 * std::clamp(rng.normal(), -3.0, 3.0);
    FrameState f;
    const auto nodes = rig.thread().nodes();
    f.thread_nodes = nodes.data();
    f.node_count = static_cast<int>(nodes.size());
    f.thread_radius_mm = 0.5 * c.thread.diameter_mm;
    f.paint_seed = hash64(c.seed ^ 0xC0A7);
    f.frame_seed = hash64(c.seed) ^ frame_number;
    f.exposure_gain = 1.0 + c.exposure_sigma * drift;
    f.light_jitter = c.light_jitter * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    f.needle = rig.needle();
    f.gripper = rig.gripper();
    return rig.renderer()->render(f, targets);
}

bool same_bytes(const sb::ImageBuffer& a, const sb::ImageBuffer& b) {
    return a.size_bytes() == b.size_bytes() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

} // namespace

TEST_CASE("sim rig render of a captured snapshot is byte-identical to the live render, after the world moved on too") {
    REQUIRE(sb::diag::alloc_hook_active());
    const SimRigConfig cfg = small_rig_config();
    auto rig = make_rig(cfg);
    SimPsm& arm = rig->arm();
    REQUIRE(arm.open());
    arm.poll(rig->now());
    REQUIRE(arm.enable());
    sb::ImageBuffer live_l(320, 240, sb::PixelFormat::rgb8), live_r(320, 240, sb::PixelFormat::rgb8);
    sb::ImageBuffer rig_l(320, 240, sb::PixelFormat::rgb8), rig_r(320, 240, sb::PixelFormat::rgb8);
    sb::ImageBuffer snap_l(320, 240, sb::PixelFormat::rgb8), snap_r(320, 240, sb::PixelFormat::rgb8);
    auto snap = std::make_unique<FrameSnapshot>();
    for (int k = 0; k < 3; ++k) {
        REQUIRE(rig->advance_to(sb::hal::Timestamp{(k + 1) * 150'000'000}));
        const auto frame = static_cast<std::uint64_t>(k + 5);
        REQUIRE(render_live(*rig, frame, RenderTargets{live_l.view(), live_r.view(), {}, {}, {}, {}}));
        REQUIRE(rig->render(frame, RenderTargets{rig_l.view(), rig_r.view(), {}, {}, {}, {}}));
        CHECK(same_bytes(live_l, rig_l));
        CHECK(same_bytes(live_r, rig_r));
        sb::diag::AllocCounterScope scope;
        REQUIRE(rig->capture_frame(frame, *snap));
        CHECK(scope.thread_allocations() == 0);
        CHECK(snap->time == rig->now());
        CHECK(snap->frame_number == frame);
        CHECK(snap->node_count == static_cast<int>(rig->thread().nodes().size()));
        // The world moves on (the arm powers up, the thread settles); the
        // snapshot still draws the instant it was taken.
        REQUIRE(rig->advance_to(rig->now() + 60'000'000));
        REQUIRE(rig->render(*snap, RenderTargets{snap_l.view(), snap_r.view(), {}, {}, {}, {}}));
        CHECK(same_bytes(live_l, snap_l));
        CHECK(same_bytes(live_r, snap_r));
        // Not vacuous: the instant now looks different.
        REQUIRE(render_live(*rig, frame, RenderTargets{live_l.view(), live_r.view(), {}, {}, {}, {}}));
        CHECK_FALSE(same_bytes(live_l, snap_l));
    }
}

namespace {

constexpr std::int64_t kMs = 1'000'000;

/// Once the arm is enabled and has reported a pose: a slow straight move
/// from there, 0.01 mm a tick (10 mm/s), as the machine's follower does.
class SlowMove final : public sb::rt::CommandSource {
public:
    explicit SlowMove(const sb::rt::FastGroupContext& fast) noexcept : fast_(fast) {}
    bool goal(sb::hal::Timestamp, sb::hal::Pose& out) noexcept override {
        if (fast_.last_state.operating_state != sb::hal::OperatingState::enabled || fast_.last_state.is_busy) return false;
        const sb::hal::MeasuredPose m = fast_.link->measured_cp();
        if (m.measured_at.ns == 0) return false;
        if (!started_) {
            pose_ = m.pose;
            started_ = true;
        }
        pose_.position.x() -= 0.01;
        out = pose_;
        return true;
    }

private:
    const sb::rt::FastGroupContext& fast_;
    bool started_ = false;
    sb::hal::Pose pose_{};
};

/// The perception group's stand-in: one grab a period from the wall-time camera.
class GrabTask final : public sb::rt::Task {
public:
    GrabTask(sb::hal::StereoCamera& camera, sb::hal::Clock& clock)
        : camera_(camera), clock_(clock), l_(320, 240, sb::PixelFormat::rgb8), r_(320, 240, sb::PixelFormat::rgb8) {}
    sb::Status run(const sb::rt::CycleContext& cycle) noexcept override {
        const sb::hal::FrameMeta m = camera_.grab(l_.view(), r_.view(), cycle.woke + 50 * kMs);
        if (m.status == sb::hal::FrameStatus::ok) {
            ++ok;
            if (m.capture_time > clock_.now()) future_frames = future_frames + 1;
            if (m.frame_number <= last_frame_ && ok > 1) repeated_frames = repeated_frames + 1;
            last_frame_ = m.frame_number;
        }
        return {};
    }
    std::atomic<int> ok{0};
    std::atomic<int> future_frames{0}, repeated_frames{0};

private:
    sb::hal::StereoCamera& camera_;
    sb::hal::Clock& clock_;
    sb::ImageBuffer l_, r_;
    std::uint64_t last_frame_ = 0;
};

} // namespace

TEST_CASE("wall-time rig: the loop's threads run against the world thread, the arm moves only after the start, nothing allocates, stop joins") {
    REQUIRE(sb::diag::alloc_hook_active());
    SimRigConfig cfg = small_rig_config();
    auto rig = make_rig(cfg);
    sb::hal::OffsetMonotonicClock clock(rig->now());
    WallTimeRig world(*rig, clock, WallTimeRigConfig{});
    REQUIRE(world.link().open());

    // Generous limits for a loaded machine: only a broken link latches.
    sb::rt::SafetyLimits limits;
    limits.checkpoints = sb::rt::kFastCheckpoints;
    limits.checkpoint_window_ns = 200 * kMs;
    limits.arm_heartbeat_timeout_ns = 300 * kMs;
    limits.arm_pose_timeout_ns = 500 * kMs;
    limits.workspace = Eigen::AlignedBox3d(cfg.psm.workspace.min, cfg.psm.workspace.max);
    sb::rt::SafetySupervisor supervisor(limits);
    sb::rt::FastGroupContext fast{&clock, &world.link(), &supervisor, nullptr, nullptr};
    SlowMove move(fast);
    fast.commands = &move;
    sb::rt::LinkTask link_task(fast);
    sb::rt::CommandTask command_task(fast);
    sb::rt::SuperviseTask supervise_task(fast);
    REQUIRE(world.camera().start());
    GrabTask grab(world.camera(), clock);
    static const sb::rt::RateGroupSpec groups[] = {{"fast", 1, 0, -1}, {"perception", 100, 0, -1}};
    static const sb::rt::TaskSpec tasks[] = {
        {"link", 0, 300'000}, {"command", 0, 300'000}, {"supervise", 0, 300'000}, {"grab", 1, 90 * kMs}};
    sb::rt::ScheduleSpec spec;
    spec.groups = groups;
    spec.tasks = tasks;
    spec.overrun_limit = 1'000'000; // a preempted task on a loaded machine is not what this test is about
    sb::rt::Task* list[] = {&link_task, &command_task, &supervise_task, &grab};
    sb::rt::ScheduleProblem problem;
    auto made = sb::rt::FixedRateLoop::create(spec, list, &supervisor, problem);
    INFO(problem.reason);
    REQUIRE(made.has_value());
    sb::rt::FixedRateLoop& loop = **made;
    const Eigen::Vector3d home = rig->arm().true_pose().position;

    clock.rebase(rig->now());
    REQUIRE(world.start());
    REQUIRE(loop.start(clock));
    const std::uint64_t process0 = sb::diag::process_allocation_count();
    const std::uint64_t mine0 = sb::diag::thread_allocation_count();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    // Before the operator's start: the arm stays disabled and nothing is sent.
    const auto arm_state = [&] { return world.inspect([](const SimRig& r) { return r.arm().controller_state(); }); };
    CHECK(arm_state() == sb::hal::OperatingState::disabled);
    CHECK(fast.sent == 0);
    REQUIRE(world.link().enable()); // the operator's start, through the locked link
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    const std::uint64_t allocations =
        (sb::diag::process_allocation_count() - process0) - (sb::diag::thread_allocation_count() - mine0);
    loop.stop();
    world.stop();
    CHECK_FALSE(loop.running());

    INFO("latched: " << sb::rt::to_string(supervisor.latched().fault) << ", " << supervisor.latched().detail
                     << "; world: " << world.failure());
    CHECK_FALSE(supervisor.stopped());
    CHECK(*world.failure() == '\0');
    if (sb::diag::pool_supported()) {
        CHECK(allocations == 0);
    } else {
        // Sanitizer builds have no allocation pool and their runtime
        // allocates beside the threads' own code (three in the debug CI's
        // run); the release build's zero is the proof.
        WARN("no allocation pool in this build (sanitizer): " << allocations << " heap allocations, not checked");
    }
    CHECK(rig->arm().controller_state() == sb::hal::OperatingState::enabled);
    CHECK(world.last_link_state().operating_state == sb::hal::OperatingState::enabled);
    CHECK(fast.sent > 100);
    CHECK(fast.refused == 0);
    // The arm followed the commands (at 10 mm/s for about two seconds).
    CHECK(home.x() - rig->arm().true_pose().position.x() > 2.0);
    // The world kept up with the clock and exposed frames at 30 FPS.
    const WallTimeRigStats ws = world.stats();
    CHECK(ws.frames_exposed >= 30);
    CHECK(rig->now().ns > clock.now().ns - 100 * kMs);
    // Frames arrived in order, each captured before it was delivered.
    CHECK(grab.ok.load() >= 10);
    CHECK(grab.future_frames.load() == 0);
    CHECK(grab.repeated_frames.load() == 0);
    CHECK(loop.group_stats(0).activations > 1000);
    // The thread's needle end followed the arm all along.
    CHECK((rig->thread().nodes()[0] - needle_swage_point(rig->needle())).norm() < 0.5);
}
