#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <random>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/tracking/nearest_pixel_map.hpp"

using sb::track::NearestPixelMap;
using sb::PixelRect;

namespace {

// Brute force: squared distance from (x, y) to the nearest pixel of the box
// at or above the threshold, -1 for none.
double brute_force(const sb::ImageBuffer& img, int threshold, const PixelRect& box, int x, int y) {
    double best = -1.0;
    for (int v = box.y0; v < box.y1; ++v)
        for (int u = box.x0; u < box.x1; ++u)
            if (img.data()[static_cast<std::size_t>(v) * img.stride() + static_cast<std::size_t>(u)] >= threshold) {
                const double d = double(u - x) * (u - x) + double(v - y) * (v - y);
                if (best < 0.0 || d < best) best = d;
            }
    return best;
}

} // namespace

TEST_CASE("the nearest-pixel map is the exact Euclidean distance transform, with the nearest pixel") {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 12; ++trial) {
        const int w = 31 + trial * 3, h = 23 + trial * 2;
        sb::ImageBuffer img(w, h, sb::PixelFormat::gray8);
        const double density = trial % 3 == 0 ? 0.002 : trial % 3 == 1 ? 0.03 : 0.3;
        std::uniform_real_distribution<double> u01(0.0, 1.0);
        for (int i = 0; i < w * h; ++i) img.data()[i] = u01(rng) < density ? 200 : static_cast<std::uint8_t>(u01(rng) * 100);
        auto map = NearestPixelMap::create(w, h);
        REQUIRE(map.has_value());
        const PixelRect box = trial % 2 == 0 ? PixelRect{0, 0, w, h} : PixelRect{3, 2, w - 5, h - 4};
        auto count = (*map)->compute(img.view(), 150, box);
        REQUIRE(count.has_value());
        int expected_count = 0;
        for (int y = box.y0; y < box.y1; ++y)
            for (int x = box.x0; x < box.x1; ++x) expected_count += img.data()[y * w + x] >= 150 ? 1 : 0;
        CHECK(*count == expected_count);
        for (int y = box.y0; y < box.y1; ++y)
            for (int x = box.x0; x < box.x1; ++x) {
                const double expected = brute_force(img, 150, box, x, y);
                const auto n = (*map)->nearest(x, y);
                REQUIRE(n.found == (expected >= 0.0));
                if (!n.found) continue;
                // The pixel it names is mask, and as near as the nearest.
                REQUIRE(img.data()[static_cast<int>(n.pixel.y()) * w + static_cast<int>(n.pixel.x())] >= 150);
                REQUIRE(n.distance_px * n.distance_px == Approx(expected).margin(1e-9));
                REQUIRE((*map)->squared_distance_at(x, y) == Approx(expected).margin(1e-4));
            }
        // Outside the box nothing is known.
        if (box.x0 > 0) CHECK_FALSE((*map)->nearest(0, box.y0).found);
    }
}

TEST_CASE("the nearest-pixel map rounds sub-pixel queries to the pixel that contains them") {
    sb::ImageBuffer img(20, 10, sb::PixelFormat::gray8);
    img.data()[5 * 20 + 10] = 255;
    auto map = NearestPixelMap::create(20, 10);
    REQUIRE(map.has_value());
    REQUIRE((*map)->compute(img.view(), 100, {0, 0, 20, 10}).value() == 1);
    const auto n = (*map)->nearest(13.4, 5.49);
    REQUIRE(n.found);
    CHECK(n.pixel == Eigen::Vector2d(10, 5));
    CHECK(n.distance_px == Approx(std::hypot(3.4, 0.49)));
    CHECK_FALSE((*map)->nearest(std::nan(""), 1.0).found);
    CHECK_FALSE((*map)->nearest(-0.6, 1.0).found);
}

TEST_CASE("the nearest-pixel map refuses bad input and does not allocate") {
    auto map = NearestPixelMap::create(64, 48);
    REQUIRE(map.has_value());
    sb::ImageBuffer rgb(64, 48, sb::PixelFormat::rgb8), big(65, 48, sb::PixelFormat::gray8), ok(64, 48, sb::PixelFormat::gray8);
    CHECK((*map)->compute(rgb.view(), 100, {0, 0, 64, 48}).error().code == sb::Errc::invalid_argument);
    CHECK((*map)->compute(big.view(), 100, {0, 0, 65, 48}).error().code == sb::Errc::invalid_argument);
    CHECK((*map)->compute(ok.view(), 0, {0, 0, 64, 48}).error().code == sb::Errc::invalid_argument);
    CHECK_FALSE(NearestPixelMap::create(0, 10).has_value());
    // An empty box and a box beyond the image are clipped, not errors.
    CHECK((*map)->compute(ok.view(), 100, {10, 10, 5, 5}).value() == 0);
    CHECK((*map)->compute(ok.view(), 100, {-100, -100, 1000, 1000}).value() == 0);
    CHECK((*map)->roi().x1 == 64);
    ok.data()[100] = 255;
    sb::diag::AllocCounterScope scope;
    for (int i = 0; i < 3; ++i) REQUIRE((*map)->compute(ok.view(), 100, {0, 0, 64, 48}).value() == 1);
    CHECK((*map)->nearest(30, 30).found);
    CHECK(scope.thread_allocations() == 0);
}
