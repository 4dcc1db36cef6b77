// The safety supervisor with the real driver behind its seam and the real
// clock: the fast group runs in real time (its own thread, MonotonicClock)
// on the dVRK CAN link over a socketpair that carries real canfd_frame
// bytes, and a thread on the far end plays the arm, sending its heartbeat
// and status frames on the wall clock and applying the host's hold and
// disable requests. The faults are the arm's own: it stops its status
// frames but keeps its heartbeat (alive, pose stale), or it goes silent; or
// one from the box's side (a camera fault) whose reaction escalates on the
// wire. Timing bounds are generous (a loaded CI machine), but the lower
// bounds are exact: no latch, and no escalation, before its time.
#include <catch2/catch.hpp>

#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "can_socketpair.hpp"
#include "suturebox/hal/can/dvrk_can_link.hpp"
#include "suturebox/runtime/fast_group.hpp"

using namespace sb::hal::can;
using sb::hal::Timestamp;
using sb::rt::Fault;

namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr int kNode = 3;

/// The arm on the far end of the socketpair: every millisecond its
/// heartbeat and a status frame (its pose), and it reads what the host sent.
class ArmPeer {
public:
    std::atomic<bool> send_heartbeat{true};
    std::atomic<bool> send_status{true};
    sb::hal::Pose pose;

