// Tests of the simulated stereo renderer. Most use a small window (320 x 240)
// of the rig around the optical axis with the real focal length, so the
// geometry is the rig's but the work is an eighth; the appearance tests
// render the full 1280 x 720 scene. SB_RENDER_DUMP=DIR writes the full-size
// frames as PPM/PGM (tools/pnm2png.py makes PNGs of them).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "suturebox/core/no_heap.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/sim/stereo_renderer.hpp"

#include "render_fixture.hpp"

using namespace sb;
using namespace sb::sim;

namespace {

const Eigen::Vector3d kTarget(0.0, 0.0, 20.0);

StereoCameraRig small_rig(double distance = 300.0) {
    StereoCameraRig rig = default_camera_rig(kTarget, distance);
    rig.width = 320;
    rig.height = 240;
    rig.cx = 160.0;
    rig.cy = 120.0;
    return rig;
}

RenderScene plain_scene(PhantomSide side = PhantomSide::reversed) {
    RenderScene s;
    s.phantom.side = side;
    s.appearance_seed = 11;
    return s;
}

std::vector<Eigen::Vector3d> line(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double step) {
    std::vector<Eigen::Vector3d> out;
    test::append_line(out, a, b, step);
    out.push_back(b);
    return out;
}

FrameState frame_of(const std::vector<Eigen::Vector3d>& nodes, std::uint64_t seed = 1) {
    FrameState f;
    f.thread_nodes = nodes.data();
    f.node_count = static_cast<int>(nodes.size());
    f.frame_seed = seed;
    return f;
}

Eigen::Vector2d project(const StereoCameraRig& rig, const Eigen::Vector3d& world, int cam) {
    const Eigen::Vector3d p = StereoCameraRig::left_to_cam(rig.to_left(world), cam, rig.baseline);
    return {rig.fx * p.x() / p.z() + rig.cx, rig.fy * p.y() / p.z() + rig.cy};
}

std::uint8_t at(const ImageBuffer& img, int x, int y, int ch = 0) {
    return img.data()[(static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width()) + static_cast<std::size_t>(x)) *
                          static_cast<std::size_t>(img.channels()) +
                      static_cast<std::size_t>(ch)];
}

int round_px(double v) { return static_cast<int>(std::lround(v)); }

std::uint64_t fnv1a(const ImageBuffer& img, std::uint64_t h = 1469598103934665603ull) {
    for (std::size_t i = 0; i < img.size_bytes(); ++i) h = (h ^ img.data()[i]) * 1099511628211ull;
    return h;
}

std::uint64_t hash_all(const test::TestImages& im) {
    std::uint64_t h = fnv1a(im.left);
    for (const ImageBuffer* b : {&im.right, &im.uv_left, &im.uv_right, &im.mask_left, &im.mask_right}) h = fnv1a(*b, h);
    return h;
}

double patch_mean(const ImageBuffer& img, int cx, int cy, int half = 1) {
    double sum = 0.0;
    int n = 0;
    for (int y = cy - half; y <= cy + half; ++y)
        for (int x = cx - half; x <= cx + half; ++x)
            for (int ch = 0; ch < img.channels(); ++ch) {
                sum += at(img, x, y, ch);
                ++n;
            }
    return sum / n;
}

void dump(const std::string& name, const ImageBuffer& img) {
    const char* dir = std::getenv("SB_RENDER_DUMP");
    if (dir == nullptr || *dir == '\0') return;
    const std::string path = std::string(dir) + "/" + name + (img.channels() == 3 ? ".ppm" : ".pgm");
    FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr) return;
    std::fprintf(f, "%s\n%d %d\n255\n", img.channels() == 3 ? "P6" : "P5", img.width(), img.height());
    std::fwrite(img.data(), 1, img.size_bytes(), f);
    std::fclose(f);
}

} // namespace

