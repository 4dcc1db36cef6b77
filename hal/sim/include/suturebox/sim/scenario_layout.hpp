#pragma once
// Geometry the scenario generator needs before and after the physics runs:
// initial thread layouts (a needle side hanging from the gripper to the
// wound, a tail lying on the pad in a random curve), the projection of the
// centre line into the simulated cameras, and the two checks that sort a
// generated scene into the paper's tiers: does the thread cross itself in
// the image, and is all of it in view of both cameras.
//
// Start-up / offline code: it allocates (std::vector) and is never called
// from a cycle.
#include <vector>

#include <Eigen/Core>

#include "suturebox/sim/random.hpp"
#include "suturebox/sim/world.hpp"

namespace sb::sim {

/// Pixel position of a world point in camera `cam` (0 left, 1 right) of the
/// rectified rig; `depth` (mm along the optical axis) when asked for.
Eigen::Vector2d project_to_image(const StereoCameraRig& rig, int cam, const Eigen::Vector3d& world,
                                 double* depth = nullptr) noexcept;

/// Projects a polyline (world) into camera `cam`.
std::vector<Eigen::Vector2d> project_polyline(const StereoCameraRig& rig, int cam,
                                              const std::vector<Eigen::Vector3d>& world);

/// True when every point lies in front of both cameras and at least
/// `margin_px` inside both images.
bool in_view_of_both(const StereoCameraRig& rig, const std::vector<Eigen::Vector3d>& world, double margin_px);

/// Number of places where the image polyline crosses itself: pairs of
/// segments that intersect (half-open, so a crossing at a vertex counts once), ignoring pairs fewer than `min_gap`
/// segments apart (neighbours always touch).
int count_self_crossings(const std::vector<Eigen::Vector2d>& px, int min_gap = 3);

/// Total length of a polyline.
double polyline_length(const std::vector<Eigen::Vector3d>& pts) noexcept;

/// Resamples a polyline at exactly `spacing` along its length (the last
/// segment may be shorter); keeps the first and last points.
std::vector<Eigen::Vector3d> resample_polyline(const std::vector<Eigen::Vector3d>& pts, double spacing);

/// The needle side at rest-ish: from the needle end `anchor` to the wound,
/// `length` mm long (>= the straight distance), the excess hanging as a
/// bulge towards `sag_direction` (normalised internally) and kept
/// `clearance` above the supporting surface. Ordered needle end first.
std::vector<Eigen::Vector3d> layout_needle_side(const Phantom& phantom, const Eigen::Vector3d& anchor,
                                                const Eigen::Vector3d& wound, double length,
                                                const Eigen::Vector3d& sag_direction, double clearance,
                                                double spacing);

/// Shape parameters of a tail laid on the surfaces.
struct TailShape {
    double length = 100.0;       ///< mm
    double heading = 0.0;        ///< rad, initial direction in the x-y plane
    double curvature = 0.0;      ///< 1/mm, mean turning rate
    double curvature_noise = 0.0; ///< 1/mm per sqrt(mm): random walk of the turning rate
    double lift_start = 0.5;     ///< mm above the surface at the wound
    double lift_per_mm = 0.02;   ///< later parts lie higher, so where the tail crosses itself it falls onto itself
    double max_lift = 6.0;
    /// One loop (a curl that makes the tail cross itself): from `loop_at`
    /// mm along the tail, over loop_turn_rad * loop_radius mm, the heading
    /// turns by loop_turn_rad more (towards +z for loop_sign > 0), fastest in
    /// the middle. loop_turn_rad = 0: no loop.
    double loop_at = 0.0;
    double loop_radius = 10.0;
    double loop_turn_rad = 0.0;
    double loop_sign = 1.0;
};

/// A tail from the wound on the pad's top outwards, following the surface
/// (pad top inside the footprint, table outside), ordered wound first.
std::vector<Eigen::Vector3d> layout_tail(const Phantom& phantom, const Eigen::Vector3d& wound, const TailShape& shape,
                                         double spacing, Rng& rng);

} // namespace sb::sim