    explicit ArmPeer(int fd) : fd_(fd) { pose.position = {4.0, -2.0, 120.0}; }
    /// What the host asked for, on the arm's clock (0: never).
    std::int64_t first_hold_ns() const { return first_hold_ns_.load(); }
    std::int64_t first_disable_ns() const { return first_disable_ns_.load(); }
    std::int64_t last_servo_ns() const { return last_servo_ns_.load(); }
    std::int64_t last_host_heartbeat_ns() const { return last_host_heartbeat_ns_.load(); }
    int hold_requests() const { return hold_requests_.load(); }
    int disable_requests() const { return disable_requests_.load(); }
    sb::hal::OperatingState state() const { return state_.load(); }
    ~ArmPeer() { stop(); }
    void start() { thread_ = std::thread([this] { run(); }); }
    void stop() {
        stop_.store(true);
        if (thread_.joinable()) thread_.join();
    }
    /// When the last status frame was sent (taken before the send, so the
    /// host cannot have received it earlier).
    std::int64_t last_status_ns() const { return last_status_ns_.load(); }
    std::int64_t last_message_ns() const { return last_message_ns_.load(); }
    int servo_frames() const { return servo_frames_.load(); }
    sb::hal::Pose last_servo_goal() {
        std::lock_guard<std::mutex> lock(mutex_);
        return last_goal_;
    }

private:
    void put(const canfd_frame& f) {
        const std::size_t size = (f.flags & CANFD_FDF) != 0 ? CANFD_MTU : CAN_MTU;
        (void)::send(fd_, &f, size, MSG_DONTWAIT);
    }
    void run() {
        sb::hal::MonotonicClock clock;
        ArmStatus status;
        status.homed = true;
        status.pose = pose;
        while (!stop_.load()) {
            const std::int64_t now = clock.now().ns;
            status.state = state_.load();
            if (send_heartbeat.load()) {
                last_message_ns_.store(now);
                put(encode_heartbeat(kNode, status.state));
            }
            if (send_status.load()) {
                last_status_ns_.store(now);
                last_message_ns_.store(now);
                put(encode_status(kNode, status));
                ++status.sequence;
            }
            canfd_frame f;
            while (::recv(fd_, &f, sizeof f, MSG_DONTWAIT) > 0) {
                const std::int64_t at = clock.now().ns;
                switch (classify(f, kNode)) {
                    case FrameKind::servo_cp:
                        if (const auto servo = decode_servo_cp(f)) {
                            std::lock_guard<std::mutex> lock(mutex_);
                            last_goal_ = servo->goal;
                            ++servo_frames_;
                            last_servo_ns_.store(at);
                        }
                        break;
                    case FrameKind::state_command:
                        if (const auto cmd = decode_state_command(f)) {
                            if (cmd->request == StateRequest::hold) {
                                if (first_hold_ns_.load() == 0) first_hold_ns_.store(at);
                                ++hold_requests_;
                                if (state_.load() == sb::hal::OperatingState::enabled) state_.store(sb::hal::OperatingState::paused);
                            } else if (cmd->request == StateRequest::disable) {
                                if (first_disable_ns_.load() == 0) first_disable_ns_.store(at);
                                ++disable_requests_;
                                state_.store(sb::hal::OperatingState::disabled);
                            }
                        }
                        break;
                    case FrameKind::host_heartbeat: last_host_heartbeat_ns_.store(at); break;
                    default: break;
                }
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
    }
    int fd_;
    std::thread thread_;
    std::atomic<bool> stop_{false};
    std::atomic<std::int64_t> last_status_ns_{0};
    std::atomic<std::int64_t> last_message_ns_{0};
    std::atomic<int> servo_frames_{0};
    std::atomic<std::int64_t> first_hold_ns_{0};
    std::atomic<std::int64_t> first_disable_ns_{0};
    std::atomic<std::int64_t> last_servo_ns_{0};
    std::atomic<std::int64_t> last_host_heartbeat_ns_{0};
    std::atomic<int> hold_requests_{0};
    std::atomic<int> disable_requests_{0};
    std::atomic<sb::hal::OperatingState> state_{sb::hal::OperatingState::enabled};
    std::mutex mutex_;
    sb::hal::Pose last_goal_;
};

/// The fast group (link, command, supervise) at 5 ms on the real clock.
/// The timeouts are long for a loaded machine: 150 ms heartbeat, 300 ms
/// pose; the cycle's window and the budgets too, so that only the arm's
/// faults latch.
struct RealTimeBox {
    sb::hal::MonotonicClock clock;
    sb::test::CanSocketPair bus;
    std::unique_ptr<DvrkCanLink> link;
    sb::rt::SafetyLimits limits;
    std::unique_ptr<sb::rt::SafetySupervisor> supervisor;
    sb::rt::FastGroupContext context;
    std::unique_ptr<sb::rt::LinkTask> link_task;
    std::unique_ptr<sb::rt::CommandTask> command_task;
    std::unique_ptr<sb::rt::SuperviseTask> supervise_task;
    std::unique_ptr<sb::rt::FixedRateLoop> loop;
    std::unique_ptr<ArmPeer> arm;

    explicit RealTimeBox(std::int64_t hold_stream_ns = 500 * kMs, std::int64_t disable_after_ns = 2000 * kMs) {
        link = std::make_unique<DvrkCanLink>(*bus.transport, kNode, sb::LengthUnit::mm);
        REQUIRE(link->open());
        limits.checkpoints = sb::rt::kFastCheckpoints;
        limits.checkpoint_window_ns = 500 * kMs;
        limits.arm_heartbeat_timeout_ns = 150 * kMs;
        limits.arm_pose_timeout_ns = 300 * kMs;
        limits.hold_stream_ns = hold_stream_ns;
        limits.disable_after_ns = disable_after_ns;
        limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, 50), Eigen::Vector3d(50, 50, 150));
        supervisor = std::make_unique<sb::rt::SafetySupervisor>(limits);
        context = {&clock, link.get(), supervisor.get(), nullptr, nullptr};
        link_task = std::make_unique<sb::rt::LinkTask>(context);
        command_task = std::make_unique<sb::rt::CommandTask>(context);
        supervise_task = std::make_unique<sb::rt::SuperviseTask>(context);
        static const sb::rt::RateGroupSpec groups[] = {{"fast", 1, 0, -1}};
        static const sb::rt::TaskSpec tasks[] = {{"link", 0, 5 * kMs / 3}, {"command", 0, 5 * kMs / 3}, {"supervise", 0, 5 * kMs / 3}};
        sb::rt::ScheduleSpec spec;
        spec.tick_ns = 5 * kMs;
        spec.overrun_limit = 1000; // only the arm's faults may latch: a preempted task is not one here
        spec.groups = groups;
        spec.tasks = tasks;
        sb::rt::Task* list[] = {link_task.get(), command_task.get(), supervise_task.get()};
        sb::rt::ScheduleProblem problem;
        auto made = sb::rt::FixedRateLoop::create(spec, list, supervisor.get(), problem);
        INFO(problem.reason);
        REQUIRE(made.has_value());
        loop = std::move(*made);
        arm = std::make_unique<ArmPeer>(bus.peer);
    }
    ~RealTimeBox() {
        loop->stop();
        arm->stop();
    }
    /// Starts the arm and the loop, and runs them `ms` without a fault.
    void run_nominal(int ms) {
        arm->start();
        REQUIRE(loop->start(clock));
        std::this_thread::sleep_for(std::chrono::milliseconds(ms));
        INFO("latched early: " << sb::rt::to_string(supervisor->latched().fault) << ", " << supervisor->latched().detail);
        REQUIRE_FALSE(supervisor->stopped());
    }
    /// Waits (at most 3 s) for the supervisor to latch; the latched fault.
    sb::rt::LatchedFault wait_for_stop() const {
        for (int i = 0; i < 3000 && !supervisor->stopped(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        REQUIRE(supervisor->stopped());
        return supervisor->latched();
    }
    /// The reaction to an arm that cannot be trusted, over the real link:
    /// 100 ms later the arm was asked to disable, no set-point was ever
    /// streamed (no goals before the stop, and no hold to an arm whose pose
    /// is frozen or unheard), and the host heartbeat stopped with the stop.
    /// Stops the loop.
    void check_disabled(const sb::rt::LatchedFault& latched) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        loop->stop();
        CHECK(arm->servo_frames() == 0);
        CHECK(arm->disable_requests() >= 1);
        CHECK(arm->first_disable_ns() >= latched.at.ns);
        CHECK(arm->hold_requests() == 0);
        // The last heartbeat went out no later than the cycle after the one
        // that latched (the arm's thread reads in 1 ms steps; the fast
        // cycle is 5 ms).
        CHECK(arm->last_host_heartbeat_ns() > 0);
        CHECK(arm->last_host_heartbeat_ns() < latched.at.ns + 50 * kMs);
        CHECK(context.heartbeats_withheld > 0);
        CHECK(supervisor->stopped());
    }
};

} // namespace