TEST_CASE("a thread point projects where the pinhole model says and the right image is shifted by the disparity") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    REQUIRE(r.prepare(plain_scene()).has_value());
    const auto nodes = line({-40.0, 0.0, 25.0}, {40.0, 0.0, 25.0}, 1.0);
    test::TestImages im(rig);
    REQUIRE(r.render(frame_of(nodes), im.all()).has_value());
    for (double x : {-8.3, 0.4, 6.7}) {
        const Eigen::Vector3d P(x, 0.0, 25.0);
        const Eigen::Vector3d pl = rig.to_left(P);
        const Eigen::Vector2d uv_l = project(rig, P, 0);
        const Eigen::Vector2d uv_r = project(rig, P, 1);
        CHECK(uv_l.x() == Approx(rig.fx * pl.x() / pl.z() + rig.cx));
        CHECK(uv_r.x() == Approx(uv_l.x() - rig.fx * rig.baseline / pl.z()));
        CHECK(uv_r.y() == Approx(uv_l.y()));
        CHECK(at(im.mask_left, round_px(uv_l.x()), round_px(uv_l.y())) == 255);
        CHECK(at(im.mask_right, round_px(uv_r.x()), round_px(uv_r.y())) == 255);
        // Off the thread, nothing.
        CHECK(at(im.mask_left, round_px(uv_l.x()), round_px(uv_l.y()) + 6) == 0);
        CHECK(at(im.mask_right, round_px(uv_r.x()), round_px(uv_r.y()) - 6) == 0);
        // Where the right image has the thread, the left does not (disparity ~ 100 px).
        CHECK(at(im.mask_left, round_px(uv_r.x()), round_px(uv_r.y())) == 0);
    }
}

TEST_CASE("the mask is 1 to 3 px wide for a thread 250 to 350 mm away") {
    for (double distance : {250.0, 300.0, 350.0}) {
        const StereoCameraRig rig = small_rig(distance);
        StereoRenderer r(rig);
        REQUIRE(r.prepare(plain_scene()).has_value());
        const auto nodes = line({-90.0, 0.0, kTarget.z()}, {90.0, 0.0, kTarget.z()}, 0.7);
        test::TestImages im(rig);
        RenderTargets t;
        t.mask_left = im.mask_left.view();
        REQUIRE(r.render(frame_of(nodes), t).has_value());
        for (int u = 100; u <= 220; u += 10) {
            int count = 0, first = -1, last = -1;
            for (int v = 0; v < rig.height; ++v)
                if (at(im.mask_left, u, v) == 255) {
                    ++count;
                    if (first < 0) first = v;
                    last = v;
                }
            INFO("distance " << distance << " column " << u);
            CHECK(count >= 1);
            CHECK(count <= 3);
            CHECK(last - first + 1 == count); // one contiguous run
        }
    }
}

TEST_CASE("the gripper occludes the thread and the mask is cleared there") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    REQUIRE(r.prepare(plain_scene()).has_value());
    const auto nodes = line({-40.0, 0.0, kTarget.z()}, {40.0, 0.0, kTarget.z()}, 1.0);
    FrameState f = frame_of(nodes);
    // The shaft stands on the line of sight from the camera to the target.
    const Eigen::Vector3d cam = rig.T_world_left * Eigen::Vector3d(0.5 * rig.baseline, 0.0, 0.0);
    const Eigen::Vector3d on_ray = kTarget + 0.12 * (cam - kTarget);
    Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
    tip.linear().col(0) = Eigen::Vector3d(-1.0, 0.0, 0.0);
    tip.linear().col(1) = Eigen::Vector3d(0.0, 1.0, 0.0);
    tip.linear().col(2) = Eigen::Vector3d(0.0, 0.0, -1.0); // jaws point down, the shaft goes up
    tip.translation() = on_ray - Eigen::Vector3d(0.0, 0.0, 8.0);
    f.gripper.T_world_tip = tip;
    const Eigen::Vector2d p = project(rig, kTarget, 0);
    test::TestImages im(rig);
    f.gripper.visible = false;
    REQUIRE(r.render(f, im.all()).has_value());
    CHECK(at(im.mask_left, round_px(p.x()), round_px(p.y())) == 255);
    const double thread_brightness = patch_mean(im.left, round_px(p.x()), round_px(p.y()), 0);
    f.gripper.visible = true;
    REQUIRE(r.render(f, im.all()).has_value());
    for (int dv = -2; dv <= 2; ++dv) CHECK(at(im.mask_left, round_px(p.x()), round_px(p.y()) + dv) == 0);
    // The dark shaft is what the camera sees there.
    CHECK(patch_mean(im.left, round_px(p.x()), round_px(p.y()), 0) < thread_brightness - 40.0);
    // Away from the shaft the thread is still in the mask.
    const Eigen::Vector2d q = project(rig, Eigen::Vector3d(-25.0, 0.0, kTarget.z()), 0);
    CHECK(at(im.mask_left, round_px(q.x()), round_px(q.y())) == 255);
}

