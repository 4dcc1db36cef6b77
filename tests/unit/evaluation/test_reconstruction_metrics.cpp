// The figures of `suturebox eval reconstruction`, on hand-computed cases: a
// rectified rig with fx = fy = 500, cx = 320, cy = 240, baseline 0.06 m, and
// a straight thread at depth 1 m on image row 290, so every curve point
// projects onto a pixel centre (u = 220 + k in the left image, 190 + k in
// the right one).
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "reconstruction_metrics.hpp"

using sb::eval::MaskIndex;

namespace {

constexpr int kW = 640, kH = 480;

sb::RectifiedStereo rig() {
    Eigen::Matrix<double, 3, 4> P1, P2;
    P1 << 500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0;
    P2 << 500, 0, 320, -500 * 0.06, 0, 500, 240, 0, 0, 0, 1, 0;
    auto s = sb::RectifiedStereo::from_projections(P1, P2);
    REQUIRE(s);
    return *s;
}

/// Points (x, y, 1) for x = x0 + 0.002 k, k = 0..n-1 (y = 0.1: row 290).
Eigen::MatrixX3d line3d(double x0, int n, double y = 0.1) {
    Eigen::MatrixX3d c(n, 3);
    for (int k = 0; k < n; ++k) c.row(k) << x0 + 0.002 * k, y, 1.0;
    return c;
}

/// A gray8 mask with row `row` set from column c0 to c1 (inclusive).
sb::ImageBuffer row_mask(int row, int c0, int c1) {
    sb::ImageBuffer m(kW, kH, sb::PixelFormat::gray8);
    for (int x = c0; x <= c1; ++x) m.data()[static_cast<std::size_t>(row) * kW + static_cast<std::size_t>(x)] = 255;
    return m;
}

double brute_distance(const std::vector<Eigen::Vector2i>& pixels, const Eigen::Vector2d& p) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& q : pixels) best = std::min(best, (q.cast<double>() - p).norm());
    return best;
}

} // namespace

TEST_CASE("segment and polyline distances, polyline length") {
    using V2 = Eigen::Vector2d;
    CHECK(sb::eval::segment_distance(V2(1, 1), V2(0, 0), V2(2, 0)) == Approx(1.0));
    CHECK(sb::eval::segment_distance(V2(5, 4), V2(0, 0), V2(2, 0)) == Approx(5.0)); // past the end: (3, 4)
    CHECK(sb::eval::segment_distance(V2(3, 4), V2(0, 0), V2(0, 0)) == Approx(5.0)); // degenerate segment
    Eigen::MatrixX3d poly(3, 3);
    poly << 0, 0, 0, 3, 4, 0, 3, 4, 12;
    CHECK(sb::eval::polyline_length(poly) == Approx(17.0));
    CHECK(sb::eval::polyline_distance(Eigen::Vector3d(3, 4, 6) + Eigen::Vector3d(2, 0, 0), poly) == Approx(2.0));
    CHECK(sb::eval::polyline_length(Eigen::MatrixX3d(1, 3)) == 0.0);
    CHECK(std::isinf(sb::eval::polyline_distance(Eigen::Vector3d::Zero(), Eigen::MatrixX3d(0, 3))));
}

TEST_CASE("mask distance is exact, inside and outside the image") {
    sb::ImageBuffer m(kW, kH, sb::PixelFormat::gray8);
    m.data()[0] = 200; // pixel (0, 0)
    m.data()[static_cast<std::size_t>(100) * kW + 300] = 128; // (300, 100); 127 is not thread:
    m.data()[static_cast<std::size_t>(10) * kW + 10] = 127;
    const MaskIndex idx(m.view());
    REQUIRE(idx.pixel_count() == 2);
    CHECK(idx.distance(Eigen::Vector2d(-3, -4)) == Approx(5.0));          // outside, up-left
    CHECK(idx.distance(Eigen::Vector2d(300, -50)) == Approx(150.0));      // outside, above
    CHECK(idx.distance(Eigen::Vector2d(2000, 100)) == Approx(1700.0));    // far outside, right
    CHECK(idx.distance(Eigen::Vector2d(300.5, 100.25)) == Approx(std::hypot(0.5, 0.25)));
    CHECK(idx.distance(Eigen::Vector2d(10, 10)) == Approx(std::hypot(10, 10)));
    CHECK(std::isinf(MaskIndex(sb::ImageBuffer(8, 8, sb::PixelFormat::gray8).view()).distance(Eigen::Vector2d(1, 1))));

    // Random masks and points: the same figure as the exhaustive search.
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-100.0, kW + 100.0), v(-100.0, kH + 100.0);
    for (int round = 0; round < 5; ++round) {
        sb::ImageBuffer r(kW, kH, sb::PixelFormat::gray8);
        std::vector<Eigen::Vector2i> pixels;
        const int n = 1 + round * 40;
        for (int i = 0; i < n; ++i) {
            const int x = static_cast<int>(rng() % kW), y = static_cast<int>(rng() % kH);
            r.data()[static_cast<std::size_t>(y) * kW + static_cast<std::size_t>(x)] = 255;
            pixels.emplace_back(x, y);
        }
        const MaskIndex ri(r.view());
        for (int i = 0; i < 300; ++i) {
            const Eigen::Vector2d p(u(rng), v(rng));
            CHECK(ri.distance(p) == Approx(brute_distance(pixels, p)).margin(1e-12));
        }
    }
}