TEST_CASE("safety, real time, CAN link: an arm that keeps its heartbeat but stops its status latches a stale pose and is disabled, never held at a pose it may have left") {
    RealTimeBox box;
    box.run_nominal(400); // longer than both timeouts
    CHECK(box.arm->servo_frames() == 0); // no goals, no stop: nothing streamed
    box.arm->send_status.store(false);
    const auto latched = box.wait_for_stop();
    CHECK(latched.fault == Fault::arm_pose_stale);
    // Not before the pose was 300 ms old; well within a second of it.
    const std::int64_t after_last_status = latched.at.ns - box.arm->last_status_ns();
    CHECK(after_last_status > box.limits.arm_pose_timeout_ns);
    CHECK(after_last_status < box.limits.arm_pose_timeout_ns + 1000 * kMs);
    box.check_disabled(latched);
    // Its heartbeat came on: it reports DISABLED, so the request stops.
    CHECK(box.arm->state() == sb::hal::OperatingState::disabled);
    CHECK(box.arm->disable_requests() <= 3);
}

TEST_CASE("safety, real time, CAN link: an arm that goes silent latches a lost heartbeat and is disabled, the request repeated, the host heartbeat withheld") {
    RealTimeBox box;
    box.run_nominal(200);
    box.arm->send_status.store(false);
    box.arm->send_heartbeat.store(false);
    const auto latched = box.wait_for_stop();
    CHECK(latched.fault == Fault::arm_heartbeat_lost);
    const std::int64_t after_last_message = latched.at.ns - box.arm->last_message_ns();
    CHECK(after_last_message > box.limits.arm_heartbeat_timeout_ns);
    CHECK(after_last_message < box.limits.arm_heartbeat_timeout_ns + 1000 * kMs);
    box.check_disabled(latched);
    // A silent arm never confirms: the request goes again every 20 ms.
    CHECK(box.arm->disable_requests() >= 2);
}

TEST_CASE("safety, real time, CAN link: a stop with the arm trusted escalates on the wire: the hold streamed at its measured pose, the controller's hold, then disable") {
    RealTimeBox box(100 * kMs, 300 * kMs);
    box.run_nominal(200);
    CHECK(box.arm->servo_frames() == 0);
    // A fault of the box's own, as the perception group would latch it.
    box.supervisor->latch(Fault::camera_fault, "injected", box.clock.now());
    const auto latched = box.wait_for_stop();
    std::this_thread::sleep_for(std::chrono::milliseconds(600));
    box.loop->stop();
    // 1. The hold: servo_cp at the arm's measured pose, never elsewhere.
    CHECK(box.arm->servo_frames() > 0);
    CHECK((box.arm->last_servo_goal().position - box.arm->pose.position).norm() < 1e-3);
    // 2. The controller's hold, once, not before the hold stream's time, and
    //    no set-point after it (the arm side reads in 1 ms steps).
    CHECK(box.arm->hold_requests() == 1);
    CHECK(box.arm->first_hold_ns() - latched.at.ns >= box.limits.hold_stream_ns);
    CHECK(box.arm->last_servo_ns() <= box.arm->first_hold_ns() + 2 * kMs);
    // 3. Disable, not before its time; the arm reports DISABLED and the
    //    request stops; the host heartbeat stopped with it.
    CHECK(box.arm->first_disable_ns() - latched.at.ns >= box.limits.disable_after_ns);
    CHECK(box.arm->state() == sb::hal::OperatingState::disabled);
    CHECK(box.arm->disable_requests() <= 3);
    CHECK(box.arm->last_host_heartbeat_ns() < box.arm->first_disable_ns() + 50 * kMs);
    CHECK(box.context.hold_requests == 1);
    CHECK(box.context.disable_requests >= 1);
}