TEST_CASE("at a crossing the nearer thread wins") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    REQUIRE(r.prepare(plain_scene()).has_value());
    for (int nearer_is_second = 0; nearer_is_second < 2; ++nearer_is_second) {
        // Strand A along x, strand B along y, joined by a detour; the
        // camera looks down, so the higher strand is the nearer.
        const double za = nearer_is_second ? 16.0 : 22.0, zb = nearer_is_second ? 22.0 : 16.0;
        std::vector<Eigen::Vector3d> nodes;
        test::append_line(nodes, {-30.0, 0.0, za}, {30.0, 0.0, za}, 0.8);
        const int a_end = static_cast<int>(nodes.size());
        test::append_line(nodes, {30.0, 0.0, za}, {30.0, 30.0, zb}, 2.0);
        test::append_line(nodes, {30.0, 30.0, zb}, {0.0, 30.0, zb}, 2.0);
        const int b_begin = static_cast<int>(nodes.size());
        test::append_line(nodes, {0.0, 30.0, zb}, {0.0, -30.0, zb}, 0.8);
        nodes.push_back({0.0, -30.0, zb});
        // The crossing in the left image: intersect the two projected lines.
        const Eigen::Vector2d a0 = project(rig, {-30.0, 0.0, za}, 0), a1 = project(rig, {30.0, 0.0, za}, 0);
        const Eigen::Vector2d b0 = project(rig, {0.0, 30.0, zb}, 0), b1 = project(rig, {0.0, -30.0, zb}, 0);
        Eigen::Matrix2d M;
        M.col(0) = a1 - a0;
        M.col(1) = b0 - b1;
        const Eigen::Vector2d st = M.inverse() * (b0 - a0);
        const Eigen::Vector2d x = a0 + st.x() * (a1 - a0);
        std::vector<std::uint16_t> seg(static_cast<std::size_t>(rig.width * rig.height));
        test::TestImages im(rig);
        RenderTargets t = im.all();
        t.segment_left = seg.data();
        REQUIRE(r.render(frame_of(nodes), t).has_value());
        const std::uint16_t k = seg[static_cast<std::size_t>(round_px(x.y()) * rig.width + round_px(x.x()))];
        INFO("nearer strand: " << (nearer_is_second ? "B" : "A") << ", segment at the crossing " << k);
        CHECK(at(im.mask_left, round_px(x.x()), round_px(x.y())) == 255);
        if (nearer_is_second) CHECK((k >= b_begin && k < static_cast<int>(nodes.size())));
        else CHECK(k < a_end);
    }
}

TEST_CASE("the UV image shows the thread bright and the scene dark") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    const RenderScene scene = test::test_scene(PhantomSide::facing_up);
    REQUIRE(r.prepare(scene).has_value());
    test::TestFrame tf = test::test_frame(scene.phantom);
    test::TestImages im(rig);
    REQUIRE(r.render(tf.frame, im.all()).has_value());
    double thread_g = 0.0, bg_g = 0.0, bg_all = 0.0;
    long n_thread = 0, n_bg = 0, bright_thread = 0;
    for (int y = 0; y < rig.height; ++y)
        for (int x = 0; x < rig.width; ++x) {
            if (at(im.mask_left, x, y) == 255) {
                thread_g += at(im.uv_left, x, y, 1);
                bright_thread += at(im.uv_left, x, y, 1) > 100 ? 1 : 0;
                ++n_thread;
            } else {
                bg_g += at(im.uv_left, x, y, 1);
                bg_all += (at(im.uv_left, x, y, 0) + at(im.uv_left, x, y, 1) + at(im.uv_left, x, y, 2)) / 3.0;
                ++n_bg;
            }
        }
    REQUIRE(n_thread > 100);
    thread_g /= static_cast<double>(n_thread);
    bg_g /= static_cast<double>(n_bg);
    bg_all /= static_cast<double>(n_bg);
    INFO("UV green on the thread " << thread_g << ", off it " << bg_g << ", background mean " << bg_all);
    CHECK(thread_g > 4.0 * bg_g);
    CHECK(bg_all < 40.0);
    // Thresholdable, but the paint has gaps: not every thread pixel glows.
    CHECK(bright_thread > n_thread / 3);
    CHECK(bright_thread < n_thread);
}

