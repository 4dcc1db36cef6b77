// TilePlanner: the tile geometry of the network detector (OpenCV-free).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "suturebox/detection/tile_planner.hpp"

using sb::detect::PixelRect;
using sb::detect::TileGeometry;
using sb::detect::TileOrigin;
using sb::detect::TilePlanner;

namespace {

bool in_some_inner(const TilePlanner& p, const std::vector<TileOrigin>& tiles, int x, int y) {
    for (const auto& o : tiles)
        if (p.inner_region(o).contains(x, y)) return true;
    return false;
}

/// Points every 0.25 px along the polyline, inside the image.
std::vector<std::pair<double, double>> dense(const std::vector<float>& xy, int w, int h) {
    std::vector<std::pair<double, double>> pts;
    for (std::size_t i = 0; i + 3 < xy.size(); i += 2) {
        const double ax = xy[i], ay = xy[i + 1], bx = xy[i + 2], by = xy[i + 3];
        const int n = static_cast<int>(std::ceil(std::hypot(bx - ax, by - ay) * 4)) + 1;
        for (int k = 0; k <= n; ++k) {
            const double x = ax + (bx - ax) * k / n, y = ay + (by - ay) * k / n;
            if (x >= 0 && x < w && y >= 0 && y < h) pts.emplace_back(x, y);
        }
    }
    return pts;
}

void check_tiles_inside(const TilePlanner& p, const std::vector<TileOrigin>& tiles) {
    const auto& g = p.geometry();
    for (const auto& o : tiles) {
        REQUIRE(o.x >= 0);
        REQUIRE(o.y >= 0);
        REQUIRE(o.x + g.tile <= g.image_width);
        REQUIRE(o.y + g.tile <= g.image_height);
    }
}

} // namespace

TEST_CASE("tile planner refuses impossible geometry") {
    CHECK_FALSE(TilePlanner::create(TileGeometry{100, 100, 32, -1}, 4));
    CHECK_FALSE(TilePlanner::create(TileGeometry{100, 100, 10, 4}, 4)); // inner side 2
    CHECK_FALSE(TilePlanner::create(TileGeometry{31, 100, 32, 4}, 4));
    CHECK_FALSE(TilePlanner::create(TileGeometry{100, 31, 32, 4}, 4));
    CHECK_FALSE(TilePlanner::create(TileGeometry{100, 100, 32, 4}, 0));
    CHECK(TilePlanner::create(TileGeometry{32, 32, 32, 4}, 1));
}

TEST_CASE("tile planner grid's inner regions cover every pixel") {
    for (const auto& g : {TileGeometry{1280, 720, 64, 4}, TileGeometry{1280, 720, 32, 4}, TileGeometry{100, 77, 32, 4},
                          TileGeometry{32, 32, 32, 4}, TileGeometry{33, 95, 32, 0}, TileGeometry{101, 64, 31, 5}}) {
        auto p = TilePlanner::create(g, 1);
        REQUIRE(p);
        check_tiles_inside(*p, p->grid());
        std::vector<int> hits(static_cast<std::size_t>(g.image_width) * static_cast<std::size_t>(g.image_height), 0);
        for (const auto& o : p->grid()) {
            const PixelRect r = p->inner_region(o);
            for (int y = r.y0; y < r.y1; ++y)
                for (int x = r.x0; x < r.x1; ++x) ++hits[static_cast<std::size_t>(y) * static_cast<std::size_t>(g.image_width) + static_cast<std::size_t>(x)];
        }
        int uncovered = 0;
        for (int h : hits) uncovered += h == 0;
        CHECK(uncovered == 0);
    }
    auto p = TilePlanner::create(TileGeometry{1280, 720, 64, 4}, 1);
    REQUIRE(p);
    CHECK(p->grid().size() == 23u * 13u); // 1 + ceil(1216 / 56) by 1 + ceil(656 / 56)
}

TEST_CASE("tile planner covers every polyline point when the budget suffices") {
    const TileGeometry g{640, 480, 32, 4};
    auto p = TilePlanner::create(g, 64);
    REQUIRE(p);
    const std::vector<std::vector<float>> lines = {
        {10.f, 10.f, 600.f, 20.f},                                     // along the rows
        {320.f, 5.f, 321.f, 470.f},                                    // down the columns
        {50.f, 400.f, 200.f, 100.f, 260.f, 300.f, 500.f, 90.f},        // zig-zag
        {0.f, 0.f, 639.9f, 479.9f},                                    // corner to corner
        {100.f, 100.f, 130.f, 105.f, 100.f, 110.f, 131.f, 115.f},      // tight back and forth
        {300.f, 200.f},                                                // a single point
    };
    for (const auto& xy : lines) {
        const auto& tiles = p->plan_along(xy.data(), static_cast<int>(xy.size() / 2));
        CHECK(tiles.size() == 64u);
        check_tiles_inside(*p, tiles);
        CHECK_FALSE(p->along_report().budget_exhausted());
        CHECK(p->along_report().uncovered_length_px == 0.0);
        if (xy.size() == 2) CHECK(in_some_inner(*p, tiles, 300, 200));
        for (const auto& [x, y] : dense(xy, g.image_width, g.image_height)) {
            INFO("point " << x << ", " << y);
            REQUIRE(in_some_inner(*p, tiles, static_cast<int>(std::floor(x)), static_cast<int>(std::floor(y))));
        }
    }
}

