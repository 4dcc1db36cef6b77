#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"

using sb::recon::ThreadModel;
using sb::recon::ThreadReconstructor;

namespace {

// ZED-Mini-like rectified pair, in millimetres. `right_cx_offset` moves the
// right principal point (a rectification without zero disparity);
// `baseline_mm` < 0 mounts the right camera at -x.
sb::RectifiedStereo zed_mini(double right_cx_offset = 0.0, double baseline_mm = 63.0) {
    Eigen::Matrix<double, 3, 4> P1, P2;
    P1 << 700, 0, 640, 0, 0, 700, 360, 0, 0, 0, 1, 0;
    P2 = P1;
    P2(0, 2) += right_cx_offset;
    P2(0, 3) = -700.0 * baseline_mm;
    return *sb::RectifiedStereo::from_projections(P1, P2);
}

// A thread about 15 cm long, 25-30 cm in front of the camera, with a bend
// and some depth change (mm, left rectified camera frame).
Eigen::Vector3d thread_point(double s) {
    return {-70.0 + 140.0 * s, -20.0 + 35.0 * std::sin(2.5 * s), 270.0 + 25.0 * std::cos(3.0 * s)};
}

std::vector<Eigen::Vector3d> ground_truth(int n) {
    std::vector<Eigen::Vector3d> pts;
    for (int k = 0; k < n; ++k) pts.push_back(thread_point(static_cast<double>(k) / (n - 1)));
    return pts;
}

// Dense ordered pixel traces of the thread in both images, with pixel noise.
void make_traces(const sb::RectifiedStereo& stereo, double noise_px, unsigned seed, std::vector<Eigen::Vector2d>& left,
                 std::vector<Eigen::Vector2d>& right) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, noise_px);
    left.clear();
    right.clear();
    for (const auto& p : ground_truth(600)) {
        auto px = stereo.project(p);
        REQUIRE(px.has_value());
        left.push_back(px->left + Eigen::Vector2d(noise(rng), noise(rng)));
        right.push_back(px->right + Eigen::Vector2d(noise(rng), noise(rng)));
    }
}

double max_distance_to_ground_truth(const ThreadModel& model) {
    const auto gt = ground_truth(2000);
    double worst = 0.0;
    for (int i = 0; i < 200; ++i) {
        const Eigen::Vector3d p = model.arc_length.point_at_arclength(model.curve, i / 199.0);
        double best = 1e300;
        for (const auto& g : gt) best = std::min(best, (g - p).norm());
        worst = std::max(worst, best);
    }
    return worst;
}

// A detection map of the thread's true projection into camera `cam` (0
// left, 1 right): 255 on its axis, falling to 0 two pixels to either side
// along each row it crosses.
sb::ImageBuffer detection_map(const sb::RectifiedStereo& stereo, int cam) {
    sb::ImageBuffer map(1280, 720, sb::PixelFormat::gray8);
    std::fill(map.data(), map.data() + map.size_bytes(), std::uint8_t{0});
    const sb::ImageView view = map.view();
    const auto gt = ground_truth(3000);
    const auto at = [&](const Eigen::Vector3d& p) { return cam == 0 ? stereo.project(p)->left : stereo.project(p)->right; };
    for (std::size_t k = 0; k + 1 < gt.size(); ++k) {
        const Eigen::Vector2d a = at(gt[k]), b = at(gt[k + 1]);
        if (a.y() == b.y()) continue;
        for (int y = static_cast<int>(std::ceil(std::min(a.y(), b.y()))); y <= static_cast<int>(std::floor(std::max(a.y(), b.y()))); ++y) {
            const double xc = a.x() + (y - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
            for (int x = static_cast<int>(std::floor(xc)) - 2; x <= static_cast<int>(std::ceil(xc)) + 2; ++x) {
                const double w = std::max(0.0, 1.0 - std::abs(x - xc) / 2.0);
                std::uint8_t& v = view.row(y)[x];
                v = std::max(v, static_cast<std::uint8_t>(std::lround(255.0 * w)));
            }
        }
    }
    return map;
}

} // namespace