TEST_CASE("the thread's shadow darkens the surface next to it") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    const RenderScene scene = plain_scene(PhantomSide::reversed);
    REQUIRE(r.prepare(scene).has_value());
    const double height = 6.0;
    const double z = scene.phantom.thickness + height;
    const auto nodes = line({-40.0, 0.0, z}, {40.0, 0.0, z}, 1.0);
    FrameState with = frame_of(nodes, 9);
    FrameState without = with;
    without.node_count = 0;
    const Eigen::Vector3d L = r.frame_light_direction(with);
    test::TestImages a(rig), b(rig);
    REQUIRE(r.render(with, a.all()).has_value());
    REQUIRE(r.render(without, b.all()).has_value());
    for (double x : {-10.0, 0.0, 10.0}) {
        const Eigen::Vector3d P(x, 0.0, z);
        const Eigen::Vector3d Q = P - (height / L.z()) * L; // on the pad's top
        const Eigen::Vector2d q = project(rig, Q, 0);
        INFO("shadow of x = " << x << " at " << q.transpose());
        REQUIRE(at(a.mask_left, round_px(q.x()), round_px(q.y())) == 0); // surface, not the thread
        CHECK(patch_mean(a.left, round_px(q.x()), round_px(q.y())) < patch_mean(b.left, round_px(q.x()), round_px(q.y())) - 6.0);
        // Far from the thread and its shadow the two renders agree.
        CHECK(patch_mean(a.left, round_px(q.x()), round_px(q.y()) + 40) == patch_mean(b.left, round_px(q.x()), round_px(q.y()) + 40));
    }
}

TEST_CASE("a thread on the table behind the pad casts no shadow on the pad's top") {
    // Seen from the camera's side, the pad hides a strip of table behind its
    // back edge; a thread lying there is hidden, and so is its shadow. (The
    // shadow was once drawn wherever it projected, so a hidden tail showed as
    // a thread-shaped line on the pad that the masks did not have.)
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    const RenderScene scene = plain_scene(PhantomSide::reversed);
    REQUIRE(r.prepare(scene).has_value());
    const double r_thread = FrameState{}.thread_radius_mm;
    const double y_behind = 0.5 * scene.phantom.size_y + 2.0;
    const auto nodes = line({-30.0, y_behind, r_thread}, {30.0, y_behind, r_thread}, 1.0);
    FrameState with = frame_of(nodes, 9);
    FrameState without = with;
    without.node_count = 0;
    test::TestImages a(rig), b(rig);
    REQUIRE(r.render(with, a.all()).has_value());
    REQUIRE(r.render(without, b.all()).has_value());
    // The thread projects inside the window, onto the pad's top.
    const Eigen::Vector2d q = project(rig, Eigen::Vector3d(0.0, y_behind, r_thread), 0);
    REQUIRE(q.x() > 10.0);
    REQUIRE(q.x() < rig.width - 10.0);
    REQUIRE(q.y() > 10.0);
    REQUIRE(q.y() < rig.height - 10.0);
    int mask_pixels = 0, darker = 0;
    for (int y = 0; y < rig.height; ++y)
        for (int x = 0; x < rig.width; ++x) {
            mask_pixels += at(a.mask_left, x, y) != 0;
            darker += at(a.left, x, y) + 8 < at(b.left, x, y);
        }
    CHECK(mask_pixels == 0);
    CHECK(darker == 0);
    CHECK(fnv1a(a.left) == fnv1a(b.left));
}

