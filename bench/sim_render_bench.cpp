// See sim_render_bench.hpp. The renderer, the scene and the image buffers
// are made outside the timed lambdas; each lambda does one render() (or one
// prepare()). The scene is the facing-up phantom (the slower one) with a
// 400-node thread, the needle and the gripper.
#include "sim_render_bench.hpp"

#include <cmath>
#include <memory>

#include "suturebox/core/image.hpp"
#include "suturebox/sim/stereo_renderer.hpp"

namespace sb::bench {

namespace {

volatile int g_sink = 0;

std::vector<Eigen::Vector3d> bench_thread(const sim::Phantom& pad, int count) {
    std::vector<Eigen::Vector3d> nodes(static_cast<std::size_t>(count));
    for (int k = 0; k < count; ++k) {
        const double s = static_cast<double>(k) / (count - 1);
        // From above the pad (held) down onto it, then a wave across it and off its edge.
        const double x = 50.0 - 130.0 * s;
        const double y = 20.0 + 25.0 * std::sin(5.0 * s) - 40.0 * s * s;
        const double z = std::max(pad.surface_height(Eigen::Vector2d(x, y)) + 0.35, 70.0 * (1.0 - 4.0 * s));
        nodes[static_cast<std::size_t>(k)] = Eigen::Vector3d(x, y, z);
    }
    return nodes;
}

} // namespace

std::vector<CaseResult> run_sim_render_benchmarks() {
    std::vector<CaseResult> results;
    const sim::StereoCameraRig rig = sim::default_camera_rig();
    auto renderer = std::make_unique<sim::StereoRenderer>(rig);
    sim::RenderScene scene;
    scene.phantom.side = sim::PhantomSide::facing_up;
    scene.phantom.wound_local = Eigen::Vector2d(-10.0, 0.0);
    scene.appearance_seed = 5;

    results.push_back(time_case("sim_render_prepare_scene", "facing-up phantom, both cameras 1280x720, static background + pre-blur",
                                1, 5, [&] { g_sink = renderer->prepare(scene).has_value(); }));
    if (!renderer->prepare(scene)) return results;

    const auto nodes = bench_thread(scene.phantom, 400);
    sim::FrameState frame;
    frame.thread_nodes = nodes.data();
    frame.node_count = static_cast<int>(nodes.size());
    frame.gripper.visible = true;
    frame.gripper.T_world_tip.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    frame.gripper.T_world_tip.translation() = nodes.front() + Eigen::Vector3d(0.0, 0.0, 6.0);
    frame.needle.visible = true;
    frame.needle.T_world_needle.translation() = nodes.front() - Eigen::Vector3d(9.0, 0.0, 0.0);

    ImageBuffer left(rig.width, rig.height, PixelFormat::rgb8), right(rig.width, rig.height, PixelFormat::rgb8);
    ImageBuffer uv_left(rig.width, rig.height, PixelFormat::rgb8), uv_right(rig.width, rig.height, PixelFormat::rgb8);
    sim::RenderTargets visible;
    visible.left = left.view();
    visible.right = right.view();
    sim::RenderTargets uv;
    uv.uv_left = uv_left.view();
    uv.uv_right = uv_right.view();
    std::uint64_t seed = 0;
    results.push_back(time_case("sim_render_visible_pair_1280x720",
                                "left + right RGB, 400 thread nodes, needle, gripper, shadows, blur, noise", 5, 100, [&] {
                                    frame.frame_seed = ++seed;
                                    g_sink = renderer->render(frame, visible).has_value();
                                }));
    results.push_back(time_case("sim_render_uv_pair_1280x720", "left + right UV-light RGB, same frame", 5, 100, [&] {
        frame.frame_seed = ++seed;
        g_sink = renderer->render(frame, uv).has_value();
    }));
    return results;
}

} // namespace sb::bench