TEST_CASE("exact traces reconstruct the thread to a small fraction of a millimetre") {
    const auto stereo = zed_mini();
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 1, left, right);
    auto model = std::make_unique<ThreadModel>();
    auto report = (*recon)->reconstruct(left, right, *model);
    REQUIRE(report.has_value());
    CHECK(report->accepted);
    CHECK(report->match_fraction > 0.9);
    CHECK(report->mean_reprojection_error_px < 0.05);
    // 1.65 mm of depth per pixel of disparity at 27 cm: sub-millimetre needs the 2D fits within ~0.3 px.
    CHECK(max_distance_to_ground_truth(*model) < 1.0);
    // The model's length matches the ground truth's (polyline of 2000 points).
    const auto gt = ground_truth(2000);
    double gt_length = 0.0;
    for (std::size_t k = 1; k < gt.size(); ++k) gt_length += (gt[k] - gt[k - 1]).norm();
    CHECK(model->arc_length.total_length() == Approx(gt_length).epsilon(0.01));
}

TEST_CASE("noisy traces running in opposite directions still reconstruct") {
    const auto stereo = zed_mini();
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.5, 7, left, right);
    std::reverse(right.begin(), right.end());
    auto model = std::make_unique<ThreadModel>();
    auto report = (*recon)->reconstruct(left, right, *model);
    REQUIRE(report.has_value());
    CHECK(report->accepted);
    CHECK(report->orientation == sb::recon::TraceOrientation::reversed);
    CHECK(max_distance_to_ground_truth(*model) < 3.0);
    // The model runs head first like the left trace.
    const Eigen::Vector3d head = model->arc_length.point_at_arclength(model->curve, 0.0);
    CHECK((head - thread_point(0.0)).norm() < 3.0);
}

TEST_CASE("a right trace that does not belong to the left one is rejected") {
    const auto stereo = zed_mini();
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 3, left, right);
    for (auto& p : right) p.y() += 40.0; // rows no longer agree anywhere
    auto model = std::make_unique<ThreadModel>();
    auto report = (*recon)->reconstruct(left, right, *model);
    REQUIRE(report.has_value());
    CHECK_FALSE(report->accepted);
    CHECK(std::string(report->rejection).find("match fraction") != std::string::npos);
}

TEST_CASE("too short a trace is an error value") {
    const auto stereo = zed_mini();
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    std::vector<Eigen::Vector2d> left(10, Eigen::Vector2d(100, 100)), right(10, Eigen::Vector2d(90, 100));
    auto model = std::make_unique<ThreadModel>();
    auto report = (*recon)->reconstruct(left, right, *model);
    REQUIRE_FALSE(report.has_value());
}

TEST_CASE("bad reconstruction parameters are refused at creation") {
    sb::recon::ReconstructionParams p;
    p.control_points = 40;
    CHECK_FALSE(ThreadReconstructor::create(zed_mini(), p).has_value());
    p = {};
    p.trace_samples = 20;
    CHECK_FALSE(ThreadReconstructor::create(zed_mini(), p).has_value());
}

TEST_CASE("rigs with unequal principal points or a mirrored baseline reconstruct too") {
    for (const auto& stereo : {zed_mini(300.0, 63.0), zed_mini(-120.0, 63.0), zed_mini(0.0, -63.0)}) {
        auto recon = ThreadReconstructor::create(stereo, {});
        REQUIRE(recon.has_value());
        std::vector<Eigen::Vector2d> left, right;
        make_traces(stereo, 0.0, 5, left, right);
        auto model = std::make_unique<ThreadModel>();
        auto report = (*recon)->reconstruct(left, right, *model);
        REQUIRE(report.has_value());
        CHECK(report->accepted);
        CHECK(report->match_fraction > 0.9);
        CHECK(max_distance_to_ground_truth(*model) < 1.0);
    }
}

TEST_CASE("reconstruct allocates nothing after creation") {
    REQUIRE(sb::diag::alloc_hook_active());
    const auto stereo = zed_mini();
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.3, 11, left, right);
    auto model = std::make_unique<ThreadModel>();
    // With the detection maps too: both profiles, the maps' candidates and
    // the choice of the base.
    sb::ImageBuffer map_left = detection_map(stereo, 0), map_right = detection_map(stereo, 1);
    const sb::recon::DetectionMaps maps{map_left.view(), map_right.view(), 77};
    sb::diag::AllocCounterScope scope;
    auto report = (*recon)->reconstruct(left, right, *model);
    auto with_maps = (*recon)->reconstruct(left, right, *model, maps);
    const auto allocations = scope.thread_allocations();
    REQUIRE(report.has_value());
    CHECK(report->accepted);
    REQUIRE(with_maps.has_value());
    CHECK(with_maps->accepted);
    CHECK(allocations == 0);
}