TEST_CASE("tile planner places centres one step apart and widens with spare tiles") {
    const TileGeometry g{640, 480, 32, 4};
    auto p = TilePlanner::create(g, 16);
    REQUIRE(p);
    const std::vector<float> xy = {100.f, 240.f, 100.f + 3 * 22.f, 240.f}; // 3 steps of 22 px
    const auto& tiles = p->plan_along(xy.data(), 2);
    CHECK(p->along_step() == 22);
    CHECK(p->along_report().tiles_needed == 4);
    CHECK(p->along_report().tiles_on_polyline == 4);
    CHECK(p->along_report().length_px == Approx(66.0));
    // Spare tiles: a neighbour on each side of each polyline tile, then repeats.
    CHECK(tiles[4].y == tiles[0].y - 24);
    CHECK(tiles[5].y == tiles[0].y + 24);
    CHECK(tiles[4].x == tiles[0].x);
    CHECK(tiles[12].x == tiles[0].x);
    CHECK(tiles[12].y == tiles[0].y);
}

TEST_CASE("tile planner reports budget exhaustion and covers the start first") {
    const TileGeometry g{1280, 720, 32, 4};
    auto p = TilePlanner::create(g, 8);
    REQUIRE(p);
    const std::vector<float> xy = {10.f, 360.f, 1270.f, 360.f}; // 1260 px: centres at 0, 22, ..., 1254
    const auto& tiles = p->plan_along(xy.data(), 2);
    const auto& r = p->along_report();
    CHECK(r.budget_exhausted());
    CHECK(r.tiles_on_polyline == 8);
    CHECK(r.tiles_needed == 58); // the last 6 px lie within half a step of 1254
    CHECK(r.length_px == Approx(1260.0));
    CHECK(r.uncovered_length_px == Approx(1260.0 - 7 * 22.0 - 11.0));
    // The start (the needle end) is covered, the far end is not.
    CHECK(in_some_inner(*p, tiles, 10, 360));
    CHECK(in_some_inner(*p, tiles, 10 + 7 * 22 + 10, 360));
    CHECK_FALSE(in_some_inner(*p, tiles, 600, 360));
}

TEST_CASE("tile planner clips polylines partly outside the image") {
    const TileGeometry g{320, 240, 32, 4};
    auto p = TilePlanner::create(g, 32);
    REQUIRE(p);
    // Starts left of the image, crosses it, leaves at the top, re-enters, ends below.
    const std::vector<float> xy = {-100.f, 120.f, 160.f, 120.f, 200.f, -50.f, 250.f, 100.f, 250.f, 400.f};
    const auto& tiles = p->plan_along(xy.data(), 5);
    check_tiles_inside(*p, tiles);
    CHECK_FALSE(p->along_report().budget_exhausted());
    const double first = 160.0 + std::hypot(40.0, 170.0) * (120.0 / 170.0); // (0,120)->(160,120)->(188,0)
    const double second = std::hypot(50.0, 150.0) * (100.0 / 150.0) + 140.0;  // (217,0)->(250,100)->(250,240)
    CHECK(p->along_report().length_px == Approx(first + second).epsilon(1e-3));
    for (const auto& [x, y] : dense(xy, g.image_width, g.image_height)) {
        INFO("point " << x << ", " << y);
        REQUIRE(in_some_inner(*p, tiles, static_cast<int>(std::floor(x)), static_cast<int>(std::floor(y))));
    }
    // Entirely outside, empty, or broken by NaN: still exactly the budget, no failure.
    const std::vector<float> outside = {-10.f, -10.f, -50.f, 500.f};
    CHECK(p->plan_along(outside.data(), 2).size() == 32u);
    CHECK(p->along_report().tiles_needed == 0);
    CHECK(p->plan_along(nullptr, 0).size() == 32u);
    const std::vector<float> broken = {10.f, 10.f, NAN, 5.f, 100.f, 100.f, 120.f, 100.f};
    p->plan_along(broken.data(), 4);
    CHECK(p->along_report().length_px == Approx(20.0));
}