TEST_CASE("rendering is deterministic and the frame seed changes only the noise") {
    const StereoCameraRig rig = small_rig();
    const RenderScene scene = test::test_scene(PhantomSide::facing_up);
    const test::TestFrame tf = test::test_frame(scene.phantom, 4);
    StereoRenderer r1(rig), r2(rig);
    REQUIRE(r1.prepare(scene).has_value());
    REQUIRE(r2.prepare(scene).has_value());
    test::TestImages a(rig), b(rig), c(rig);
    // r1 renders another frame first: leftovers of it must not show.
    FrameState other = tf.frame;
    other.gripper.visible = false;
    other.frame_seed = 77;
    REQUIRE(r1.render(other, c.all()).has_value());
    REQUIRE(r1.render(tf.frame, a.all()).has_value());
    REQUIRE(r2.render(tf.frame, b.all()).has_value());
    CHECK(hash_all(a) == hash_all(b));
    // And what was rendered, by the pinhole model alone: the thread's nodes
    // from the needle down to the wound (in the air, nothing in front of
    // them) lie on the left mask, within a pixel, wherever they fall inside
    // this small (320x240) image.
    int on_mask = 0, in_image = 0;
    for (std::size_t k = 10; k < 150; ++k) {
        const Eigen::Vector2d uv = project(rig, tf.nodes[k], 0);
        const int u = round_px(uv.x()), v = round_px(uv.y());
        if (u < 1 || v < 1 || u >= rig.width - 1 || v >= rig.height - 1) continue;
        ++in_image;
        bool hit = false;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) hit = hit || at(a.mask_left, u + dx, v + dy) == 255;
        on_mask += hit;
    }
    CHECK(in_image >= 100);
    CHECK(on_mask == in_image);
    FrameState next = tf.frame;
    next.frame_seed = 5;
    REQUIRE(r2.render(next, b.all()).has_value());
    CHECK(fnv1a(a.left) != fnv1a(b.left));
    CHECK(fnv1a(a.right) != fnv1a(b.right));
    CHECK(fnv1a(a.uv_left) != fnv1a(b.uv_left));
    CHECK(fnv1a(a.mask_left) == fnv1a(b.mask_left));
    CHECK(fnv1a(a.mask_right) == fnv1a(b.mask_right));
    // The noise is small: the mean difference is a few levels.
    double diff = 0.0;
    for (std::size_t i = 0; i < a.left.size_bytes(); ++i) diff += std::abs(a.left.data()[i] - b.left.data()[i]);
    diff /= static_cast<double>(a.left.size_bytes());
    CHECK(diff > 0.5);
    CHECK(diff < 6.0);
}

TEST_CASE("the per-frame render does not allocate") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    const RenderScene scene = test::test_scene(PhantomSide::facing_up);
    REQUIRE(r.prepare(scene).has_value());
    test::TestFrame tf = test::test_frame(scene.phantom);
    test::TestImages im(rig);
    std::vector<std::uint16_t> seg_l(static_cast<std::size_t>(rig.width * rig.height)), seg_r(seg_l.size());
    RenderTargets t = im.all();
    t.segment_left = seg_l.data();
    t.segment_right = seg_r.data();
    REQUIRE(r.render(tf.frame, t).has_value());
    REQUIRE(diag::alloc_hook_active());
    std::uint64_t allocations = 0;
    bool ok = true;
    {
        diag::AllocCounterScope scope;
        NoHeapScope no_heap;
        for (int k = 0; k < 3; ++k) {
            tf.frame.frame_seed = static_cast<std::uint64_t>(k);
            tf.frame.exposure_gain = 0.9 + 0.1 * k;
            ok = ok && r.render(tf.frame, t).has_value();
        }
        allocations = scope.thread_allocations();
    }
    CHECK(ok);
    CHECK(allocations == 0);
}

