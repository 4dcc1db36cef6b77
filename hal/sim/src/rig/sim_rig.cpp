// The simulated rig: arm, thread and renderer on one time line; see sim_rig.hpp.
#include "suturebox/sim/sim_rig.hpp"

#include <algorithm>
#include <cmath>

#include "suturebox/sim/random.hpp"

namespace sb::sim {

NeedlePose needle_in_jaws(const Eigen::Isometry3d& T_world_tip, const NeedleGrip& grip) noexcept {
    const Eigen::Vector3d x_tip = T_world_tip.linear().col(0);
    const Eigen::Vector3d z_tip = T_world_tip.linear().col(2);
    const Eigen::Vector3d held = T_world_tip * Eigen::Vector3d(0.0, 0.0, grip.grip_depth_mm);
    // The held point is the top of the needle's circle (towards the pivot),
    // the arc symmetric about it; angle 0 (the swage) on the tool's -x side.
    const double half = 0.5 * grip.arc_rad;
    const Eigen::Vector3d e1 = -z_tip, e2 = x_tip;
    const Eigen::Vector3d x_n = std::cos(half) * e1 - std::sin(half) * e2;
    const Eigen::Vector3d y_n = std::sin(half) * e1 + std::cos(half) * e2;
    NeedlePose n;
    n.visible = true;
    n.radius_mm = grip.radius_mm;
    n.wire_radius_mm = grip.wire_radius_mm;
    n.arc_rad = grip.arc_rad;
    n.T_world_needle.linear().col(0) = x_n;
    n.T_world_needle.linear().col(1) = y_n;
    n.T_world_needle.linear().col(2) = x_n.cross(y_n);
    n.T_world_needle.translation() = held + grip.radius_mm * z_tip;
    return n;
}

Eigen::Isometry3d tip_for_swage(const Eigen::Vector3d& swage, const Eigen::Quaterniond& orientation,
                                const NeedleGrip& grip) noexcept {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = orientation.normalized().toRotationMatrix();
    const Eigen::Vector3d offset = needle_swage_point(needle_in_jaws(T, grip));
    T.translation() = swage - offset;
    return T;
}

Eigen::Quaterniond jaws_down_orientation(double lean_rad) noexcept {
    const double s = std::sin(lean_rad), c = std::cos(lean_rad);
    Eigen::Matrix3d R;
    R.col(0) = Eigen::Vector3d(1.0, 0.0, 0.0);
    R.col(1) = Eigen::Vector3d(0.0, -c, s);
    R.col(2) = Eigen::Vector3d(0.0, -s, -c); // jaws point down, the shaft leans back towards the robot
    return Eigen::Quaterniond(R);
}

Result<std::unique_ptr<SimRig>> SimRig::create(const SimRigConfig& config) {
    if (!(config.chunk_s > 0.0 && config.chunk_s <= 0.02))
        return fail(Errc::invalid_argument, "SimRig: chunk_s must be in (0, 0.02] s");
    if (!(config.exposure_sigma >= 0.0 && config.exposure_sigma < 0.3) || !(config.light_jitter >= 0.0))
        return fail(Errc::invalid_argument, "SimRig: exposure_sigma must be in [0, 0.3), light_jitter >= 0");
    std::unique_ptr<SimRig> rig(new SimRig(config));
    rig->thread_ = std::make_unique<ThreadPhysics>();
    if (auto c = rig->thread_->configure(config.thread, config.scene.phantom); !c) return Unexpected(c.error());
    auto arm = SimPsm::create(config.psm);
    if (!arm) return Unexpected(arm.error());
    rig->arm_ = std::move(*arm);
    if (config.with_renderer) {
        rig->scratch_ = std::make_unique<FrameSnapshot>();
        rig->renderer_ = std::make_unique<StereoRenderer>(config.camera);
        if (auto p = rig->renderer_->prepare(config.scene); !p) return Unexpected(p.error());
    }
    rig->now_ = config.psm.start;
    return rig;
}

Eigen::Vector3d SimRig::swage_now() const noexcept { return needle_swage_point(needle()); }

void SimRig::inject_needle_slip() noexcept {
    if (needle_slipped_) return;
    slipped_needle_ = needle();
    slipped_swage_ = needle_swage_point(slipped_needle_);
    needle_slipped_ = true;
}

Status SimRig::reset_thread(std::span<const Eigen::Vector3d> polyline, const ThreadResetOptions& options) noexcept {
    if (polyline.empty()) return fail(Errc::invalid_argument, "SimRig: empty thread polyline");
    // The needle end must be in the jaws: a layout made for another grip
    // would otherwise be yanked to the needle on the first step.
    if ((polyline.front() - swage_now()).norm() > 1.0)
        return fail(Errc::invalid_argument, "SimRig: the polyline does not start at the needle's swage point");
    return thread_->reset(polyline, options);
}

Status SimRig::advance_to(hal::Timestamp t) noexcept {
    if (!thread_->ready()) return fail(Errc::not_ready, "SimRig: reset_thread() first");
    if (t < now_) return fail(Errc::invalid_argument, "SimRig: time cannot go backwards");
    const auto chunk_ns = static_cast<std::int64_t>(std::llround(config_.chunk_s * 1e9));
    while (now_ < t) {
        const hal::Timestamp next = std::min(t, now_ + chunk_ns);
        if (auto a = arm_->advance(next); !a) return a;
        // A slipped needle stays where it slipped; the arm moves on without it.
        if (!needle_slipped_) slipped_swage_ = swage_now();
        if (auto s = thread_->step(static_cast<double>(next - now_) * 1e-9, slipped_swage_); !s) return s;
        now_ = next;
    }
    return {};
}

NeedlePose SimRig::needle() const noexcept {
    if (needle_slipped_) {
        // Drawn where it slipped, its swage at the thread's end.
        NeedlePose n = slipped_needle_;
        return n;
    }
    const hal::Pose p = arm_->true_pose();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = p.orientation.normalized().toRotationMatrix();
    T.translation() = p.position;
    return needle_in_jaws(T, config_.grip);
}

GripperPose SimRig::gripper() const noexcept {
    const hal::Pose p = arm_->true_pose();
    GripperPose g;
    g.visible = true;
    g.T_world_tip.linear() = p.orientation.normalized().toRotationMatrix();
    g.T_world_tip.translation() = p.position;
    g.jaw_angle_rad = std::max(arm_->true_jaw(), config_.jaw_closed_rad);
    return g;
}

Eigen::Vector3d SimRig::to_left_camera(const Eigen::Vector3d& world) const noexcept {
    return config_.camera.to_left(world);
}

Status SimRig::capture_frame(std::uint64_t frame_number, FrameSnapshot& out) const noexcept {
    if (!thread_->ready()) return fail(Errc::not_ready, "SimRig: reset_thread() first");
    const auto nodes = thread_->nodes();
    if (nodes.size() > out.thread_nodes.size())
        return fail(Errc::capacity_exceeded, "SimRig: more thread nodes than kMaxThreadNodes");
    out.time = now_;
    out.frame_number = frame_number;
    out.node_count = static_cast<int>(nodes.size());
    std::copy(nodes.begin(), nodes.end(), out.thread_nodes.begin());
    out.needle = needle();
    out.gripper = gripper();
    return {};
}

Status SimRig::render(const FrameSnapshot& frame, const RenderTargets& targets) noexcept {
    if (!renderer_) return fail(Errc::not_ready, "SimRig: built without a renderer");
    // Auto-exposure drifts slowly with time and flickers a little per frame;
    // the lamp wobbles. Drawn from (seed, frame) alone, so a frame looks the
    // same however the rig got there.
    const std::uint64_t frame_number = frame.frame_number;
    Rng rng(config_.seed ^ hash64(frame_number + 0x51D));
    const double t = static_cast<double>(frame.time.ns) * 1e-9;
    const double phase = static_cast<double>(hash64(config_.seed) % 6283) * 1e-3;
    const double drift = 0.7 * std::sin(2.0 * M_PI * t / 5.3 + phase) + 0.3 * std::clamp(rng.normal(), -3.0, 3.0);
    FrameState f;
    f.thread_nodes = frame.thread_nodes.data();
    f.node_count = frame.node_count;
    f.thread_radius_mm = 0.5 * config_.thread.diameter_mm;
    f.paint_seed = hash64(config_.seed ^ 0xC0A7);
    f.frame_seed = hash64(config_.seed) ^ frame_number;
    f.exposure_gain = 1.0 + config_.exposure_sigma * drift;
    f.light_jitter = config_.light_jitter * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    f.needle = frame.needle;
    f.gripper = frame.gripper;
    return renderer_->render(f, targets);
}

Status SimRig::render(std::uint64_t frame_number, const RenderTargets& targets) noexcept {
    if (!thread_->ready()) return fail(Errc::not_ready, "SimRig: reset_thread() first");
    if (!renderer_) return fail(Errc::not_ready, "SimRig: built without a renderer");
    if (auto c = capture_frame(frame_number, *scratch_); !c) return c;
    return render(*scratch_, targets);
}

hal::CameraInfo SimStereoCamera::info() const noexcept {
    const StereoCameraRig& c = rig_.config().camera;
    return hal::CameraInfo{c.width, c.height, PixelFormat::rgb8,
                           period_ns_ > 0 ? period_ns_ : static_cast<std::int64_t>(std::llround(c.frame_period_s * 1e9))};
}

Status SimStereoCamera::start() {
    running_ = true;
    next_frame_ = rig_.now();
    return {};
}

hal::FrameStatus grab_precondition(const hal::CameraInfo& ci, bool running, const ImageView& left,
                                   const ImageView& right) noexcept {
    if (!running) return hal::FrameStatus::device_fault;
    for (const ImageView* v : {&left, &right})
        if (v->empty() || v->width != ci.width || v->height != ci.height || v->format != ci.format)
            return hal::FrameStatus::corrupt;
    return hal::FrameStatus::ok;
}

hal::FrameMeta SimStereoCamera::grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept {
    hal::FrameMeta meta;
    const hal::CameraInfo ci = info();
    meta.status = grab_precondition(ci, running_, left, right);
    if (meta.status != hal::FrameStatus::ok) return meta;
    if (drop_next_ > 0) {
        // The lost frames' exposure times pass; nothing is delivered now.
        next_frame_ = next_frame_ + static_cast<std::int64_t>(drop_next_) * ci.nominal_period_ns;
        frame_number_ += drop_next_;
        meta.frames_dropped = drop_next_;
        meta.frame_number = frame_number_;
        drop_next_ = 0;
        meta.status = hal::FrameStatus::dropped;
        return meta;
    }
    if (next_frame_ > deadline) {
        meta.status = hal::FrameStatus::timeout;
        return meta;
    }
    meta.capture_time = next_frame_;
    meta.frame_number = frame_number_;
    if (!rig_.advance_to(next_frame_) || !rig_.render(frame_number_, RenderTargets{left, right, {}, {}, {}, {}})) {
        meta.status = hal::FrameStatus::device_fault;
        return meta;
    }
    ++frame_number_;
    next_frame_ = next_frame_ + ci.nominal_period_ns;
    meta.status = hal::FrameStatus::ok;
    return meta;
}

} // namespace sb::sim
