// Layouts, projection and tier checks of the scenario generator.
#include <cmath>

#include <catch2/catch.hpp>

#include "suturebox/sim/scenario_layout.hpp"

using namespace sb::sim;

TEST_CASE("scenario projection puts the camera target at the image centre") {
    const StereoCameraRig rig = default_camera_rig(Eigen::Vector3d(0.0, 0.0, 20.0), 300.0);
    // The target lies on the optical axis of the pair's midpoint: half a
    // baseline right of the left camera's axis, so it lands at cx + disparity / 2.
    double z = 0.0;
    const Eigen::Vector2d l = project_to_image(rig, 0, Eigen::Vector3d(0.0, 0.0, 20.0), &z);
    const Eigen::Vector2d r = project_to_image(rig, 1, Eigen::Vector3d(0.0, 0.0, 20.0));
    CHECK(z == Approx(300.0));
    const double disparity = rig.fx * rig.baseline / 300.0;
    CHECK(l.x() == Approx(rig.cx + 0.5 * disparity));
    CHECK(r.x() == Approx(rig.cx - 0.5 * disparity));
    CHECK(l.y() == Approx(rig.cy));
    CHECK(r.y() == Approx(rig.cy));
    // World +z (up) is image up: a point above the target has a smaller row.
    CHECK(project_to_image(rig, 0, Eigen::Vector3d(0.0, 0.0, 40.0)).y() < rig.cy);
    CHECK(in_view_of_both(rig, {Eigen::Vector3d(0.0, 0.0, 20.0)}, 10.0));
    CHECK_FALSE(in_view_of_both(rig, {Eigen::Vector3d(400.0, 0.0, 20.0)}, 10.0));
}

TEST_CASE("scenario crossing count sees a loop and not a straight or U-shaped path") {
    std::vector<Eigen::Vector2d> line, u, loop;
    for (int i = 0; i <= 100; ++i) line.emplace_back(i, 0.5 * i);
    for (int i = 0; i <= 100; ++i) {
        const double a = M_PI * i / 100.0;
        u.emplace_back(50.0 * std::cos(a), 50.0 * std::sin(a));
    }
    // An "N" folded back on itself: its two diagonals cross once.
    const Eigen::Vector2d corners[] = {{0.0, 0.0}, {100.0, 100.0}, {100.0, 0.0}, {0.0, 100.0}};
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 50; ++i) loop.push_back(corners[c] + (corners[c + 1] - corners[c]) * (i / 50.0));
    loop.push_back(corners[3]);
    CHECK(count_self_crossings(line) == 0);
    CHECK(count_self_crossings(u) == 0);
    CHECK(count_self_crossings(loop) == 1);
}

TEST_CASE("scenario resampling keeps the length and spaces points evenly") {
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i <= 37; ++i) pts.emplace_back(3.7 * i, std::sin(0.2 * i) * 5.0, 0.0);
    const auto r = resample_polyline(pts, 1.0);
    CHECK(polyline_length(r) == Approx(polyline_length(pts)).epsilon(0.01));
    for (std::size_t i = 1; i + 1 < r.size(); ++i) CHECK((r[i] - r[i - 1]).norm() <= 1.0 + 1e-9);
    CHECK((r.back() - pts.back()).norm() < 1e-9);
}

TEST_CASE("scenario needle side has the asked length and stays above the surface") {
    Phantom pad;
    const Eigen::Vector3d wound = pad.wound_world();
    const Eigen::Vector3d anchor = wound + Eigen::Vector3d(10.0, 20.0, 60.0);
    const auto side = layout_needle_side(pad, anchor, wound, 140.0, Eigen::Vector3d(1.0, -1.0, -0.5), 0.5, 1.0);
    CHECK(polyline_length(side) == Approx(140.0).epsilon(0.01));
    CHECK((side.front() - anchor).norm() < 1e-9);
    CHECK((side.back() - wound).norm() < 1e-9);
    for (std::size_t i = 0; i + 1 < side.size(); ++i)
        CHECK(side[i].z() >= pad.surface_height(side[i].head<2>()) + 0.5 - 1e-9);
}

TEST_CASE("scenario tail follows the pad and the table") {
    Phantom pad;
    Rng rng(7);
    TailShape shape;
    shape.length = 150.0;
    shape.heading = 0.0; // along +x: leaves the 150 mm pad after 75 mm
    const auto tail = layout_tail(pad, pad.wound_world(), shape, 1.0, rng);
    CHECK(polyline_length(tail) == Approx(150.0).epsilon(0.01));
    CHECK(tail[10].z() > pad.thickness);
    CHECK(tail.back().z() < pad.thickness);
    CHECK(tail.back().z() > 0.0);
}

TEST_CASE("scenario tail with a loop crosses itself when seen from above") {
    Phantom pad;
    Rng rng(3);
    TailShape shape;
    shape.length = 120.0;
    shape.loop_at = 20.0;
    shape.loop_radius = 8.0;
    shape.loop_turn_rad = 2.3 * M_PI;
    const auto tail = layout_tail(pad, pad.wound_world(), shape, 1.0, rng);
    std::vector<Eigen::Vector2d> top;
    for (const auto& p : tail) top.emplace_back(p.x(), p.y());
    CHECK(count_self_crossings(top) == 1);
    shape.loop_turn_rad = 0.0;
    Rng again(3);
    const auto plain = layout_tail(pad, pad.wound_world(), shape, 1.0, again);
    top.clear();
    for (const auto& p : plain) top.emplace_back(p.x(), p.y());
    CHECK(count_self_crossings(top) == 0);
}
