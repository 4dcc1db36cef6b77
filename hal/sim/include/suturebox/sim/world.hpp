#pragma once
// The simulated rig's world: what the physics, the renderer, the simulated
// arm and the scenario generator all agree on.
//
// Units: millimetres, seconds, grams. World frame: z up, the table top is
// the plane z = 0, the robot stands on the +y side of the phantom and the
// camera on the -y side, looking steeply down at it (as in the paper's
// workspace figure).
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sb::sim {

inline constexpr double kGravity_mm_s2 = 9810.0;

/// Which side of the suture pad faces the camera: the paper's "reversed
/// phantom" shows the smooth underside; "facing up" shows the textured
/// skin with incisions and bright reflective edges.
enum class PhantomSide { reversed, facing_up };

constexpr const char* to_string(PhantomSide s) noexcept {
    return s == PhantomSide::reversed ? "reversed" : "facing_up";
}

/// A suture pad (like the Simulab TSP-10) lying on the table: a box of
/// size_x * size_y * thickness, rotated by `yaw` about z around `centre`.
/// The wound (where the thread passes through the tissue) is a point on its
/// top surface.
struct Phantom {
    Eigen::Vector2d centre = Eigen::Vector2d::Zero(); ///< world x, y of the box centre
    double yaw = 0.0;                                  ///< rad, about world z
    double size_x = 150.0;                             ///< mm, along the pad's own x
    double size_y = 100.0;                             ///< mm
    double thickness = 12.0;                           ///< mm; top surface at z = thickness
    PhantomSide side = PhantomSide::reversed;
    Eigen::Vector2d wound_local = Eigen::Vector2d::Zero(); ///< wound in the pad's frame (x, y from its centre)

    /// World point -> pad frame (x, y relative to the centre, along the pad's axes).
    Eigen::Vector2d to_local(const Eigen::Vector2d& world_xy) const noexcept {
        const double c = std::cos(yaw), s = std::sin(yaw);
        const Eigen::Vector2d d = world_xy - centre;
        return {c * d.x() + s * d.y(), -s * d.x() + c * d.y()};
    }
    Eigen::Vector2d to_world(const Eigen::Vector2d& local_xy) const noexcept {
        const double c = std::cos(yaw), s = std::sin(yaw);
        return centre + Eigen::Vector2d(c * local_xy.x() - s * local_xy.y(), s * local_xy.x() + c * local_xy.y());
    }
    bool contains_xy(const Eigen::Vector2d& world_xy) const noexcept {
        const Eigen::Vector2d l = to_local(world_xy);
        return std::abs(l.x()) <= 0.5 * size_x && std::abs(l.y()) <= 0.5 * size_y;
    }
    /// Height of the supporting surface under (x, y): the pad's top inside
    /// its footprint, the table (0) outside.
    double surface_height(const Eigen::Vector2d& world_xy) const noexcept {
        return contains_xy(world_xy) ? thickness : 0.0;
    }
    Eigen::Vector3d wound_world() const noexcept {
        const Eigen::Vector2d w = to_world(wound_local);
        return {w.x(), w.y(), thickness};
    }
};

/// The simulated stereo camera: an ideal rectified pair (the renderer draws
/// rectified images directly), ZED-Mini-like at 720p. The left rectified
/// camera frame is OpenCV's (x right, y down, z forward); the right camera
/// sits at +baseline along the left camera's x.
struct StereoCameraRig {
    int width = 1280;
    int height = 720;
    double fx = 700.0;
    double fy = 700.0;
    double cx = 640.0;
    double cy = 360.0;
    double baseline = 63.0;                                    ///< mm
    Eigen::Isometry3d T_world_left = Eigen::Isometry3d::Identity(); ///< left camera -> world
    double frame_period_s = 1.0 / 30.0;

    /// World point -> left camera frame.
    Eigen::Vector3d to_left(const Eigen::Vector3d& world) const noexcept { return T_world_left.inverse() * world; }
    /// Left camera frame -> camera `cam` (0 left, 1 right) frame.
    static Eigen::Vector3d left_to_cam(const Eigen::Vector3d& p_left, int cam, double baseline) noexcept {
        return cam == 0 ? p_left : Eigen::Vector3d(p_left.x() - baseline, p_left.y(), p_left.z());
    }
};

/// The fixed camera of the simulated rig: on the -y side, `distance` mm
/// from `target` (the middle of the workspace), looking down at `elevation`
/// radians below the horizontal.
inline StereoCameraRig default_camera_rig(const Eigen::Vector3d& target = Eigen::Vector3d(0.0, 0.0, 20.0),
                                          double distance = 300.0, double elevation = 58.0 * M_PI / 180.0) {
    StereoCameraRig rig;
    // Optical axis (camera z) from the camera towards the target.
    const Eigen::Vector3d z_cam(0.0, std::cos(elevation), -std::sin(elevation));
    const Eigen::Vector3d x_cam(1.0, 0.0, 0.0); // image right = world +x
    const Eigen::Vector3d y_cam = z_cam.cross(x_cam); // image down
    Eigen::Matrix3d R;
    R.col(0) = x_cam;
    R.col(1) = y_cam;
    R.col(2) = z_cam;
    // Centre the stereo pair on the target: the left camera is half a
    // baseline to the left of the midpoint.
    const Eigen::Vector3d centre = target - distance * z_cam;
    rig.T_world_left.linear() = R;
    rig.T_world_left.translation() = centre - 0.5 * rig.baseline * x_cam;
    return rig;
}

} // namespace sb::sim
