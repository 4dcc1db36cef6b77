#pragma once
// A typical scene of the paper's workspace for the renderer's tests (and
// for looking at frames): the suture pad under the default camera, the
// gripper holding the needle above the pad, the thread running from the
// needle down into the wound, under the skin, out again and lying in a loop
// that crosses itself, its tail hanging over the pad's edge onto the table.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "suturebox/core/image.hpp"
#include "suturebox/sim/stereo_renderer.hpp"

namespace sb::sim::test {

inline Phantom test_phantom(PhantomSide side) {
    Phantom p;
    p.centre = Eigen::Vector2d(0.0, 10.0);
    p.yaw = 0.08;
    p.side = side;
    p.wound_local = Eigen::Vector2d(-15.0, 5.0);
    return p;
}

inline RenderScene test_scene(PhantomSide side, std::uint64_t seed = 3) {
    RenderScene s;
    s.phantom = test_phantom(side);
    s.appearance_seed = seed;
    return s;
}

/// Appends points of the segment a->b, spaced about `step` mm (a included).
inline void append_line(std::vector<Eigen::Vector3d>& out, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double step) {
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
    for (int k = 0; k < n; ++k) out.push_back(a + (b - a) * (static_cast<double>(k) / n));
}

struct TestFrame {
    std::vector<Eigen::Vector3d> nodes;
    FrameState frame;
};

/// The thread, needle and gripper of the typical scene.
inline TestFrame test_frame(const Phantom& pad, std::uint64_t frame_seed = 1) {
    TestFrame t;
    const double top = pad.thickness;
    const double r = 0.35;
    // Gripper above the pad's right half, shaft rising towards the robot (+y).
    Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d jaw_dir = Eigen::Vector3d(0.35, -0.55, -0.76).normalized(); // +z of the tip frame
    const Eigen::Vector3d y_axis = jaw_dir.cross(Eigen::Vector3d::UnitX()).normalized();
    tip.linear().col(2) = jaw_dir;
    tip.linear().col(1) = y_axis;
    tip.linear().col(0) = y_axis.cross(jaw_dir);
    tip.translation() = Eigen::Vector3d(45.0, 25.0, 75.0);
    // Needle gripped between the jaws, 6 mm from the pivot.
    const Eigen::Vector3d grip = tip * Eigen::Vector3d(0.0, 0.0, 6.0);
    Eigen::Isometry3d needle = Eigen::Isometry3d::Identity();
    needle.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                      Eigen::AngleAxisd(-1.9, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    // Place the arc so that its middle is at the grip point.
    const double R = 9.0, arc = 0.75 * M_PI;
    const Eigen::Vector3d mid_local(R * std::cos(0.5 * arc), R * std::sin(0.5 * arc), 0.0);
    needle.translation() = grip - needle.linear() * mid_local;
    t.frame.needle.visible = true;
    t.frame.needle.T_world_needle = needle;
    t.frame.gripper.visible = true;
    t.frame.gripper.T_world_tip = tip;
    t.frame.gripper.jaw_angle_rad = 0.25;

    const Eigen::Vector3d swage = needle_swage_point(t.frame.needle);
    const Eigen::Vector2d wound = pad.to_world(pad.wound_local);
    const Eigen::Vector3d in(wound.x(), wound.y(), top);
    // Droop from the needle to the wound (a sagging curve).
    const int n_droop = 160;
    for (int k = 0; k < n_droop; ++k) {
        const double s = static_cast<double>(k) / n_droop;
        Eigen::Vector3d p = swage + (in - swage) * s;
        p.z() -= 18.0 * std::sin(M_PI * s) * (1.0 - s);
        p.z() = std::max(p.z(), top + r);
        p.x() += 10.0 * std::sin(M_PI * s);
        t.nodes.push_back(p);
    }
    // Under the skin: 8 mm below the surface (hidden).
    const Eigen::Vector2d out2 = pad.to_world(pad.wound_local + Eigen::Vector2d(-9.0, -4.0));
    append_line(t.nodes, in, Eigen::Vector3d(in.x() - 4.0, in.y() - 2.0, top - 2.0), 0.5);
    append_line(t.nodes, Eigen::Vector3d(in.x() - 4.0, in.y() - 2.0, top - 2.0), Eigen::Vector3d(out2.x(), out2.y(), top), 0.5);
    // The tail on the pad: a loop (crossing itself, the second pass on top),
    // then over the front edge onto the table.
    const Eigen::Vector3d c0(out2.x() - 14.0, out2.y() - 12.0, top + r);
    const int n_loop = 170;
    for (int k = 0; k < n_loop; ++k) {
        const double a = 2.0 * M_PI * 1.15 * k / n_loop;
        const double rad = 11.0 + 2.0 * k / n_loop;
        Eigen::Vector3d p = c0 + Eigen::Vector3d(rad * std::sin(a) * 1.1, rad * std::cos(a), 0.0);
        if (k == 0) p = Eigen::Vector3d(out2.x(), out2.y(), top + r);
        const double lift = (a > 1.6 * M_PI) ? 2.2 * r : 0.0; // lies on top of the first pass
        p.z() = top + r + lift;
        t.nodes.push_back(p);
    }
    const Eigen::Vector3d last = t.nodes.back();
    const Eigen::Vector2d edge = pad.to_world(Eigen::Vector2d(pad.to_local(last.head<2>()).x() - 10.0, -0.5 * pad.size_y));
    append_line(t.nodes, last, Eigen::Vector3d(edge.x(), edge.y(), top + r), 0.5);
    append_line(t.nodes, Eigen::Vector3d(edge.x(), edge.y(), top + r), Eigen::Vector3d(edge.x() - 6.0, edge.y() - 3.0, r + 3.0), 0.5);
    append_line(t.nodes, Eigen::Vector3d(edge.x() - 6.0, edge.y() - 3.0, r + 3.0),
                Eigen::Vector3d(edge.x() - 40.0, edge.y() - 30.0, r), 0.5);
    if (t.nodes.size() > static_cast<std::size_t>(kMaxThreadNodes)) t.nodes.resize(static_cast<std::size_t>(kMaxThreadNodes));
    t.frame.thread_nodes = t.nodes.data();
    t.frame.node_count = static_cast<int>(t.nodes.size());
    t.frame.thread_radius_mm = r;
    t.frame.frame_seed = frame_seed;
    return t;
}

/// The six target buffers of a rig.
struct TestImages {
    ImageBuffer left, right, uv_left, uv_right, mask_left, mask_right;
    explicit TestImages(const StereoCameraRig& rig)
        : left(rig.width, rig.height, PixelFormat::rgb8), right(rig.width, rig.height, PixelFormat::rgb8),
          uv_left(rig.width, rig.height, PixelFormat::rgb8), uv_right(rig.width, rig.height, PixelFormat::rgb8),
          mask_left(rig.width, rig.height, PixelFormat::gray8), mask_right(rig.width, rig.height, PixelFormat::gray8) {}
    RenderTargets all() {
        return {left.view(), right.view(), uv_left.view(), uv_right.view(), mask_left.view(), mask_right.view()};
    }
};

} // namespace sb::sim::test
