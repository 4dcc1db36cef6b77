// The simulated rig stepped by wall time; see wall_time_rig.hpp.
#include "suturebox/sim/wall_time_rig.hpp"

#include <sched.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>

namespace sb::sim {

PiMutex::PiMutex() noexcept {
    pthread_mutexattr_t a;
    pthread_mutexattr_init(&a);
    // Where the protocol is not supported the mutex is a plain one.
    (void)pthread_mutexattr_setprotocol(&a, PTHREAD_PRIO_INHERIT);
    pthread_mutex_init(&m_, &a);
    pthread_mutexattr_destroy(&a);
}

PiMutex::~PiMutex() { pthread_mutex_destroy(&m_); }

/// The arm's RobotLink with every call under the rig's lock.
class WallTimeRig::Link final : public hal::RobotLink {
public:
    explicit Link(WallTimeRig& w) noexcept : w_(w) {}
    LengthUnit units() const noexcept override { return w_.rig_.arm().units(); }
    Status open() override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().open();
    }
    void close() noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        w_.rig_.arm().close();
    }
    hal::LinkState poll(hal::Timestamp now) noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        last_ = w_.rig_.arm().poll(now);
        return last_;
    }
    Status enable() noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().enable();
    }
    Status disable() noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().disable();
    }
    Status hold() noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().hold();
    }
    Status servo_cp(const hal::Pose& goal) noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().servo_cp(goal);
    }
    Status servo_jaw(double angle_rad) noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().servo_jaw(angle_rad);
    }
    hal::MeasuredPose measured_cp() const noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().measured_cp();
    }
    Status heartbeat(hal::Timestamp now) noexcept override {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return w_.rig_.arm().heartbeat(now);
    }
    hal::LinkState last() const noexcept {
        std::lock_guard<PiMutex> g(w_.mutex_);
        return last_;
    }

private:
    WallTimeRig& w_;
    hal::LinkState last_{}; ///< under the lock
};

/// The free-running camera: the newest exposed frame not yet delivered.
class WallTimeRig::Camera final : public hal::StereoCamera {
public:
    explicit Camera(WallTimeRig& w) : w_(w), frame_(std::make_unique<FrameSnapshot>()) {}
    hal::CameraInfo info() const noexcept override {
        const StereoCameraRig& c = w_.rig_.config().camera;
        return hal::CameraInfo{c.width, c.height, PixelFormat::rgb8, w_.config_.frame_period_ns};
    }
    Status start() override {
        running_ = true;
        return {};
    }
    void stop() noexcept override { running_ = false; }

    hal::FrameMeta grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept override {
        hal::FrameMeta meta;
        const hal::CameraInfo ci = info();
        meta.status = grab_precondition(ci, running_, left, right);
        if (meta.status != hal::FrameStatus::ok) return meta;
        // Bounded: each pass sleeps until the next exposure (or the
        // deadline) and there are at most a few before the deadline.
        for (;;) {
            hal::Timestamp next{};
            {
                std::lock_guard<PiMutex> g(w_.mutex_);
                if (w_.exposed_count_ > delivered_) {
                    *frame_ = *w_.exposed_; // a value copy: the world moves on while it is rendered
                    delivered_ = w_.exposed_count_;
                    break;
                }
                next = w_.next_exposure_;
            }
            if (*w_.failure() != '\0') {
                meta.status = hal::FrameStatus::device_fault;
                return meta;
            }
            const hal::Timestamp now = w_.clock_.now();
            if (now >= deadline) {
                meta.status = hal::FrameStatus::timeout;
                return meta;
            }
            // The world thread exposes the frame within a step of its time.
            const hal::Timestamp wake = std::min(deadline, std::max(next, now) + kRecheckNs);
            (void)w_.clock_.sleep_until(wake);
        }
        meta.capture_time = frame_->time;
        meta.frame_number = frame_->frame_number;
        if (!w_.rig_.render(*frame_, RenderTargets{left, right, {}, {}, {}, {}})) {
            meta.status = hal::FrameStatus::device_fault;
            return meta;
        }
        meta.status = hal::FrameStatus::ok;
        return meta;
    }

private:
    static constexpr std::int64_t kRecheckNs = 250'000;
    WallTimeRig& w_;
    std::unique_ptr<FrameSnapshot> frame_; ///< the copy being rendered (this thread's)
    std::uint64_t delivered_ = 0;          ///< exposed_count_ of the last frame delivered
    bool running_ = false;
};