TEST_CASE("a stretch the right trace runs in the other order still gets its depth from the row crossings") {
    // The two 2D tracers may order a stretch differently (a crossing taken
    // the other way, a gap bridged to another strand): here the right trace
    // runs its middle third backwards. The monotone parameter matching
    // cannot pair that stretch; the disparity profile along the left trace
    // finds its partners where the right spline crosses the same rows.
    const auto stereo = zed_mini();
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 11, left, right);
    std::reverse(right.begin() + 200, right.begin() + 400);
    auto run = [&](bool profile, double& worst, int& triangulated) {
        sb::recon::ReconstructionParams p;
        p.complete_along_rows = profile;
        auto recon = ThreadReconstructor::create(stereo, p);
        REQUIRE(recon.has_value());
        auto model = std::make_unique<ThreadModel>();
        auto report = (*recon)->reconstruct(left, right, *model);
        REQUIRE(report.has_value());
        REQUIRE(report->accepted);
        worst = max_distance_to_ground_truth(*model);
        triangulated = report->triangulated;
    };
    double worst_on = 0.0, worst_off = 0.0;
    int tri_on = 0, tri_off = 0;
    run(true, worst_on, tri_on);
    run(false, worst_off, tri_off);
    // Measured: 0.75 mm with the profile, 85 mm without (the middle paired
    // with the wrong part of the right trace).
    CHECK(worst_on < 2.0);
    CHECK(tri_on >= 190); // of the 200 left samples
    CHECK(worst_off > 10.0);
}

TEST_CASE("a stretch the right trace lacks gets its depth from the right detection map") {
    // The right tracer's merge may leave a strand out that its map shows:
    // here the right trace stops at 55% of the thread. The disparity profile
    // takes the map's crossings of each left row as candidates, so the rest
    // of the left trace still gets its depth.
    const auto stereo = zed_mini();
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 12, left, right);
    sb::ImageBuffer map = detection_map(stereo, 1);
    const sb::ImageView view = map.view();
    right.resize(right.size() * 55 / 100);
    auto run = [&](bool with_map, double& worst, int& triangulated, bool& accepted) {
        auto recon = ThreadReconstructor::create(stereo, {});
        REQUIRE(recon.has_value());
        auto model = std::make_unique<ThreadModel>();
        const sb::recon::DetectionMaps detection{sb::ImageView{}, with_map ? view : sb::ImageView{}, 77};
        auto report = (*recon)->reconstruct(left, right, *model, detection);
        REQUIRE(report.has_value());
        accepted = report->accepted;
        worst = accepted ? max_distance_to_ground_truth(*model) : -1.0;
        triangulated = report->triangulated;
    };
    double worst_map = 0.0, worst_trace = 0.0;
    int tri_map = 0, tri_trace = 0;
    bool ok_map = false, ok_trace = false;
    run(true, worst_map, tri_map, ok_map);
    run(false, worst_trace, tri_trace, ok_trace);
    INFO("with the map: " << tri_map << " samples, worst " << worst_map << " mm; trace alone: " << tri_trace << ", "
                          << worst_trace << " mm");
    // Measured: 198 samples and 1.09 mm with the map; the trace alone gives
    // 147 samples, and that model is rejected (its reprojection error).
    REQUIRE(ok_map);
    CHECK(tri_map >= 190); // of the 200 left samples
    CHECK(worst_map < 2.0);
    CHECK(tri_trace < 160);

    // A map that is not gray8 is refused, not read.
    sb::ImageBuffer rgb(1280, 720, sb::PixelFormat::rgb8);
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    auto model = std::make_unique<ThreadModel>();
    auto refused = (*recon)->reconstruct(left, right, *model, sb::recon::DetectionMaps{sb::ImageView{}, rgb.view(), 77});
    REQUIRE_FALSE(refused.has_value());
    CHECK(refused.error().code == sb::Errc::invalid_argument);
}

