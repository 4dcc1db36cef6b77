// ThresholdDetector: the HSV baseline behind ThreadDetector.
#include <catch2/catch.hpp>

#include <algorithm>

#include "suturebox/detection/threshold_detector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

using sb::ImageBuffer;
using sb::PixelFormat;

namespace {

ImageBuffer scene() {
    ImageBuffer img(64, 48, PixelFormat::rgb8);
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) {
            std::uint8_t* p = img.view().row(y) + 3 * x;
            const bool thread = y == 20 && x >= 4 && x < 60;
            p[0] = thread ? 225 : 170, p[1] = thread ? 210 : 30, p[2] = thread ? 180 : 35;
        }
    return img;
}

} // namespace

TEST_CASE("threshold detector: probability 255/0 from the HSV box, every pixel observed") {
    auto det = sb::detect::ThresholdDetector::create(64, 48, sb::detect::HsvRange{});
    REQUIRE(det);
    sb::detect::ThreadDetector& d = *det;
    CHECK(std::string(d.name()) == "hsv-threshold");
    CHECK(d.width() == 64);
    CHECK(d.height() == 48);
    ImageBuffer rgb = scene(), prob(64, 48, PixelFormat::gray8), obs(64, 48, PixelFormat::gray8), mask(64, 48, PixelFormat::gray8);
    auto hsv = sb::detect::HsvThresholdDetector::create(64, 48, sb::detect::HsvRange{});
    REQUIRE(hsv);
    REQUIRE(hsv->detect(rgb.view(), mask.view()));
    REQUIRE(d.detect_full(rgb.view(), {prob.view(), obs.view()}));
    CHECK(std::equal(prob.data(), prob.data() + prob.size_bytes(), mask.data()));
    CHECK(std::count(obs.data(), obs.data() + obs.size_bytes(), 255) == 64 * 48);
    CHECK(std::count(prob.data(), prob.data() + prob.size_bytes(), 255) == 56);

    // Tracking mode ignores the prediction: the whole image, the same answer.
    // The buffers are filled with values neither mode writes, and detect_along
    // is checked on its own: the thread's 56 pixels of row 20 (x 4..59) at 255,
    // everything else 0, every pixel observed.
    std::fill(prob.data(), prob.data() + prob.size_bytes(), std::uint8_t{9});
    std::fill(obs.data(), obs.data() + obs.size_bytes(), std::uint8_t{0});
    const float xy[] = {1.f, 1.f, 2.f, 2.f};
    REQUIRE(sb::diag::alloc_hook_active());
    sb::diag::AllocCounterScope scope;
    REQUIRE(d.detect_along(rgb.view(), {xy, 2}, {prob.view(), obs.view()}));
    CHECK(scope.process_allocations() == 0);
    int wrong = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) {
            const bool thread = y == 20 && x >= 4 && x < 60;
            wrong += prob.view().row(y)[x] != (thread ? 255 : 0);
        }
    CHECK(wrong == 0);
    CHECK(std::equal(prob.data(), prob.data() + prob.size_bytes(), mask.data()));
    CHECK(std::count(obs.data(), obs.data() + obs.size_bytes(), 255) == 64 * 48);
}

TEST_CASE("threshold detector refuses bad ranges and images of another size") {
    sb::detect::HsvRange bad;
    bad.v_min = 300;
    CHECK_FALSE(sb::detect::ThresholdDetector::create(64, 48, bad));
    auto det = sb::detect::ThresholdDetector::create(64, 48, sb::detect::HsvRange{});
    REQUIRE(det);
    ImageBuffer rgb(63, 48, PixelFormat::rgb8), ok(64, 48, PixelFormat::rgb8), prob(64, 48, PixelFormat::gray8),
        obs(64, 47, PixelFormat::gray8);
    CHECK_FALSE(det->detect_full(rgb.view(), {prob.view(), prob.view()}));
    CHECK_FALSE(det->detect_full(ok.view(), {prob.view(), obs.view()}));
    CHECK_FALSE(det->detect_along(ok.view(), {}, {prob.view(), sb::ImageView{}}));
}
