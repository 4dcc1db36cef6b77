#pragma once
// The scenario generator's scenes (issue 3): how each named scenario lays
// out the phantom, the thread and the gripper, moves the arm, and sorts its
// frames into the paper's tiers. `suturebox sim generate` writes what this
// produces as recorded sequences; tests and benchmarks use it directly.
//
//  tiers             single stereo frames, `frames` of them, cycling tier
//                    1, 2, 3, 4 (1: no self-intersection, reversed phantom;
//                    2: >= 1 self-intersection, reversed; 3: none, facing
//                    up; 4: >= 1, facing up). Each frame is its own scene.
//  tracking-noloop   the needle moves along a line across the image (world
//                    x) above the pad; no occlusion, no crossing.
//  tracking-oneloop  the needle moves on an ellipse above the pad; the
//                    needle side sweeps over the tail, so the thread
//                    crosses itself in the image.
//  tailshorten       the start of a trial: needle threaded through the
//                    wound and held by the gripper, 12-16 cm of excess
//                    thread on the insertion side, the tail placed at
//                    random but fully in view of both cameras; the arm
//                    holds still.
//  trial             a tail-shortening trial's scene (suturebox run): as
//                    tailshorten, drawn as a lab varies its trials (tail
//                    50-110 mm on the pad and over its edge, a loop in a
//                    third of them, the needle side 50-75 mm, lighting, and
//                    in a quarter of them the camera moved from its
//                    calibration by about 1 mm and 0.2 deg), with the
//                    arm's reach large enough for the pull; the arm holds
//                    still and disabled until the control box takes over.
//
// Every random choice comes from the seed (scene k of a seed from its own
// forked stream), so a seed names the same sequence bit for bit. A scene
// that misses its scenario's condition (a tier's crossing count, the tail
// in view, no crossing in a no-loop run) is drawn again, up to
// kMaxSceneAttempts times; the physics runs first without rendering to
// check, then again (identically) for the frames.
//
// Offline code: allocates freely (one SimRig per scene).
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/sim/sim_rig.hpp"

namespace sb::sim {

enum class ScenarioKind : std::uint8_t { tiers, tracking_noloop, tracking_oneloop, tailshorten, trial };

const char* to_string(ScenarioKind k) noexcept;
std::optional<ScenarioKind> parse_scenario_kind(std::string_view name) noexcept;

inline constexpr int kMaxSceneAttempts = 60;

struct ScenarioOptions {
    std::uint64_t seed = 1;
    int frames = 0;     ///< 0: the scenario's default (tiers 20, tracking 30, tailshorten 3)
    double fps = 0.0;   ///< recorded frames per second (tracking, tailshorten); 0: default 5
};

/// Ground truth of one generated frame.
struct ScenarioFrame {
    int index = 0;
    std::int64_t t_ns = 0;
    int tier = 0;                 ///< 1-4 from the phantom side and the crossings seen in the left image
    int crossings_left = 0;       ///< self-crossings of the projected centre line, left image
    PhantomSide side = PhantomSide::reversed;
    double tail_length = 0.0;     ///< mm
    bool wound_engaged = false;
    std::vector<Eigen::Vector3d> centre_line_camera; ///< left rectified camera frame, mm, head (needle) end first
    int scene_attempts = 1;       ///< draws it took to meet the scenario's condition
};

class ScenarioGenerator {
public:
    static Result<std::unique_ptr<ScenarioGenerator>> create(ScenarioKind kind, const ScenarioOptions& options);
    ~ScenarioGenerator();

    ScenarioKind kind() const noexcept { return kind_; }
    int frame_count() const noexcept { return frames_; }
    const StereoCameraRig& camera() const noexcept { return camera_; }

    /// Produces the next frame: renders it into the non-empty targets and
    /// fills `meta`. Errc::invalid_argument after the last frame.
    Status next(const RenderTargets& targets, ScenarioFrame& meta);

    /// Trial scenes: whether the current scene's rendering camera was moved
    /// from the calibration (camera()).
    bool camera_moved() const noexcept;

    /// The rig of the current scene (after the first next()).
    const SimRig* rig() const noexcept { return rig_.get(); }
    /// Hands the current scene's rig over (after the first next()), at the
    /// instant of the last frame produced, its arm's link open, so that a
    /// control loop can run on from there (`suturebox run`); next() fails
    /// afterwards. Null before the first next().
    std::unique_ptr<SimRig> take_rig() noexcept;

    struct Scene; ///< a drawn scene (internal)

private:
    ScenarioGenerator() = default;
    Status start_scene(int scene_index);

    ScenarioKind kind_ = ScenarioKind::tiers;
    ScenarioOptions options_;
    int frames_ = 0;
    int produced_ = 0;
    StereoCameraRig camera_ = default_camera_rig();
    std::unique_ptr<Scene> scene_;
    std::unique_ptr<SimRig> rig_;
    std::int64_t scene_t0_ns_ = 0; ///< rig time of the scene's first recorded frame
    int scene_attempts_ = 0;
    bool taken_ = false;
};

/// Tier of a frame: 1 + (facing up ? 2 : 0) + (crossings > 0 ? 1 : 0).
constexpr int tier_of(PhantomSide side, int crossings) noexcept {
    return 1 + (side == PhantomSide::facing_up ? 2 : 0) + (crossings > 0 ? 1 : 0);
}

} // namespace sb::sim