TEST_CASE("when the left trace left a stretch out that the right one kept, the model follows the right trace") {
    // The left tracer's merge may drop a strand that the right one keeps
    // (and the left map shows): here the left trace stops at 55% of the
    // thread, and the right trace runs backwards (the traces' orientation is
    // decided as always). The profile along the right trace, with the left
    // map's row crossings, gives the model that explains more of both maps,
    // so that one is kept, oriented as the left trace runs.
    const auto stereo = zed_mini();
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 13, left, right);
    left.resize(left.size() * 55 / 100);
    std::reverse(right.begin(), right.end());
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    auto model = std::make_unique<ThreadModel>();
    sb::ImageBuffer map_left = detection_map(stereo, 0), map_right = detection_map(stereo, 1);
    auto report = (*recon)->reconstruct(left, right, *model, sb::recon::DetectionMaps{map_left.view(), map_right.view(), 77});
    REQUIRE(report.has_value());
    REQUIRE(report->accepted);
    CHECK(report->right_based);
    CHECK(max_distance_to_ground_truth(*model) < 2.0);
    // Nearly the whole thread (about 150 mm), not the left trace's 55%.
    CHECK(model->arc_length.total_length() > 0.9 * [] {
        double length = 0.0;
        const auto gt = ground_truth(2000);
        for (std::size_t k = 1; k < gt.size(); ++k) length += (gt[k] - gt[k - 1]).norm();
        return length;
    }());
    // The 3D curve starts where the left trace does.
    const Eigen::Vector2d start = stereo.project(model->arc_length.point_at_arclength(model->curve, 0.0))->left;
    CHECK((start - left.front()).norm() < 5.0);
}

TEST_CASE("a stretch the left tracer bridged over no thread takes no depth from the bridge's row crossings") {
    // An occluder hides a stretch of the thread in the left view only; the
    // left tracer bridges the gap, but its bridge is not the thread (here it
    // bows 12 px away from it, as a join round the occluder's edge would).
    // The bridge's rows cross the right thread, and those crossings form a
    // continuous disparity profile 0-12 px off: depth off by up to 25 mm,
    // and the reprojection check cannot see it, because the model reprojects
    // onto the bridge in the left image and onto the thread in the right.
    // The left map shows no thread there, so the bridge's samples take no
    // candidates; the right trace, which saw the stretch, gives the model.
    const auto stereo = zed_mini();
    std::vector<Eigen::Vector2d> left, right;
    make_traces(stereo, 0.0, 14, left, right);
    // Hidden from 15% to 40% of the thread, the right model explains 12%
    // more of the maps than the left one and is taken for that; hidden to
    // 30%, 7% more, and it is taken because it also reprojects better.
    const int hidden_to_percent = GENERATE(40, 30);
    const std::size_t a = left.size() * 15 / 100, b = left.size() * static_cast<std::size_t>(hidden_to_percent) / 100;
    const Eigen::Vector2d pa = left[a], pb = left[b];
    const Eigen::Vector2d normal = Eigen::Vector2d(-(pb - pa).y(), (pb - pa).x()).normalized();
    double x_lo = 1e9, x_hi = -1e9;
    for (std::size_t k = a; k <= b; ++k) {
        x_lo = std::min(x_lo, left[k].x());
        x_hi = std::max(x_hi, left[k].x());
        const double u = static_cast<double>(k - a) / static_cast<double>(b - a);
        left[k] = pa + u * (pb - pa) + 12.0 * std::sin(3.14159265358979 * u) * normal;
    }
    sb::ImageBuffer map_left = detection_map(stereo, 0), map_right = detection_map(stereo, 1);
    // The occluder: no thread pixels over the hidden stretch's columns
    // (the thread runs left to right, so only that stretch is there).
    const sb::ImageView lv = map_left.view();
    for (int y = 0; y < lv.height; ++y)
        for (int x = static_cast<int>(x_lo) + 3; x <= static_cast<int>(x_hi) - 3; ++x) lv.row(y)[x] = 0;
    auto recon = ThreadReconstructor::create(stereo, {});
    REQUIRE(recon.has_value());
    auto model = std::make_unique<ThreadModel>();
    auto report = (*recon)->reconstruct(left, right, *model, sb::recon::DetectionMaps{lv, map_right.view(), 77});
    REQUIRE(report.has_value());
    REQUIRE(report->accepted);
    const double worst = max_distance_to_ground_truth(*model);
    INFO("hidden to " << hidden_to_percent << "%: worst " << worst << " mm, right-based " << report->right_based);
    // Measured: 3.1 mm (to 40%) and 2.9 mm (to 30%), both right-based.
    // Without the support test, to 40%: 42.7 mm and left-based (the
    // bridge's depth); with it but without dominance, to 30%: 4.9 mm and
    // left-based (the bridge's straight interpolation).
    CHECK(report->right_based);
    CHECK(worst < 4.0);
}
