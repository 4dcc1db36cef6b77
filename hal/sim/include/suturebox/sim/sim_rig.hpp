#pragma once
// SimRig: the simulated rig in one object — the thread physics, the
// simulated PSM holding the needle, and the stereo renderer — stepped
// together on one simulated time line, plus the StereoCamera backend that
// delivers its frames through the camera HAL.
//
// One instant of the world:
//   arm (SimPsm, behind RobotLink)  --true tool-tip pose-->  needle in the jaws
//   needle swage point              --anchor-->              thread node 0 (ThreadPhysics)
//   thread nodes + needle + gripper --FrameState-->          StereoRenderer
//
// advance_to(t) runs the arm's controller and the physics in lockstep
// chunks of `chunk_s`: at the end of each chunk the thread's needle end is
// where the needle held by the arm's *true* pose puts it. The host only
// ever talks to the arm through its RobotLink interface (arm()).
//
// Allocation happens in create() only; advance_to() and render() are
// allocation-free and deterministic (same config -> same bytes).
#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/sim/sim_psm.hpp"
#include "suturebox/sim/stereo_renderer.hpp"
#include "suturebox/sim/thread_physics.hpp"
#include "suturebox/sim/world.hpp"

namespace sb::sim {

/// How the needle sits in the jaws: the jaws hold the needle's arc at its
/// middle, `grip_depth_mm` from the jaw pivot along the jaws, the needle's
/// plane spanned by the jaw axis and the tool frame's x (the wire crosses
/// the jaws at a right angle, as a needle driver holds it).
struct NeedleGrip {
    double grip_depth_mm = 6.0;
    double radius_mm = 9.0;
    double wire_radius_mm = 0.25;
    double arc_rad = 0.75 * M_PI;
};

/// Needle pose for a tool-tip pose (see NeedleGrip).
NeedlePose needle_in_jaws(const Eigen::Isometry3d& T_world_tip, const NeedleGrip& grip) noexcept;

/// The tool-tip pose that puts the needle's swage end (thread node 0) at
/// `swage` with the tool frame's orientation `orientation`.
Eigen::Isometry3d tip_for_swage(const Eigen::Vector3d& swage, const Eigen::Quaterniond& orientation,
                                const NeedleGrip& grip) noexcept;

/// A tool orientation pointing the jaws down, the shaft leaning back
/// towards the robot (+y) by `lean_rad`.
Eigen::Quaterniond jaws_down_orientation(double lean_rad = 0.35) noexcept;

/// One instant of the world as the camera sees it, by value: what render()
/// needs of the moving parts, so that a frame can be captured under a lock
/// in a few microseconds and rendered (tens of ms) after the lock is let go,
/// while the world moves on.
struct FrameSnapshot {
    hal::Timestamp time{};          ///< the rig's time of the instant
    std::uint64_t frame_number = 0; ///< seeds the sensor noise and the exposure
    int node_count = 0;             ///< of thread_nodes in use
    std::array<Eigen::Vector3d, kMaxThreadNodes> thread_nodes; ///< world mm, node 0 at the needle
    NeedlePose needle;
    GripperPose gripper;
};

struct SimRigConfig {
    StereoCameraRig camera = default_camera_rig();
    RenderScene scene;        ///< includes the phantom
    ThreadParams thread;
    PsmConfig psm;            ///< home_position/orientation: where the gripper starts
    NeedleGrip grip;
    double jaw_closed_rad = 0.05;   ///< jaws closed on the needle wire
    double chunk_s = 0.002;         ///< arm/physics lockstep chunk
    std::uint64_t seed = 1;         ///< exposure and lamp drift of the frames
    double exposure_sigma = 0.06;   ///< spread of the per-frame exposure gain around 1
    double light_jitter = 0.03;     ///< lamp wobble (added to the light direction)
    /// false: no renderer (physics and arm only; render() fails) for runs
    /// that only check a scene, without the renderer's tens of MB and its
    /// prepare().
    bool with_renderer = true;
};

class SimRig {
public:
    /// Builds everything (the only allocation) and bakes the static scene.
    /// The thread is laid by reset_thread(); until then advance_to() fails.
    static Result<std::unique_ptr<SimRig>> create(const SimRigConfig& config);

    /// Lays the thread along `polyline` (needle end first; see
    /// ThreadPhysics::reset). Node 0 is moved to the needle's swage point of
    /// the arm's current true pose first, so the gripper holds the thread.
    Status reset_thread(std::span<const Eigen::Vector3d> polyline, const ThreadResetOptions& options = {}) noexcept;