TEST_CASE("a curve on the thread: zero error and full coverage") {
    const auto stereo = rig();
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    sb::ImageBuffer mr = row_mask(290, 190, 390);
    const MaskIndex il(ml.view()), ir(mr.view());
    const Eigen::MatrixX3d gt = line3d(-0.2, 201);
    sb::eval::FrameTruth truth{&il, &ir, &gt};
    const auto s = sb::eval::score_frame(stereo, gt, truth);
    CHECK(s.images_scored == 2);
    CHECK(s.reprojection_points == 402);
    CHECK(s.reprojection_mean_px() == Approx(0.0).margin(1e-9));
    CHECK(s.reprojection_max_px == Approx(0.0).margin(1e-9));
    CHECK(s.gt_pixels == 402);
    CHECK(s.gt_pixels_covered == 402);
    CHECK(s.coverage() == 1.0);
    CHECK(s.model_to_gt_sum == Approx(0.0).margin(1e-12));
    CHECK(s.gt_to_model_sum == Approx(0.0).margin(1e-12));
    CHECK(s.model_length == Approx(0.4));
    CHECK(s.gt_length == Approx(0.4));
}

TEST_CASE("a curve shifted by 3 px: 3 px error and no coverage") {
    const auto stereo = rig();
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    sb::ImageBuffer mr = row_mask(290, 190, 390);
    const MaskIndex il(ml.view()), ir(mr.view());
    const Eigen::MatrixX3d gt = line3d(-0.2, 201);
    const Eigen::MatrixX3d model = line3d(-0.2, 201, 0.1 + 3.0 / 500.0); // row 293
    sb::eval::FrameTruth truth{&il, &ir, &gt};
    const auto s = sb::eval::score_frame(stereo, model, truth);
    CHECK(s.reprojection_mean_px() == Approx(3.0));
    CHECK(s.reprojection_max_px == Approx(3.0));
    CHECK(s.gt_pixels_covered == 0);
    CHECK(s.coverage() == 0.0);
    // 3D: 6 mm off the gt line everywhere.
    CHECK(s.model_to_gt_sum / static_cast<double>(s.model_points) == Approx(0.006));
    CHECK(s.gt_to_model_max == Approx(0.006));
    // 2 px instead: still within the radius (<=), full coverage.
    const auto s2 = sb::eval::score_frame(stereo, line3d(-0.2, 201, 0.1 + 2.0 / 500.0), truth);
    CHECK(s2.coverage() == 1.0);
    CHECK(s2.reprojection_mean_px() == Approx(2.0));
}

TEST_CASE("a curve over half the thread: half coverage, the miss shows gt -> model") {
    const auto stereo = rig();
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    sb::ImageBuffer mr = row_mask(290, 190, 390);
    const MaskIndex il(ml.view()), ir(mr.view());
    const Eigen::MatrixX3d gt = line3d(-0.2, 201);
    const Eigen::MatrixX3d half = line3d(-0.2, 101); // x -0.2..0: u 220..320 (left)
    sb::eval::FrameTruth truth{&il, &ir, &gt};
    const auto s = sb::eval::score_frame(stereo, half, truth);
    CHECK(s.reprojection_mean_px() == Approx(0.0).margin(1e-9));
    // Columns 220..322 of 220..420 are within 2 px of a polyline ending at 320, in both images.
    CHECK(s.gt_pixels_covered == 2 * 103);
    CHECK(s.coverage() == Approx(206.0 / 402.0));
    // Model points lie on the gt: 0; gt points past x = 0 are x away: sum 0.002 * (1 + ... + 100).
    CHECK(s.model_to_gt_sum == Approx(0.0).margin(1e-12));
    CHECK(s.gt_to_model_sum / static_cast<double>(s.gt_points) == Approx(0.002 * 5050.0 / 201.0));
    CHECK(s.gt_to_model_max == Approx(0.2));
    CHECK(s.model_length == Approx(0.2));
    // Length error: |0.2 - 0.4| = 0.2 m = 200 mm, 50 %.
    sb::eval::TierTable table;
    table.add(2, s, 1000.0); // m -> mm
    const auto& g = table.groups[2];
    CHECK(g.length_abs_mean() == Approx(200.0));
    CHECK(g.length_rel_mean() == Approx(0.5));
    CHECK(g.gt_to_model_max_value() == Approx(200.0));
    CHECK(table.groups[0].scored == 1);
    CHECK(table.groups[1].frames == 0);
    CHECK(std::isnan(table.groups[1].reprojection_mean_px()));
}

