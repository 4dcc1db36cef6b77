// The named scenarios meet what the issue asks of them.
#include <catch2/catch.hpp>

#include "suturebox/sim/scenario_layout.hpp"
#include "suturebox/sim/scenarios.hpp"

using namespace sb::sim;

namespace {

struct Frames {
    sb::ImageBuffer left, right, mask_left, mask_right;
    explicit Frames(const StereoCameraRig& c)
        : left(c.width, c.height, sb::PixelFormat::rgb8), right(c.width, c.height, sb::PixelFormat::rgb8),
          mask_left(c.width, c.height, sb::PixelFormat::gray8), mask_right(c.width, c.height, sb::PixelFormat::gray8) {}
    RenderTargets targets() { return {left.view(), right.view(), {}, {}, mask_left.view(), mask_right.view()}; }
};

double length_of(const std::vector<Eigen::Vector3d>& pts) { return polyline_length(pts); }

/// The left-camera centre line projected: every point inside both images.
bool in_view(const StereoCameraRig& c, const std::vector<Eigen::Vector3d>& cam_pts) {
    for (const auto& p : cam_pts) {
        if (p.z() <= 0.0) return false;
        for (double shift : {0.0, c.baseline}) {
            const double u = c.fx * (p.x() - shift) / p.z() + c.cx, v = c.fy * p.y() / p.z() + c.cy;
            if (u < 0.0 || v < 0.0 || u > c.width - 1 || v > c.height - 1) return false;
        }
    }
    return true;
}

int mask_pixels(const sb::ImageBuffer& m) {
    int n = 0;
    for (std::size_t i = 0; i < m.size_bytes(); ++i) n += m.data()[i] > 127;
    return n;
}

} // namespace

TEST_CASE("scenario names parse and unknown ones do not") {
    for (auto k : {ScenarioKind::tiers, ScenarioKind::tracking_noloop, ScenarioKind::tracking_oneloop,
                   ScenarioKind::tailshorten})
        CHECK(parse_scenario_kind(to_string(k)) == k);
    CHECK_FALSE(parse_scenario_kind("tier"));
    CHECK_FALSE(ScenarioGenerator::create(ScenarioKind::tiers, ScenarioOptions{1, -1, 0.0}));
    CHECK_FALSE(ScenarioGenerator::create(ScenarioKind::tiers, ScenarioOptions{1, 0, 120.0}));
}

TEST_CASE("scenario tiers cycle through the four tiers with their phantom side and crossings") {
    auto gen = ScenarioGenerator::create(ScenarioKind::tiers, ScenarioOptions{11, 4, 0.0});
    REQUIRE(gen);
    Frames img((*gen)->camera());
    for (int i = 0; i < 4; ++i) {
        ScenarioFrame f;
        REQUIRE((*gen)->next(img.targets(), f));
        CHECK(f.tier == i + 1);
        CHECK(f.side == (i >= 2 ? PhantomSide::facing_up : PhantomSide::reversed));
        CHECK((f.crossings_left > 0) == (i == 1 || i == 3));
        CHECK(in_view((*gen)->camera(), f.centre_line_camera));
        CHECK(f.wound_engaged);
        // The thread is visible in both images' ground truth.
        CHECK(mask_pixels(img.mask_left) > 200);
        CHECK(mask_pixels(img.mask_right) > 200);
    }
    ScenarioFrame extra;
    CHECK_FALSE((*gen)->next(img.targets(), extra));
}

TEST_CASE("scenario tailshorten starts with 12 to 16 cm on the needle side and the tail in view") {
    for (std::uint64_t seed : {1u, 2u}) {
        auto gen = ScenarioGenerator::create(ScenarioKind::tailshorten, ScenarioOptions{seed, 2, 0.0});
        REQUIRE(gen);
        Frames img((*gen)->camera());
        ScenarioFrame f;
        REQUIRE((*gen)->next(img.targets(), f));
        const double total = (*gen)->rig()->thread().total_length();
        const double needle_side = total - f.tail_length;
        CHECK(needle_side >= 120.0 - 1.0);
        CHECK(needle_side <= 160.0 + 1.0);
        CHECK(f.tail_length > 30.0);
        CHECK(in_view((*gen)->camera(), f.centre_line_camera));
        CHECK(length_of(f.centre_line_camera) == Approx(total).epsilon(0.01));
        // The arm holds still: the tail does not change between frames.
        ScenarioFrame g;
        REQUIRE((*gen)->next(img.targets(), g));
        CHECK(g.tail_length == Approx(f.tail_length).margin(0.05));
        CHECK(g.t_ns > f.t_ns);
    }
}

TEST_CASE("scenario tracking-noloop never crosses and the needle moves across the image") {
    auto gen = ScenarioGenerator::create(ScenarioKind::tracking_noloop, ScenarioOptions{3, 8, 2.0});
    REQUIRE(gen);
    Frames img((*gen)->camera());
    double first_x = 0.0, last_x = 0.0;
    for (int i = 0; i < 8; ++i) {
        ScenarioFrame f;
        REQUIRE((*gen)->next(img.targets(), f));
        CHECK(f.crossings_left == 0);
        CHECK(f.tier == 1);
        const double x = f.centre_line_camera.front().x();
        (i == 0 ? first_x : last_x) = x;
    }
    // 3.5 s at 10 mm/s along camera x.
    CHECK(std::abs(last_x - first_x) > 20.0);
}

TEST_CASE("scenario tracking-oneloop makes the thread cross itself") {
    auto gen = ScenarioGenerator::create(ScenarioKind::tracking_oneloop, ScenarioOptions{1, 10, 1.0});
    REQUIRE(gen);
    Frames img((*gen)->camera());
    int crossing_frames = 0;
    for (int i = 0; i < 10; ++i) {
        ScenarioFrame f;
        REQUIRE((*gen)->next(img.targets(), f));
        crossing_frames += f.crossings_left > 0;
        CHECK(f.wound_engaged);
    }
    CHECK(crossing_frames >= 1);
}

TEST_CASE("scenario frames of one seed are identical and another seed differs") {
    const auto first_frame = [](std::uint64_t seed) {
        auto gen = ScenarioGenerator::create(ScenarioKind::tiers, ScenarioOptions{seed, 1, 0.0});
        REQUIRE(gen);
        Frames img((*gen)->camera());
        ScenarioFrame f;
        REQUIRE((*gen)->next(img.targets(), f));
        std::uint64_t h = kFnvOffset;
        for (const sb::ImageBuffer* b : {&img.left, &img.right, &img.mask_left})
            h = fnv1a(h, b->data(), b->size_bytes());
        for (const auto& p : f.centre_line_camera) h = fnv1a(h, p.data(), 3 * sizeof(double));
        return h;
    };
    CHECK(first_frame(5) == first_frame(5));
    CHECK(first_frame(5) != first_frame(6));
}
