#pragma once
// The simulated rig's stereo renderer: draws the rectified stereo pair a
// ZED Mini would deliver (visible light), the "UV light" pair of the same
// instant (the thread's fluorescent paint glowing in a dark scene, for
// self-supervised labels) and the exact ground-truth thread mask per
// camera (evaluation only). Plain C++/Eigen, no OpenCV.
//
// Life cycle (allocation happens in the constructor only):
//
//   sb::sim::StereoRenderer renderer(rig);          // allocates every buffer
//   renderer.prepare(scene);                        // static scene, once per scene
//   renderer.render(frame, targets);                // per frame, no heap
//
// prepare() renders what does not move (table cloth, phantom, their
// shading, glare and pre-blur) into per-camera background buffers.
// render() copies back only the tiles the previous frame drew on, draws the
// dynamic parts (thread, needle, gripper, their shadows), blurs the tiles
// it touched and applies the frame's exposure and sensor noise while
// writing the caller's images. Same scene + frame -> same bytes.
//
// Conventions: world frame and units of world.hpp (mm, z up, table z = 0);
// pixel (u, v) integer coordinates are pixel centres (OpenCV's convention).
#include <cstdint>
#include <memory>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/sim/world.hpp"

namespace sb::sim {

/// Most thread nodes one frame may carry (the polyline has one segment less).
inline constexpr int kMaxThreadNodes = 512;

/// Static per scene: what prepare() bakes into the background.
struct RenderScene {
    Phantom phantom;
    std::uint64_t appearance_seed = 1; ///< cloth folds, skin texture, incisions, glare spots
    /// Direction towards the (distant) lamp, world frame; need not be unit.
    /// The default comes from the robot's side (+y), high above, so its
    /// mirror reflection on the phantom falls into the camera's view.
    Eigen::Vector3d light_direction = Eigen::Vector3d(0.12, 0.42, 0.9);
};

/// The needle: a circular arc of wire in the needle frame's x-y plane,
/// centred at the frame's origin, from angle 0 (the swage end, where thread
/// node 0 is attached: see needle_swage_point()) to angle `arc_rad` (the
/// point), counter-clockwise about the frame's z.
struct NeedlePose {
    bool visible = false;
    Eigen::Isometry3d T_world_needle = Eigen::Isometry3d::Identity();
    double radius_mm = 9.0;
    double wire_radius_mm = 0.25;
    double arc_rad = 0.75 * M_PI; ///< 3/8 circle
};

inline Eigen::Vector3d needle_swage_point(const NeedlePose& n) noexcept {
    return n.T_world_needle * Eigen::Vector3d(n.radius_mm, 0.0, 0.0);
}

/// The gripper (a dVRK large needle driver): the tool-tip frame's origin is
/// the jaws' pivot, its +z runs along the closed jaws towards their tips,
/// the jaws open in the frame's y-z plane (each by jaw_angle/2 from +z) and
/// the tool shaft runs from the pivot along -z.
struct GripperPose {
    bool visible = false;
    Eigen::Isometry3d T_world_tip = Eigen::Isometry3d::Identity();
    double jaw_angle_rad = 0.0;
    double jaw_length_mm = 10.0;
    double shaft_radius_mm = 4.2;
    double shaft_length_mm = 160.0;
};

/// Per frame: everything that moves or changes between two frames.
struct FrameState {
    const Eigen::Vector3d* thread_nodes = nullptr; ///< world mm, node 0 at the needle
    int node_count = 0;                            ///< 0 (no thread) .. kMaxThreadNodes
    double thread_radius_mm = 0.35;
    std::uint64_t paint_seed = 7;   ///< the UV paint's coverage along the thread (per node index)
    std::uint64_t frame_seed = 0;   ///< sensor noise of this frame (use the frame number)
    double exposure_gain = 1.0;     ///< auto-exposure of this frame (about 0.8 .. 1.2)
    /// Added to the scene's light direction for the dynamic objects' shading
    /// and their shadows (the lamp wobbles a little; the baked background
    /// keeps the scene's light, its brightness follows exposure_gain).
    Eigen::Vector3d light_jitter = Eigen::Vector3d::Zero();
    NeedlePose needle;
    GripperPose gripper;
};

/// Where render() writes. A null (empty) view is skipped, so the camera
/// backend can render the visible pair only and the label collector the UV
/// pair only. rgb: PixelFormat::rgb8, mask: gray8 (255 = visible thread),
/// all of the rig's size.
struct RenderTargets {
    ImageView left;
    ImageView right;
    ImageView uv_left;
    ImageView uv_right;
    ImageView mask_left;
    ImageView mask_right;
    /// Optional ground truth for evaluation: width * height values (row
    /// stride = width), the index k of the thread segment (nodes k, k+1)
    /// seen at each pixel where the mask is set, kNoSegment elsewhere.
    std::uint16_t* segment_left = nullptr;
    std::uint16_t* segment_right = nullptr;
};

inline constexpr std::uint16_t kNoSegment = 0xFFFF;

class StereoRenderer {
public:
    /// Allocates every buffer the renderer needs (a few tens of MB).
    explicit StereoRenderer(const StereoCameraRig& rig);
    ~StereoRenderer();
    StereoRenderer(const StereoRenderer&) = delete;
    StereoRenderer& operator=(const StereoRenderer&) = delete;

    /// Renders the static scene into the background buffers. Not cycle code
    /// (about a hundred ms) but allocation-free too. Errors: invalid_argument
    /// for a degenerate phantom or light direction.
    Status prepare(const RenderScene& scene) noexcept;

    /// Renders one frame into the non-empty targets. Errors: not_ready
    /// before prepare(); invalid_argument for a target of the wrong size or
    /// format, a null node pointer with node_count > 0, non-finite input or
    /// a non-positive radius; capacity_exceeded for more than
    /// kMaxThreadNodes nodes. On error no target is written.
    Status render(const FrameState& frame, const RenderTargets& targets) noexcept;

    const StereoCameraRig& rig() const noexcept;
    /// Unit direction towards the lamp that render() uses for this frame.
    Eigen::Vector3d frame_light_direction(const FrameState& frame) const noexcept;

    struct Impl;

private:
    std::unique_ptr<Impl> impl_;
};

} // namespace sb::sim
