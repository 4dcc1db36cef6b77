// The HSV baseline detector, its oracle tuner and the mask metrics.
#include <catch2/catch.hpp>

#include "suturebox/detection/hsv_threshold.hpp"
#include "suturebox/detection/mask_metrics.hpp"

namespace {

using sb::ImageBuffer;
using sb::PixelFormat;

void fill_rgb(ImageBuffer& img, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            std::uint8_t* p = img.view().row(y) + 3 * x;
            p[0] = r, p[1] = g, p[2] = b;
        }
}

void set_rgb(ImageBuffer& img, int x, int y, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    std::uint8_t* p = img.view().row(y) + 3 * x;
    p[0] = r, p[1] = g, p[2] = b;
}

/// A 64x48 red scene with a beige horizontal thread on row 20 (its truth
/// mask in `truth`) and, when `glare`, a white-ish patch that a colour
/// threshold cannot tell from the thread.
void scene(ImageBuffer& rgb, ImageBuffer& truth, bool glare) {
    fill_rgb(rgb, 170, 30, 35);
    std::fill(truth.data(), truth.data() + truth.size_bytes(), std::uint8_t{0});
    for (int x = 4; x < 60; ++x) {
        set_rgb(rgb, x, 20, 225, 210, 180);
        truth.view().row(20)[x] = 255;
    }
    if (glare)
        for (int y = 30; y < 40; ++y)
            for (int x = 10; x < 30; ++x) set_rgb(rgb, x, y, 230, 215, 185);
}

} // namespace

TEST_CASE("mask metrics count true and false pixels") {
    ImageBuffer p(4, 1, PixelFormat::gray8), t(4, 1, PixelFormat::gray8);
    const std::uint8_t pv[] = {255, 255, 0, 0}, tv[] = {255, 0, 200, 0};
    std::copy(pv, pv + 4, p.data());
    std::copy(tv, tv + 4, t.data());
    auto c = sb::detect::compare_masks(p.view(), t.view());
    REQUIRE(c);
    CHECK(c->true_positive == 1);
    CHECK(c->false_positive == 1);
    CHECK(c->false_negative == 1);
    CHECK(c->iou() == Approx(1.0 / 3.0));
    CHECK(c->precision() == Approx(0.5));
    CHECK(c->recall() == Approx(0.5));
    CHECK(sb::detect::MaskCounts{}.iou() == 1.0);
}

TEST_CASE("mask metrics refuse masks of another size or format") {
    ImageBuffer a(4, 2, PixelFormat::gray8), b(4, 3, PixelFormat::gray8), c(4, 2, PixelFormat::rgb8);
    CHECK_FALSE(sb::detect::compare_masks(a.view(), b.view()));
    CHECK_FALSE(sb::detect::compare_masks(a.view(), c.view()));
    CHECK_FALSE(sb::detect::compare_masks(a.view(), sb::ImageView{}));
}

TEST_CASE("hsv detector marks the beige thread and not the red background") {
    ImageBuffer rgb(64, 48, PixelFormat::rgb8), truth(64, 48, PixelFormat::gray8), mask(64, 48, PixelFormat::gray8);
    scene(rgb, truth, false);
    auto det = sb::detect::HsvThresholdDetector::create(64, 48, sb::detect::HsvRange{});
    REQUIRE(det);
    REQUIRE(det->detect(rgb.view(), mask.view()));
    auto c = sb::detect::compare_masks(mask.view(), truth.view());
    REQUIRE(c);
    CHECK(c->iou() == 1.0);
}

TEST_CASE("hsv detector refuses bad ranges and images") {
    sb::detect::HsvRange bad;
    bad.h_max = 180;
    CHECK_FALSE(sb::detect::HsvThresholdDetector::create(64, 48, bad));
    bad = {};
    bad.s_min = 100;
    bad.s_max = 50;
    CHECK_FALSE(sb::detect::HsvThresholdDetector::create(64, 48, bad));
    CHECK_FALSE(sb::detect::HsvThresholdDetector::create(0, 48, {}));
    auto det = sb::detect::HsvThresholdDetector::create(64, 48, {});
    REQUIRE(det);
    ImageBuffer gray(64, 48, PixelFormat::gray8), rgb(64, 48, PixelFormat::rgb8), small(32, 48, PixelFormat::gray8);
    CHECK_FALSE(det->detect(gray.view(), gray.view()));
    CHECK_FALSE(det->detect(rgb.view(), small.view()));
}

TEST_CASE("hsv range hue wraps when h_min is above h_max") {
    const sb::detect::HsvRange red{170, 10, 0, 255, 0, 255};
    CHECK(red.contains(175, 100, 100));
    CHECK(red.contains(5, 100, 100));
    CHECK_FALSE(red.contains(90, 100, 100));
}

TEST_CASE("hsv tuner finds a perfect threshold for a clean scene and is bounded by glare") {
    ImageBuffer rgb(64, 48, PixelFormat::rgb8), truth(64, 48, PixelFormat::gray8), mask(64, 48, PixelFormat::gray8);
    scene(rgb, truth, false);
    sb::detect::HsvThresholdTuner clean;
    REQUIRE(clean.add(rgb.view(), truth.view()));
    auto best = clean.best();
    REQUIRE(best);
    CHECK(best->counts.iou() == 1.0);
    // The tuned box, applied at full resolution, scores what the tuner said.
    auto det = sb::detect::HsvThresholdDetector::create(64, 48, best->range);
    REQUIRE(det);
    REQUIRE(det->detect(rgb.view(), mask.view()));
    CHECK(sb::detect::compare_masks(mask.view(), truth.view())->iou() == 1.0);

    // 200 glare pixels of the thread's colour: no box can separate them, so
    // the best IoU is 56 / (56 + 200) or the thread is given up.
    scene(rgb, truth, true);
    sb::detect::HsvThresholdTuner hard;
    REQUIRE(hard.add(rgb.view(), truth.view()));
    best = hard.best();
    REQUIRE(best);
    CHECK(best->counts.iou() == Approx(56.0 / 256.0));
}

TEST_CASE("hsv tuner without thread pixels is an error") {
    ImageBuffer rgb(8, 8, PixelFormat::rgb8), truth(8, 8, PixelFormat::gray8);
    fill_rgb(rgb, 10, 10, 10);
    sb::detect::HsvThresholdTuner t;
    CHECK_FALSE(t.best());
    REQUIRE(t.add(rgb.view(), truth.view()));
    CHECK_FALSE(t.best());
    ImageBuffer other(8, 4, PixelFormat::gray8);
    CHECK_FALSE(t.add(rgb.view(), other.view()));
}