WallTimeRig::WallTimeRig(SimRig& rig, hal::Clock& clock, const WallTimeRigConfig& config)
    : rig_(rig), clock_(clock), config_(config), exposed_(std::make_unique<FrameSnapshot>()) {
    if (config_.frame_period_ns <= 0)
        config_.frame_period_ns = static_cast<std::int64_t>(std::llround(rig.config().camera.frame_period_s * 1e9));
    if (config_.step_ns <= 0) config_.step_ns = 1'000'000;
    link_ = std::make_unique<Link>(*this);
    camera_ = std::make_unique<Camera>(*this);
}

WallTimeRig::~WallTimeRig() { stop(); }

hal::RobotLink& WallTimeRig::link() noexcept { return *link_; }
hal::StereoCamera& WallTimeRig::camera() noexcept { return *camera_; }
hal::LinkState WallTimeRig::last_link_state() const noexcept { return link_->last(); }

WallTimeRigStats WallTimeRig::stats() const noexcept {
    std::lock_guard<PiMutex> g(mutex_);
    return stats_;
}

Status WallTimeRig::start() {
    if (thread_.joinable()) return fail(Errc::not_ready, "WallTimeRig: already started");
    {
        std::lock_guard<PiMutex> g(mutex_);
        // The first frame is the rig's present; later ones on its grid.
        next_exposure_ = rig_.now();
        stats_.min_true_tail_mm = rig_.thread().tail_length();
    }
    stop_.store(false, std::memory_order_release);
    thread_ = std::thread(&WallTimeRig::world_thread, this);
    if (config_.priority > 0) {
        sched_param p{};
        p.sched_priority = config_.priority;
        if (const int rc = pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &p); rc != 0)
            warnings_.push_back("simulated world: SCHED_FIFO priority " + std::to_string(config_.priority) + " not granted (" +
                                std::strerror(rc) + "); it runs at the default policy");
    }
    return {};
}

void WallTimeRig::stop() noexcept {
    stop_.store(true, std::memory_order_release);
    if (thread_.joinable()) thread_.join();
}

bool WallTimeRig::catch_up(hal::Timestamp t) noexcept {
    const auto chunk_ns = static_cast<std::int64_t>(std::llround(rig_.config().chunk_s * 1e9));
    for (;;) {
        std::lock_guard<PiMutex> g(mutex_);
        const hal::Timestamp now = rig_.now();
        if (now >= next_exposure_) {
            // Exactly at the frame time: the stepping below stops there.
            if (auto c = rig_.capture_frame(exposed_count_, *exposed_); !c) {
                failure_.store("the simulated camera could not capture a frame", std::memory_order_release);
                return false;
            }
            ++exposed_count_;
            ++stats_.frames_exposed;
            next_exposure_ = next_exposure_ + config_.frame_period_ns;
        }
        if (now >= t) return true;
        const hal::Timestamp to = std::min({t, now + chunk_ns, next_exposure_});
        if (auto a = rig_.advance_to(to); !a) {
            failure_.store("the simulated rig could not advance", std::memory_order_release);
            return false;
        }
        ++stats_.chunks;
        stats_.min_true_tail_mm = std::min(stats_.min_true_tail_mm, rig_.thread().tail_length());
    }
}

void WallTimeRig::world_thread() noexcept {
    hal::Timestamp wake = clock_.now();
    while (!stop_.load(std::memory_order_acquire)) {
        const hal::Timestamp now = clock_.now();
        {
            std::lock_guard<PiMutex> g(mutex_);
            ++stats_.wakeups;
            const std::int64_t lag = now - rig_.now();
            stats_.max_lag_ns = std::max(stats_.max_lag_ns, lag);
            if (lag > 5'000'000) ++stats_.late_wakeups;
        }
        if (!catch_up(now)) return;
        // On a grid, so that a late wake-up does not stretch the next step.
        wake = wake + config_.step_ns;
        if (wake < now) wake = now + config_.step_ns;
        (void)clock_.sleep_until(wake);
    }
}

} // namespace sb::sim