TEST_CASE("bad inputs are error values") {
    const StereoCameraRig rig = small_rig();
    StereoRenderer r(rig);
    const auto nodes = line({-40.0, 0.0, 25.0}, {40.0, 0.0, 25.0}, 1.0);
    test::TestImages im(rig);
    {
        const auto st = r.render(frame_of(nodes), im.all());
        REQUIRE_FALSE(st.has_value());
        CHECK(st.error().code == Errc::not_ready);
    }
    REQUIRE(r.prepare(plain_scene()).has_value());
    ImageBuffer wrong_size(rig.width + 1, rig.height, PixelFormat::rgb8);
    ImageBuffer wrong_format(rig.width, rig.height, PixelFormat::gray8);
    ImageBuffer rgb_mask(rig.width, rig.height, PixelFormat::rgb8);
    auto expect = [&](const FrameState& f, const RenderTargets& t, Errc code) {
        const auto st = r.render(f, t);
        REQUIRE_FALSE(st.has_value());
        CHECK(st.error().code == code);
    };
    RenderTargets t = im.all();
    t.left = wrong_size.view();
    expect(frame_of(nodes), t, Errc::invalid_argument);
    t = im.all();
    t.uv_right = wrong_format.view();
    expect(frame_of(nodes), t, Errc::invalid_argument);
    t = im.all();
    t.mask_left = rgb_mask.view();
    expect(frame_of(nodes), t, Errc::invalid_argument);
    t = im.all();
    t.right.stride = 10;
    expect(frame_of(nodes), t, Errc::invalid_argument);

    const std::vector<Eigen::Vector3d> many(static_cast<std::size_t>(kMaxThreadNodes + 1), Eigen::Vector3d(0.0, 0.0, 20.0));
    expect(frame_of(many), im.all(), Errc::capacity_exceeded);
    FrameState f = frame_of(nodes);
    f.thread_nodes = nullptr;
    expect(f, im.all(), Errc::invalid_argument);
    auto bad = nodes;
    bad[3].y() = std::nan("");
    expect(frame_of(bad), im.all(), Errc::invalid_argument);
    f = frame_of(nodes);
    f.thread_radius_mm = 0.0;
    expect(f, im.all(), Errc::invalid_argument);
    f = frame_of(nodes);
    f.exposure_gain = -1.0;
    expect(f, im.all(), Errc::invalid_argument);
    f = frame_of(nodes);
    f.gripper.visible = true;
    f.gripper.T_world_tip.translation().x() = std::numeric_limits<double>::infinity();
    expect(f, im.all(), Errc::invalid_argument);

    RenderScene s = plain_scene();
    s.phantom.size_x = 0.0;
    CHECK_FALSE(r.prepare(s).has_value());
    s = plain_scene();
    s.light_direction = Eigen::Vector3d(0.0, 0.0, -1.0);
    CHECK_FALSE(r.prepare(s).has_value());
    // An empty target set and an empty thread are fine.
    CHECK(r.render(FrameState{}, RenderTargets{}).has_value());
}

TEST_CASE("on the facing-up phantom a colour threshold cannot find the thread that a person sees") {
    // Full size, as the lead's HSV baseline will see it. SB_RENDER_DUMP=DIR
    // writes these frames.
    const StereoCameraRig rig = default_camera_rig();
    StereoRenderer r(rig);
    test::TestImages with(rig), without(rig);
    const RenderScene scene = test::test_scene(PhantomSide::facing_up);
    REQUIRE(r.prepare(scene).has_value());
    test::TestFrame tf = test::test_frame(scene.phantom, 3);
    RenderTargets left_only{with.left.view(), {}, with.uv_left.view(), {}, with.mask_left.view(), {}};
    REQUIRE(r.render(tf.frame, left_only).has_value());
    FrameState none = tf.frame;
    none.node_count = 0;
    REQUIRE(r.render(none, RenderTargets{without.left.view(), {}, {}, {}, {}, {}}).has_value());
    dump("facing_up_left", with.left);
    dump("facing_up_uv_left", with.uv_left);
    dump("facing_up_mask_left", with.mask_left);
    const auto npx = static_cast<std::size_t>(rig.width * rig.height);
    // Visible to a person: on the mask, the thread changes the image clearly.
    double change = 0.0;
    long gt = 0;
    std::vector<std::uint8_t> value(npx), chroma(npx);
    for (std::size_t i = 0; i < npx; ++i) {
        const std::uint8_t* p = with.left.data() + 3 * i;
        value[i] = std::max({p[0], p[1], p[2]});
        chroma[i] = static_cast<std::uint8_t>(value[i] - std::min({p[0], p[1], p[2]}));
        if (with.mask_left.data()[i] != 255) continue;
        ++gt;
        for (std::size_t ch = 0; ch < 3; ++ch) change += std::abs(p[ch] - without.left.data()[3 * i + ch]) / 3.0;
    }
    REQUIRE(gt > 500);
    change /= static_cast<double>(gt);
    // The best of a few HSV thresholds (saturation at most s_max, value at
    // least v_min) for an off-white thread.
    double best_iou = 0.0;
    for (int s_max : {20, 30, 45})
        for (int v_min : {140, 180, 215}) {
            long tp = 0, fp = 0;
            for (std::size_t i = 0; i < npx; ++i) {
                if (value[i] < v_min || chroma[i] * 100 > s_max * value[i]) continue;
                if (with.mask_left.data()[i] == 255) ++tp;
                else ++fp;
            }
            best_iou = std::max(best_iou, static_cast<double>(tp) / static_cast<double>(gt + fp));
        }
    INFO("mean change on the thread " << change << ", best HSV IoU " << best_iou);
    CHECK(change > 20.0);
    CHECK(best_iou <= 0.3);
}
