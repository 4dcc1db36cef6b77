#pragma once
// Test fakes of the HAL with fault injection: a stereo camera whose frames
// can be dropped, late, corrupt or of the wrong size; a robot link whose arm
// can go silent, answer with a stale pose, answer late, fault, or refuse
// commands; and a watchdog that records its
// kicks and trips on its own time base. Header-only, allocation-free after
// construction; the tests of the loop and the safety supervisor drive them.
#include <cstdint>

#include <cstring>

#include "suturebox/hal/estop.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/hal/watchdog.hpp"

namespace sb::hal {

/// Delivers a fixed pair of images (set `left_image`/`right_image`, the
/// camera's geometry) at its nominal period on the clock it is given.
class FakeStereoCamera final : public StereoCamera {
public:
    FakeStereoCamera(Clock& clock, CameraInfo info) noexcept : clock_(clock), info_(info) {}
    // -- fault injection (each applies to the next grab) --------------------
    std::uint32_t drop_next = 0;   ///< the device loses this many frames before the next one
    bool late_next = false;        ///< the next frame arrives after the grab's deadline
    bool corrupt_next = false;     ///< the next frame fails its checks
    bool wrong_size_next = false;  ///< the next frame has another geometry than info()
    bool dead = false;             ///< the device is gone
    ImageView left_image{}, right_image{};
    std::uint64_t grabs = 0;

    CameraInfo info() const noexcept override { return info_; }
    Status start() override {
        next_due_ = clock_.now() + info_.nominal_period_ns;
        return {};
    }
    void stop() noexcept override {}
    FrameMeta grab(ImageView left, ImageView right, Timestamp deadline) noexcept override {
        ++grabs;
        FrameMeta m;
        const auto fits = [&](const ImageView& v) {
            return !v.empty() && v.width == info_.width && v.height == info_.height && v.format == info_.format;
        };
        if (!fits(left) || !fits(right)) {
            m.status = FrameStatus::corrupt;
            return m;
        }
        if (dead) {
            m.status = FrameStatus::device_fault;
            return m;
        }
        if (late_next || next_due_ > deadline) {
            late_next = false;
            (void)clock_.sleep_until(deadline);
            m.status = FrameStatus::timeout;
            return m;
        }
        (void)clock_.sleep_until(next_due_);
        frame_number_ += 1 + drop_next;
        m.frames_dropped = drop_next;
        drop_next = 0;
        m.frame_number = frame_number_;
        m.capture_time = next_due_;
        next_due_ = next_due_ + info_.nominal_period_ns;
        if (corrupt_next || wrong_size_next) {
            corrupt_next = wrong_size_next = false;
            m.status = FrameStatus::corrupt;
            return m;
        }
        copy(left_image, left);
        copy(right_image, right);
        m.status = m.frames_dropped > 0 ? FrameStatus::dropped : FrameStatus::ok;
        return m;
    }

private:
    static void copy(const ImageView& from, ImageView& to) noexcept {
        if (from.empty() || from.width != to.width || from.height != to.height || from.format != to.format) return;
        const auto n = static_cast<std::size_t>(to.width) * static_cast<std::size_t>(to.channels());
        for (int y = 0; y < to.height; ++y) std::memcpy(to.row(y), from.row(y), n);
    }
    Clock& clock_;
    CameraInfo info_;
    Timestamp next_due_{};
    std::uint64_t frame_number_ = 0;
};

/// An arm that answers every poll with one message stamped `now` (minus
/// `message_delay_ns`), carrying its pose `measured`. Its faults are the
/// ones the supervisor must tell apart: silent (nothing arrives), alive but
/// stale (messages arrive, the pose in them is frozen), late (every message
/// arrives `message_delay_ns` after it was sent), FAULT, and a link that
/// refuses commands.
class FakeRobotLink final : public RobotLink {
public:
    // -- fault injection ---------------------------------------------------
    bool silent = false;          ///< the arm stops answering (no messages, last_message_at frozen)
    bool stale_pose = false;      ///< the arm keeps answering, but its pose and measured_at stay frozen
    std::int64_t message_delay_ns = 0; ///< every message (and the pose in it) arrives this late
    bool arm_fault = false;       ///< the controller reports FAULT
    bool refuse_commands = false; ///< servo_cp fails (a full transmit queue, a bus-off link)
    // -- what the link saw ------------------------------------------------
    std::uint64_t servo_calls = 0;  ///< servo_cp accepted
    std::uint64_t servo_refused = 0; ///< servo_cp refused (refuse_commands)
    std::uint64_t heartbeats = 0;
    std::uint64_t holds = 0;    ///< hold() requests
    std::uint64_t disables = 0; ///< disable() requests
    Pose last_goal{};
    Pose measured{};            ///< the arm's pose, reported by the next message that is not stale

