// The named scenarios of the generator; see scenarios.hpp.
#include "suturebox/sim/scenarios.hpp"

#include <algorithm>
#include <cmath>

#include "suturebox/sim/scenario_layout.hpp"

namespace sb::sim {

const char* to_string(ScenarioKind k) noexcept {
    switch (k) {
        case ScenarioKind::tiers: return "tiers";
        case ScenarioKind::tracking_noloop: return "tracking-noloop";
        case ScenarioKind::tracking_oneloop: return "tracking-oneloop";
        case ScenarioKind::tailshorten: return "tailshorten";
        case ScenarioKind::trial: return "trial";
    }
    return "?";
}

std::optional<ScenarioKind> parse_scenario_kind(std::string_view name) noexcept {
    for (ScenarioKind k : {ScenarioKind::tiers, ScenarioKind::tracking_noloop, ScenarioKind::tracking_oneloop,
                           ScenarioKind::tailshorten, ScenarioKind::trial})
        if (name == to_string(k)) return k;
    return std::nullopt;
}

namespace {

constexpr double kThreadSpacing = 1.0;   // of the layout polyline (the physics resamples at its own)
constexpr double kInViewMargin = 8.0;    // px: the whole thread this far inside both images
constexpr std::int64_t kHostPeriodNs = 10'000'000; // the scripted host talks to the arm at 100 Hz

enum class Motion { hold, line, ellipse };

} // namespace

/// One drawn scene: the rig's configuration, the initial thread, and the
/// script the host follows.
struct ScenarioGenerator::Scene {
    SimRigConfig rig;
    std::vector<Eigen::Vector3d> polyline;
    Motion motion = Motion::hold;
    // Needle (swage) path; the tool keeps its orientation, so the tip path
    // is this one shifted by a constant.
    Eigen::Vector3d path_a = Eigen::Vector3d::Zero(); ///< line start, or ellipse centre
    Eigen::Vector3d path_b = Eigen::Vector3d::Zero(); ///< line end, or ellipse semi-axes (x, y, 0)
    double speed_mm_s = 10.0;
    double settle_s = 1.5; ///< before the first recorded frame (arm power-up and the thread coming to rest)
    int tier_wanted = 0;   ///< tiers scenario: the tier this scene must be
    bool camera_moved = false; ///< trial: the rendering camera differs from the calibration
};

namespace {

using Scene = ScenarioGenerator::Scene;

/// Swage position along the scripted path, `t` seconds after motion start.
Eigen::Vector3d path_point(const Scene& s, double t) {
    switch (s.motion) {
        case Motion::hold: return s.path_a;
        case Motion::line: {
            // Out and back along the segment, at constant speed.
            const double len = (s.path_b - s.path_a).norm();
            const double d = std::fmod(s.speed_mm_s * std::max(t, 0.0), 2.0 * len);
            const double u = d <= len ? d / len : 2.0 - d / len;
            return s.path_a + u * (s.path_b - s.path_a);
        }
        case Motion::ellipse: {
            const double ax = s.path_b.x(), ay = s.path_b.y();
            const double circumference = M_PI * (3.0 * (ax + ay) - std::sqrt((3.0 * ax + ay) * (ax + 3.0 * ay)));
            const double phi = 2.0 * M_PI * s.speed_mm_s * std::max(t, 0.0) / circumference;
            return s.path_a + Eigen::Vector3d(ax * std::cos(phi), ay * std::sin(phi), 0.0);
        }
    }
    return s.path_a;
}

Eigen::Vector3d path_start(const Scene& s) { return path_point(s, 0.0); }

/// Tier a scene of the tiers scenario must reach (cycling 1, 2, 3, 4).
int tier_for_scene(int index) { return 1 + index % 4; }

/// Draws a scene of `kind` (for tiers: of tier `tier`) from `rng`.
Scene draw_scene(ScenarioKind kind, int tier, const StereoCameraRig& camera, Rng& rng) {
    Scene s;
    s.tier_wanted = tier;
    s.rig.camera = camera;
    s.rig.seed = rng.next_u64();
    Phantom& pad = s.rig.scene.phantom;
    pad.side = (kind == ScenarioKind::tiers && tier >= 3) ? PhantomSide::facing_up : PhantomSide::reversed;
    pad.centre = Eigen::Vector2d(rng.uniform(-8.0, 8.0), rng.uniform(-5.0, 8.0));
    pad.yaw = rng.uniform(-0.3, 0.3);
    pad.thickness = rng.uniform(10.0, 14.0);
    pad.wound_local = Eigen::Vector2d(rng.uniform(-30.0, 30.0), rng.uniform(-15.0, 15.0));
    s.rig.scene.appearance_seed = rng.next_u64();
    // The lamp stays on the robot's side, high; it wanders a little per scene.
    s.rig.scene.light_direction = Eigen::Vector3d(rng.uniform(-0.25, 0.25), rng.uniform(0.3, 0.55), 0.9);

    ThreadParams& tp = s.rig.thread;
    tp.diameter_mm = rng.uniform(0.35, 0.40);
    const Eigen::Vector3d wound = pad.wound_world() + Eigen::Vector3d(0.0, 0.0, 0.5 * tp.diameter_mm);

    const Eigen::Quaterniond orientation = jaws_down_orientation(rng.uniform(0.2, 0.5));
    TailShape tail;
    tail.heading = rng.uniform(-M_PI, M_PI);
    tail.curvature = rng.uniform(-0.01, 0.01);
    tail.curvature_noise = 0.004;
    double needle_side = 0.0;

    switch (kind) {
        case ScenarioKind::tiers: {
            const double phi = rng.uniform(-M_PI, M_PI), reach = rng.uniform(0.0, 25.0);
            s.path_a = wound + Eigen::Vector3d(reach * std::cos(phi), reach * std::sin(phi), rng.uniform(25.0, 60.0));
            needle_side = (s.path_a - wound).norm() + rng.uniform(5.0, 50.0);
            tail.length = rng.uniform(70.0, 180.0);
            if (tier == 2 || tier == 4) {
                tail.loop_radius = rng.uniform(6.0, 12.0);
                tail.loop_turn_rad = rng.uniform(2.15, 2.5) * M_PI;
                tail.loop_at = rng.uniform(5.0, std::max(6.0, tail.length - tail.loop_turn_rad * tail.loop_radius - 10.0));
                tail.loop_sign = rng.chance(0.5) ? 1.0 : -1.0;
            }
            break;
        }
        case ScenarioKind::tracking_noloop:
        case ScenarioKind::tracking_oneloop: {
            // The tail lies towards the camera (image bottom), the needle
            // side rises from the wound (image up): apart, until the
            // ellipse brings the needle over the tail.
            tail.heading = -0.5 * M_PI + rng.uniform(-0.4, 0.4);
            tail.curvature_noise = 0.002;
            tail.length = rng.uniform(60.0, 120.0);
            s.settle_s = 3.0; // power-up and first homing: 2.5 s
            s.speed_mm_s = kind == ScenarioKind::tracking_noloop ? 10.0 : 20.0;
            const double height = rng.uniform(45.0, 60.0);
            if (kind == ScenarioKind::tracking_noloop) {
                s.motion = Motion::line;
                const double half = rng.uniform(25.0, 35.0), back = rng.uniform(10.0, 20.0);
                s.path_a = wound + Eigen::Vector3d(-half, back, height);
                s.path_b = wound + Eigen::Vector3d(half, back, height);
                needle_side = std::max((s.path_a - wound).norm(), (s.path_b - wound).norm()) + rng.uniform(8.0, 15.0);
            } else {
                s.motion = Motion::ellipse;
                s.path_a = wound + Eigen::Vector3d(0.0, rng.uniform(0.0, 8.0), height);
                s.path_b = Eigen::Vector3d(rng.uniform(28.0, 36.0), rng.uniform(22.0, 30.0), 0.0);
                needle_side = std::hypot(std::max(s.path_b.x(), s.path_b.y()) + 8.0, height) + rng.uniform(10.0, 18.0);
            }
            break;
        }
        case ScenarioKind::tailshorten: {
            s.path_a = wound + Eigen::Vector3d(rng.uniform(-25.0, 25.0), rng.uniform(5.0, 30.0), rng.uniform(35.0, 60.0));
            needle_side = rng.uniform(120.0, 160.0); // the excess on the insertion side
            tail.length = rng.uniform(40.0, 150.0);
            break;
        }
        case ScenarioKind::trial: {
            // The gripper holds the needle close above the wound (the paper:
            // "the robot grasps the needle close to the wound"); one
            // horizontal stroke must be able to pull the tail to 3 cm with
            // the needle still in view, which bounds the tail and the
            // needle side together.
            s.path_a = wound + Eigen::Vector3d(rng.uniform(-20.0, 20.0), rng.uniform(5.0, 25.0), rng.uniform(35.0, 55.0));
            needle_side = (s.path_a - wound).norm() + rng.uniform(10.0, 25.0);
            tail.length = rng.uniform(50.0, 100.0);
            if (rng.chance(1.0 / 3.0)) {
                tail.loop_radius = rng.uniform(6.0, 12.0);
                tail.loop_turn_rad = rng.uniform(2.15, 2.5) * M_PI;
                tail.loop_at = rng.uniform(5.0, std::max(6.0, tail.length - tail.loop_turn_rad * tail.loop_radius - 10.0));
                tail.loop_sign = rng.chance(0.5) ? 1.0 : -1.0;
            }
            // The reach of a PSM over the pad (the default box is the
            // scripted scenes' smaller one).
            s.rig.psm.workspace.min = Eigen::Vector3d(-160.0, -110.0, 3.0);
            s.rig.psm.workspace.max = Eigen::Vector3d(160.0, 110.0, 170.0);
            if (rng.chance(0.25)) {
                // The camera knocked slightly since its calibration: the
                // renderer uses the moved camera, the calibration (camera())
                // stays the nominal one.
                Eigen::Vector3d axis(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                if (axis.norm() < 1e-3) axis = Eigen::Vector3d::UnitX();
                Eigen::Vector3d shift(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                if (shift.norm() < 1e-3) shift = Eigen::Vector3d::UnitY();
                const double angle = 0.2 * M_PI / 180.0;
                s.rig.camera.T_world_left = s.rig.camera.T_world_left *
                                            Eigen::AngleAxisd(angle, axis.normalized()) *
                                            Eigen::Translation3d(shift.normalized() * 1.0);
                s.camera_moved = true;
            }
            break;
        }
    }
    tp.length_mm = needle_side + tail.length;

    // The gripper holds the needle so that its swage end is at the path's start.
    const Eigen::Vector3d swage = path_start(s);
    const Eigen::Isometry3d tip = tip_for_swage(swage, orientation, s.rig.grip);
    s.rig.psm.home_position = tip.translation();
    s.rig.psm.home_orientation = orientation;
    s.rig.psm.home_jaw_rad = s.rig.jaw_closed_rad;
    s.rig.psm.seed = rng.next_u64();

    // The excess of the needle side hangs sideways and down.
    const Eigen::Vector3d along = (wound - swage).normalized();
    Eigen::Vector3d side = along.cross(Eigen::Vector3d::UnitZ());
    if (side.norm() < 1e-6) side = Eigen::Vector3d::UnitX();
    side = side.normalized() * (rng.chance(0.5) ? 1.0 : -1.0) + Eigen::Vector3d(0.0, 0.0, -0.6);
    s.polyline = layout_needle_side(pad, swage, wound, needle_side, side, 0.5 * tp.diameter_mm + 0.3, kThreadSpacing);
    TailShape laid = tail;
    laid.length += 5.0; // the physics lays nodes on chords: a little spare polyline
    const auto tail_pts = layout_tail(pad, wound, laid, kThreadSpacing, rng);
    s.polyline.insert(s.polyline.end(), tail_pts.begin() + 1, tail_pts.end());
    return s;
}

/// The scripted host: talks to the arm through its RobotLink interface
/// only, as the rig's control loop will: poll, heartbeat, enable once,
/// then stream the path.
class ScriptedHost {
public:
    explicit ScriptedHost(const Scene& scene) : scene_(scene) {}

    Status start(SimRig& rig) {
        if (auto o = rig.arm().open(); !o) return o;
        rig.arm().poll(rig.now());
        return scene_.motion == Motion::hold ? Status{} : rig.arm().enable();
    }

    /// Runs rig and host to `t`, the host acting every kHostPeriodNs.
    Status run_to(SimRig& rig, std::int64_t t_ns, std::int64_t motion_start_ns) {
        while (rig.now().ns < t_ns) {
            const hal::Timestamp next{std::min(t_ns, (rig.now().ns / kHostPeriodNs + 1) * kHostPeriodNs)};
            if (auto a = rig.advance_to(next); !a) return a;
            const hal::LinkState st = rig.arm().poll(next);
            if (scene_.motion == Motion::hold) continue;
            if (auto h = rig.arm().heartbeat(next); !h) return h;
            if (st.operating_state != hal::OperatingState::enabled || st.is_busy) continue;
            const double t = static_cast<double>(next.ns - motion_start_ns) * 1e-9;
            const Eigen::Vector3d swage = path_point(scene_, t);
            const Eigen::Isometry3d tip = tip_for_swage(swage, scene_.rig.psm.home_orientation, scene_.rig.grip);
            hal::Pose goal;
            goal.position = tip.translation();
            goal.orientation = scene_.rig.psm.home_orientation;
            if (auto s = rig.arm().servo_cp(goal); !s) return s;
        }
        return {};
    }

private:
    const Scene& scene_;
};

/// Ground truth of the rig's current instant.
void fill_frame(const SimRig& rig, const StereoCameraRig& camera, ScenarioFrame& f) {
    const auto nodes = rig.thread().nodes();
    std::vector<Eigen::Vector3d> world(nodes.begin(), nodes.end());
    f.crossings_left = count_self_crossings(project_polyline(camera, 0, world));
    f.side = rig.phantom().side;
    f.tier = tier_of(f.side, f.crossings_left);
    f.tail_length = rig.thread().tail_length();
    f.wound_engaged = rig.thread().wound_engaged();
    f.centre_line_camera.clear();
    for (const auto& p : world) f.centre_line_camera.push_back(rig.to_left_camera(p));
}

struct SceneCheck {
    bool in_view = true;
    int min_crossings_left = 1 << 30;
    int max_crossings_left = 0;
    int max_crossings_right = 0;
    bool wound_engaged = true;
};

/// Frame times of a scene, relative to the rig's start.
std::int64_t frame_time_ns(const Scene& s, int k, double fps) {
    return static_cast<std::int64_t>(std::llround((s.settle_s + k / fps) * 1e9));
}

Result<std::unique_ptr<SimRig>> build_rig(const Scene& s, bool with_renderer) {
    SimRigConfig cfg = s.rig;
    cfg.with_renderer = with_renderer;
    auto rig = SimRig::create(cfg);
    if (!rig) return rig;
    if (auto r = (*rig)->reset_thread(s.polyline); !r) return Unexpected(r.error());
    return rig;
}

/// Runs the scene without rendering and measures what its condition needs.
Result<SceneCheck> check_scene(const Scene& s, int frames, double fps) {
    auto rig = build_rig(s, false);
    if (!rig) return Unexpected(rig.error());
    ScriptedHost host(s);
    if (auto st = host.start(**rig); !st) return Unexpected(st.error());
    SceneCheck c;
    const StereoCameraRig& cam = s.rig.camera;
    for (int k = 0; k < frames; ++k) {
        if (auto r = host.run_to(**rig, frame_time_ns(s, k, fps), frame_time_ns(s, 0, fps)); !r)
            return Unexpected(r.error());
        const auto nodes = (*rig)->thread().nodes();
        const std::vector<Eigen::Vector3d> world(nodes.begin(), nodes.end());
        c.in_view = c.in_view && in_view_of_both(cam, world, kInViewMargin);
        const int left = count_self_crossings(project_polyline(cam, 0, world));
        const int right = count_self_crossings(project_polyline(cam, 1, world));
        c.min_crossings_left = std::min(c.min_crossings_left, left);
        c.max_crossings_left = std::max(c.max_crossings_left, left);
        c.max_crossings_right = std::max(c.max_crossings_right, right);
        c.wound_engaged = c.wound_engaged && (*rig)->thread().wound_engaged();
    }
    return c;
}

bool meets_condition(ScenarioKind kind, const Scene& s, const SceneCheck& c) {
    if (!c.in_view || !c.wound_engaged) return false;
    switch (kind) {
        case ScenarioKind::tiers:
            return (s.tier_wanted == 2 || s.tier_wanted == 4) ? c.min_crossings_left >= 1
                                                              : c.max_crossings_left == 0 && c.max_crossings_right == 0;
        case ScenarioKind::tracking_noloop: return c.max_crossings_left == 0 && c.max_crossings_right == 0;
        case ScenarioKind::tracking_oneloop: return c.max_crossings_left >= 1;
        case ScenarioKind::tailshorten:
        case ScenarioKind::trial: return true;
    }
    return false;
}

} // namespace

ScenarioGenerator::~ScenarioGenerator() = default;

Result<std::unique_ptr<ScenarioGenerator>> ScenarioGenerator::create(ScenarioKind kind,
                                                                     const ScenarioOptions& options) {
    if (options.frames < 0 || options.frames > 100000)
        return fail(Errc::invalid_argument, "scenario: frames must be in [0, 100000] (0: the default)");
    // Not below 0.1: a tiny rate overflowed the frame times' int64 nanoseconds.
    if (!(options.fps == 0.0 || (options.fps >= 0.1 && options.fps <= 60.0)))
        return fail(Errc::invalid_argument, "scenario: fps must be 0 (the default) or in [0.1, 60]");
    std::unique_ptr<ScenarioGenerator> g(new ScenarioGenerator());
    g->kind_ = kind;
    g->options_ = options;
    if (g->options_.fps == 0.0) g->options_.fps = 5.0;
    const int default_frames = kind == ScenarioKind::tiers                                        ? 20
                               : kind == ScenarioKind::tailshorten || kind == ScenarioKind::trial ? 3
                                                                                                  : 30;
    g->frames_ = options.frames > 0 ? options.frames : default_frames;
    return g;
}

Status ScenarioGenerator::start_scene(int scene_index) {
    Rng base(options_.seed);
    Rng rng = base.fork(static_cast<std::uint64_t>(scene_index) + 1);
    const int tier = kind_ == ScenarioKind::tiers ? tier_for_scene(scene_index) : 0;
    // A tiers scene is one frame; the others record all their frames from one scene.
    const int frames = kind_ == ScenarioKind::tiers ? 1 : frames_;
    for (int attempt = 1; attempt <= kMaxSceneAttempts; ++attempt) {
        Rng draw = rng.fork(static_cast<std::uint64_t>(attempt));
        auto scene = std::make_unique<Scene>(draw_scene(kind_, tier, camera_, draw));
        auto check = check_scene(*scene, frames, options_.fps);
        // A draw the physics or the arm refuses (e.g. a gripper outside the
        // workspace) is just another miss.
        if (!check || !meets_condition(kind_, *scene, *check)) continue;
        auto rig = build_rig(*scene, true);
        if (!rig) return Unexpected(rig.error());
        scene_ = std::move(scene);
        rig_ = std::move(*rig);
        scene_attempts_ = attempt;
        return {};
    }
    return fail(Errc::not_converged, "scenario: no scene met the scenario's condition in kMaxSceneAttempts draws");
}

bool ScenarioGenerator::camera_moved() const noexcept { return scene_ && scene_->camera_moved; }

std::unique_ptr<SimRig> ScenarioGenerator::take_rig() noexcept {
    if (rig_) taken_ = true;
    return std::move(rig_);
}

Status ScenarioGenerator::next(const RenderTargets& targets, ScenarioFrame& meta) {
    if (taken_) return fail(Errc::invalid_argument, "scenario: the rig was handed over (take_rig)");
    if (produced_ >= frames_) return fail(Errc::invalid_argument, "scenario: no frames left");
    const bool per_frame_scene = kind_ == ScenarioKind::tiers;
    const int k = per_frame_scene ? 0 : produced_;
    if (per_frame_scene || produced_ == 0) {
        if (auto s = start_scene(per_frame_scene ? produced_ : 0); !s) return s;
        ScriptedHost host(*scene_);
        if (auto st = host.start(*rig_); !st) return st;
    }
    ScriptedHost host(*scene_);
    if (auto r = host.run_to(*rig_, frame_time_ns(*scene_, k, options_.fps), frame_time_ns(*scene_, 0, options_.fps)); !r)
        return r;
    if (auto r = rig_->render(static_cast<std::uint64_t>(produced_), targets); !r) return r;
    meta = ScenarioFrame{};
    meta.index = produced_;
    // Each tiers frame is its own scene; their time stamps only keep order.
    meta.t_ns = per_frame_scene ? static_cast<std::int64_t>(produced_) * 200'000'000 : rig_->now().ns;
    fill_frame(*rig_, camera_, meta);
    meta.scene_attempts = scene_attempts_;
    ++produced_;
    return {};
}

} // namespace sb::sim