    /// Runs arm and physics to `t` (>= now()).
    Status advance_to(hal::Timestamp t) noexcept;
    hal::Timestamp now() const noexcept { return now_; }

    /// Renders the current instant into the non-empty targets, as frame
    /// number `frame_number` (it seeds the sensor noise and the exposure):
    /// capture_frame() then render(snapshot).
    Status render(std::uint64_t frame_number, const RenderTargets& targets) noexcept;

    /// The current instant as frame `frame_number`, copied into `out`
    /// (bounded: at most kMaxThreadNodes nodes; no allocation). Reads the
    /// arm and the thread: hold whatever guards them against the world's
    /// stepping.
    Status capture_frame(std::uint64_t frame_number, FrameSnapshot& out) const noexcept;
    /// Renders a captured instant. Reads only the snapshot, the fixed
    /// configuration and the renderer, never the moving world, so it needs
    /// no lock against advance_to(); the renderer itself is single-threaded
    /// (one caller at a time).
    Status render(const FrameSnapshot& frame, const RenderTargets& targets) noexcept;

    SimPsm& arm() noexcept { return *arm_; }
    const SimPsm& arm() const noexcept { return *arm_; }
    const ThreadPhysics& thread() const noexcept { return *thread_; }
    /// Null when built without one (SimRigConfig::with_renderer).
    StereoRenderer* renderer() noexcept { return renderer_.get(); }
    const SimRigConfig& config() const noexcept { return config_; }
    const Phantom& phantom() const noexcept { return config_.scene.phantom; }

    /// Fault injection: the needle slips out of the jaws now and stays
    /// where it was (with the thread's needle end), the arm moves on
    /// without it.
    void inject_needle_slip() noexcept;
    bool needle_slipped() const noexcept { return needle_slipped_; }

    /// Ground truth of the current instant.
    NeedlePose needle() const noexcept;
    GripperPose gripper() const noexcept;
    /// Thread centre line in the left rectified camera frame (mm), head first.
    Eigen::Vector3d to_left_camera(const Eigen::Vector3d& world) const noexcept;

private:
    explicit SimRig(const SimRigConfig& config) : config_(config) {}
    Eigen::Vector3d swage_now() const noexcept;

    SimRigConfig config_;
    std::unique_ptr<ThreadPhysics> thread_;
    std::unique_ptr<SimPsm> arm_;
    std::unique_ptr<StereoRenderer> renderer_;
    hal::Timestamp now_{};
    std::unique_ptr<FrameSnapshot> scratch_; ///< render(frame_number, ...)'s capture
    bool needle_slipped_ = false;
    NeedlePose slipped_needle_{};
    Eigen::Vector3d slipped_swage_ = Eigen::Vector3d::Zero();
};

/// What a simulated camera's grab into `left` and `right` fails with
/// before anything else (ok: go on): device_fault when it is not running,
/// corrupt when a target is not of its size and format.
hal::FrameStatus grab_precondition(const hal::CameraInfo& ci, bool running, const ImageView& left,
                                   const ImageView& right) noexcept;

/// The simulated rig's camera behind the StereoCamera HAL: every grab
/// advances the rig to the next frame time (period from the camera rig)
/// and renders the visible pair. A frame due after the deadline is a
/// timeout (the rig is not advanced), as a real camera that has not
/// delivered yet.
class SimStereoCamera final : public hal::StereoCamera {
public:
    /// `period_ns` > 0 runs the camera at that frame period instead of the
    /// camera rig's (as a real camera is set to a frame rate), e.g. a whole
    /// number of the control loop's ticks.
    explicit SimStereoCamera(SimRig& rig, std::int64_t period_ns = 0) noexcept : rig_(rig), period_ns_(period_ns) {}
    hal::CameraInfo info() const noexcept override;
    Status start() override;
    void stop() noexcept override { running_ = false; }
    hal::FrameMeta grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept override;

    /// Fault injection: the next `count` frames are lost in the "USB link"
    /// (the grab after them reports frames_dropped and status dropped).
    void inject_drop_next(std::uint32_t count) noexcept { drop_next_ = count; }

private:
    SimRig& rig_;
    std::int64_t period_ns_ = 0;
    bool running_ = false;
    std::uint64_t frame_number_ = 0;
    hal::Timestamp next_frame_{};
    std::uint32_t drop_next_ = 0;
};

} // namespace sb::sim