    LengthUnit units() const noexcept override { return LengthUnit::mm; }
    Status open() override { return {}; }
    void close() noexcept override {}
    LinkState poll(Timestamp now) noexcept override {
        fresh_ = false;
        if (!silent) {
            // What was sent at now - delay arrives now; a delay that grows
            // holds the arrivals back (time never runs backwards).
            const Timestamp sent_at{now.ns - message_delay_ns};
            if (sent_at > state_.last_message_at) state_.last_message_at = sent_at;
            state_.heard = true;
            if (!stale_pose && (!reported_any_ || sent_at > reported_.measured_at)) {
                reported_.pose = measured;
                reported_.measured_at = sent_at;
                reported_any_ = fresh_ = true;
            }
        }
        state_.operating_state = arm_fault ? OperatingState::fault : state_.operating_state;
        return state_;
    }
    Status enable() noexcept override {
        if (!arm_fault) state_.operating_state = OperatingState::enabled;
        return {};
    }
    Status disable() noexcept override {
        ++disables;
        state_.operating_state = OperatingState::disabled;
        return {};
    }
    Status hold() noexcept override {
        ++holds;
        if (state_.operating_state == OperatingState::enabled) state_.operating_state = OperatingState::paused;
        return {};
    }
    Status servo_cp(const Pose& goal) noexcept override {
        if (refuse_commands) {
            ++servo_refused;
            return fail(Errc::device_fault, "injected: the link refused the command");
        }
        ++servo_calls;
        last_goal = goal;
        return {};
    }
    Status servo_jaw(double) noexcept override { return {}; }
    MeasuredPose measured_cp() const noexcept override { return {reported_.pose, reported_.measured_at, fresh_}; }
    Status heartbeat(Timestamp) noexcept override {
        ++heartbeats;
        return {};
    }

private:
    LinkState state_{};
    MeasuredPose reported_{}; ///< the pose of the newest message that carried one
    bool reported_any_ = false;
    bool fresh_ = false;
};

/// An e-stop button the test presses and releases (or unplugs: unknown).
class FakeEStop final : public EStopInput {
public:
    EStopState state = EStopState::released;
    std::uint64_t reads = 0;
    EStopState read(Timestamp) noexcept override {
        ++reads;
        return state;
    }
};

/// Trips when it is not kicked within its timeout, measured on the kicks'
/// own timestamps and on check(now) (the test's time).
class FakeWatchdog final : public SafetyWatchdog {
public:
    std::uint64_t kicks = 0;
    Timestamp last_kick{};

    Status arm(std::int64_t timeout_ns) override {
        if (timeout_ns <= 0) return fail(Errc::invalid_argument, "watchdog timeout must be positive");
        timeout_ns_ = timeout_ns;
        armed_ = true;
        return {};
    }
    Status kick(Timestamp now) noexcept override {
        check(now);
        if (tripped_) return fail(Errc::device_fault, "the watchdog has tripped");
        ++kicks;
        last_kick = now;
        return {};
    }
    Status disarm() noexcept override {
        armed_ = false;
        return {};
    }
    /// Trips when `now` is past the last kick by more than the timeout.
    void check(Timestamp now) noexcept {
        if (armed_ && kicks > 0 && now - last_kick > timeout_ns_) tripped_ = true;
    }
    bool has_tripped() const noexcept override { return tripped_; }

private:
    std::int64_t timeout_ns_ = 0;
    bool armed_ = false;
    bool tripped_ = false;
};

} // namespace sb::hal