TEST_CASE("frames without masks or gt_curve are counted, not scored, and rejections count per tier") {
    const auto stereo = rig();
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    sb::ImageBuffer empty(kW, kH, sb::PixelFormat::gray8);
    const MaskIndex il(ml.view()), ie(empty.view());
    const Eigen::MatrixX3d model = line3d(-0.2, 201);
    sb::eval::FrameTruth truth{&il, nullptr, nullptr};
    const auto s = sb::eval::score_frame(stereo, model, truth);
    CHECK(s.images_scored == 1);
    CHECK(s.images_without_mask == 1);
    CHECK(s.reprojection_points == 201);
    CHECK(!s.has_gt_curve);
    sb::eval::FrameTruth none{&ie, nullptr, nullptr};
    const auto e = sb::eval::score_frame(stereo, model, none);
    CHECK(e.images_scored == 0);
    CHECK(e.images_with_empty_mask == 1);
    CHECK(std::isnan(e.reprojection_mean_px()));
    CHECK(std::isnan(e.coverage()));

    sb::eval::TierTable table;
    table.add(3, s, 1.0);
    table.add(0, e, 1.0); // no tier: overall only
    table.add_rejected(3);
    table.add_rejected(3);
    CHECK(table.groups[3].frames == 3);
    CHECK(table.groups[3].rejected == 2);
    CHECK(table.groups[3].rejected_fraction() == Approx(2.0 / 3.0));
    CHECK(table.groups[3].frames_without_gt_curve == 1);
    CHECK(std::isnan(table.groups[3].model_to_gt_mean()));
    CHECK(table.groups[0].frames == 4);
    CHECK(table.groups[0].images_with_empty_mask == 1);
    CHECK(table.groups[0].reprojection_mean_px() == Approx(0.0).margin(1e-9));
}

TEST_CASE("points behind the cameras are counted and left out of the polyline") {
    const auto stereo = rig();
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    sb::ImageBuffer mr = row_mask(290, 190, 390);
    const MaskIndex il(ml.view()), ir(mr.view());
    Eigen::MatrixX3d model = line3d(-0.2, 201);
    model(100, 2) = -1.0; // one point behind
    sb::eval::FrameTruth truth{&il, &ir, nullptr};
    const auto s = sb::eval::score_frame(stereo, model, truth);
    CHECK(s.points_behind_camera == 1);
    CHECK(s.reprojection_points == 400);
    CHECK(s.reprojection_mean_px() == Approx(0.0).margin(1e-9));
    // The two segments at u = 320 are gone, but columns 319..321 stay within 2 px of their neighbours.
    CHECK(s.coverage() == 1.0);
}

TEST_CASE("overlay colours run blue -> green -> red along t") {
    CHECK(sb::eval::parameter_colour(0.0) == std::array<std::uint8_t, 3>{0, 0, 255});
    CHECK(sb::eval::parameter_colour(0.5) == std::array<std::uint8_t, 3>{0, 255, 0});
    CHECK(sb::eval::parameter_colour(1.0) == std::array<std::uint8_t, 3>{255, 0, 0});
    sb::ImageBuffer img(kW, kH, sb::PixelFormat::rgb8);
    sb::ImageBuffer ml = row_mask(290, 220, 420);
    const MaskIndex il(ml.view());
    std::vector<Eigen::Vector2d> pts = {{220, 100}, {420, 100}, {1e12, -1e12}};
    sb::eval::draw_overlay(img.view(), &il, pts, {}); // a huge point must not break the drawing
    const auto px = [&](int x, int y, int c) { return img.data()[(static_cast<std::size_t>(y) * kW + x) * 3 + c]; };
    CHECK(px(300, 100, 2) > 100); // first segment: t = 0.25, blue and green
    CHECK(px(300, 100, 1) > 100);
    CHECK(px(300, 290, 0) > 0);   // gt mask tinted yellow
    CHECK(px(300, 290, 2) == 0);
    CHECK(px(300, 200, 0) == 0);  // elsewhere untouched
}