TEST_CASE("safety, CAN link: before the arm's first frame its heartbeat's timeout counts from the first look at it, not from the clock's zero") {
    // A boot-based clock an hour after boot, the real link over its seam,
    // the arm not heard from yet: the supervisor latched a lost heartbeat
    // at its first look (now - an unset stamp of 0 is the time since boot),
    // and a stop with no pose to hold before any frame could have come.
    sb::rt::SafetyLimits limits;
    limits.checkpoints = sb::rt::kFastCheckpoints;
    const Timestamp boot_hour{3'600'000 * kMs};
    {
        sb::test::CanSocketPair bus;
        DvrkCanLink link(*bus.transport, kNode, sb::LengthUnit::mm);
        REQUIRE(link.open());
        const auto observe = [&](sb::rt::SafetySupervisor& s, Timestamp now) {
            const sb::hal::LinkState state = link.poll(now);
            s.observe_arm(state, link.measured_cp(), now);
            return state;
        };
        sb::rt::SafetySupervisor s(limits);
        CHECK_FALSE(observe(s, boot_hour).heard);
        CHECK_FALSE(s.stopped());
        CHECK_FALSE(observe(s, Timestamp{boot_hour.ns + 15 * kMs}).heard);
        CHECK_FALSE(s.stopped());
        // The arm speaks: from here its own messages count.
        ArmStatus status;
        status.state = sb::hal::OperatingState::enabled;
        status.homed = true;
        status.pose.position = {4.0, -2.0, 120.0};
        bus.put(encode_heartbeat(kNode, sb::hal::OperatingState::enabled));
        bus.put(encode_status(kNode, status));
        const Timestamp spoke{boot_hour.ns + 18 * kMs};
        CHECK(observe(s, spoke).heard);
        CHECK_FALSE(s.stopped());
        CHECK(s.has_hold_pose());
        CHECK(observe(s, Timestamp{spoke.ns + limits.arm_heartbeat_timeout_ns}).heard);
        CHECK_FALSE(s.stopped());
        observe(s, Timestamp{spoke.ns + limits.arm_heartbeat_timeout_ns + kMs});
        REQUIRE(s.stopped());
        CHECK(s.latched().fault == Fault::arm_heartbeat_lost);
        CHECK(std::string(s.latched().detail) == "no message from the arm within its timeout");
        CHECK((s.hold_pose().position - status.pose.position).norm() < 1e-3);
    }
    {
        // An arm that never speaks: lost once the timeout has passed since
        // the first look, and nothing to hold.
        sb::test::CanSocketPair bus;
        DvrkCanLink link(*bus.transport, kNode, sb::LengthUnit::mm);
        REQUIRE(link.open());
        const auto observe = [&](sb::rt::SafetySupervisor& s, Timestamp now) {
            s.observe_arm(link.poll(now), link.measured_cp(), now);
        };
        sb::rt::SafetySupervisor s(limits);
        const Timestamp first{boot_hour.ns + 100 * kMs};
        observe(s, first);
        observe(s, Timestamp{first.ns + limits.arm_heartbeat_timeout_ns});
        CHECK_FALSE(s.stopped());
        observe(s, Timestamp{first.ns + limits.arm_heartbeat_timeout_ns + kMs});
        REQUIRE(s.stopped());
        CHECK(s.latched().fault == Fault::arm_heartbeat_lost);
        CHECK(std::string(s.latched().detail) == "no message from the arm since it was first looked at");
        CHECK_FALSE(s.has_hold_pose());
    }
}
