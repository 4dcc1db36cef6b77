// LUV labels: the UV image's glow becomes a label by threshold, centre-line
// thinning (or not) and small-component removal.
#include <catch2/catch.hpp>

#include <cmath>

#include "suturebox/detection/uv_labeler.hpp"

namespace {

using sb::ImageBuffer;
using sb::PixelFormat;
using sb::detect::UvLabelConfig;
using sb::detect::UvLabeler;

constexpr int kW = 64, kH = 48;

/// A dark violet UV scene with a glowing line through (x0,y0)-(x1,y1): a
/// Gaussian glow profile across the line (sigma 0.8 px, like the blurred
/// one-pixel thread of the simulator), `amplitude` in the green channel.
void glow_line(ImageBuffer& uv, double x0, double y0, double x1, double y1, double amplitude) {
    const double dx = x1 - x0, dy = y1 - y0, len = std::hypot(dx, dy);
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            const double t = std::clamp(((x - x0) * dx + (y - y0) * dy) / (len * len), 0.0, 1.0);
            const double d = std::hypot(x - (x0 + t * dx), y - (y0 + t * dy));
            const double g = amplitude * std::exp(-0.5 * d * d / 0.64);
            std::uint8_t* p = uv.view().row(y) + 3 * x;
            p[0] = static_cast<std::uint8_t>(std::min(255.0, 20 + 0.4 * g));
            p[1] = static_cast<std::uint8_t>(std::min(255.0, std::max<double>(p[1], 14 + g)));
            p[2] = static_cast<std::uint8_t>(std::min(255.0, 33 + 0.6 * g));
        }
}

void fill_background(ImageBuffer& uv) {
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            std::uint8_t* p = uv.view().row(y) + 3 * x;
            p[0] = 20, p[1] = 14, p[2] = 33;
        }
}

int count(const ImageBuffer& m) {
    int n = 0;
    for (std::size_t i = 0; i < m.size_bytes(); ++i) n += m.data()[i] == 255;
    return n;
}

} // namespace

TEST_CASE("centre-line labels mark the glow's ridge: one pixel across a thin thread") {
    ImageBuffer uv(kW, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8);
    fill_background(uv);
    glow_line(uv, 5, 20.3, 58, 20.3, 120);
    auto l = UvLabeler::create(kW, kH, UvLabelConfig{});
    REQUIRE(l);
    REQUIRE(l->label(uv.view(), label.view()));
    for (int x = 8; x < 56; ++x) {
        CHECK(label.view().row(20)[x] == 255);
        CHECK(label.view().row(19)[x] == 0);
        CHECK(label.view().row(21)[x] == 0);
    }
    // Along the line one pixel per column; the round glow at each end adds
    // a few ridge pixels, all within a pixel of the line's ends.
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
            if (label.view().row(y)[x] == 255) {
                CHECK(std::abs(y - 20) <= (x >= 8 && x < 56 ? 0 : 2));
                CHECK(x >= 4);
                CHECK(x <= 59);
            }
    CHECK(count(label) <= 54 + 2 * 6);
}

TEST_CASE("centre-line labels follow a diagonal thread with about one pixel per column") {
    ImageBuffer uv(kW, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8);
    fill_background(uv);
    glow_line(uv, 6, 6, 46, 38.5, 120);
    auto l = UvLabeler::create(kW, kH, UvLabelConfig{});
    REQUIRE(l);
    REQUIRE(l->label(uv.view(), label.view()));
    int columns_hit = 0;
    for (int x = 8; x < 44; ++x) {
        int in_column = 0;
        for (int y = 0; y < kH; ++y) {
            if (label.view().row(y)[x] != 255) continue;
            ++in_column;
            // Every labelled pixel lies within a pixel of the true line.
            const double yl = 6 + (x - 6) * 32.5 / 40.0;
            CHECK(std::abs(y - yl) <= 1.0);
        }
        columns_hit += in_column > 0;
        CHECK(in_column <= 2);
    }
    CHECK(columns_hit == 36);
}

TEST_CASE("blob labels keep the whole glow above the threshold (the paper's rule)") {
    ImageBuffer uv(kW, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8);
    fill_background(uv);
    glow_line(uv, 5, 20.0, 58, 20.0, 120);
    UvLabelConfig c;
    c.mode = UvLabelConfig::Mode::blob;
    auto l = UvLabeler::create(kW, kH, c);
    REQUIRE(l);
    REQUIRE(l->label(uv.view(), label.view()));
    for (int x = 8; x < 56; ++x) {
        CHECK(label.view().row(19)[x] == 255);
        CHECK(label.view().row(20)[x] == 255);
        CHECK(label.view().row(21)[x] == 255);
        CHECK(label.view().row(23)[x] == 0);
    }
}

TEST_CASE("glow components smaller than the area are removed, larger ones kept") {
    ImageBuffer uv(kW, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8);
    fill_background(uv);
    glow_line(uv, 10, 30.0, 40, 30.0, 120);
    // A two-pixel speck of glare.
    for (int x : {50, 51}) uv.view().row(10)[3 * x + 1] = 200;
    UvLabelConfig c;
    c.mode = UvLabelConfig::Mode::blob;
    c.smoothing_sigma_px = 0.0;
    c.min_component_px = 4;
    auto l = UvLabeler::create(kW, kH, c);
    REQUIRE(l);
    REQUIRE(l->label(uv.view(), label.view()));
    CHECK(label.view().row(10)[50] == 0);
    CHECK(label.view().row(30)[25] == 255);
    c.min_component_px = 1;
    auto keep = UvLabeler::create(kW, kH, c);
    REQUIRE(keep);
    REQUIRE(keep->label(uv.view(), label.view()));
    CHECK(label.view().row(10)[50] == 255);
}

TEST_CASE("a dark UV image gives an empty label, not noise") {
    ImageBuffer uv(kW, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8);
    fill_background(uv);
    auto l = UvLabeler::create(kW, kH, UvLabelConfig{});
    REQUIRE(l);
    REQUIRE(l->label(uv.view(), label.view()));
    CHECK(count(label) == 0);
}

TEST_CASE("the label tool refuses bad settings and images of the wrong size") {
    UvLabelConfig zero;
    zero.weight_g = 0.0;
    CHECK_FALSE(UvLabeler::create(kW, kH, zero));
    UvLabelConfig bad_offset;
    bad_offset.ridge_offset_px = 0.0;
    CHECK_FALSE(UvLabeler::create(kW, kH, bad_offset));
    UvLabelConfig bad_area;
    bad_area.min_component_px = 0;
    CHECK_FALSE(UvLabeler::create(kW, kH, bad_area));
    CHECK_FALSE(UvLabeler::create(0, kH, UvLabelConfig{}));

    auto l = UvLabeler::create(kW, kH, UvLabelConfig{});
    REQUIRE(l);
    ImageBuffer small(kW / 2, kH, PixelFormat::rgb8), label(kW, kH, PixelFormat::gray8), rgb_label(kW, kH, PixelFormat::rgb8);
    ImageBuffer uv(kW, kH, PixelFormat::rgb8);
    CHECK_FALSE(l->label(small.view(), label.view()));
    CHECK_FALSE(l->label(uv.view(), rgb_label.view()));
}
