#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/reconstruction/stereo_matching.hpp"

using sb::recon::SplineSample2d;
using sb::recon::StereoMatch;

namespace {

// A thread-like image curve sampled at n uniform parameters; the right image
// sees it shifted left by `disparity` pixels.
std::vector<SplineSample2d> sample_curve(int n, double disparity, bool reversed = false) {
    std::vector<SplineSample2d> s(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
        const double t = static_cast<double>(k) / (n - 1);
        const double tc = reversed ? 1.0 - t : t;
        s[static_cast<std::size_t>(k)].t = t;
        s[static_cast<std::size_t>(k)].px = {300.0 + 400.0 * tc - disparity, 200.0 + 150.0 * std::sin(3.0 * tc)};
    }
    return s;
}

} // namespace

TEST_CASE("identical parametrizations match one to one") {
    const auto left = sample_curve(200, 0.0);
    const auto right = sample_curve(200, 40.0);
    std::array<StereoMatch, 200> out{};
    auto r = sb::recon::match_stereo_splines(left.data(), 200, right.data(), 200, {}, out.data(), 200);
    REQUIRE(r.has_value());
    CHECK(r->count == 200);
    CHECK(r->orientation == sb::recon::TraceOrientation::same);
    for (int i = 0; i < r->count; ++i) {
        CHECK(out[static_cast<std::size_t>(i)].left == i);
        CHECK(out[static_cast<std::size_t>(i)].right == i);
    }
    CHECK(r->mean_row_error_px == Approx(0.0).margin(1e-12));
}

TEST_CASE("a right point to the right of the left point is never matched") {
    const auto left = sample_curve(100, 0.0);
    // Negative disparity everywhere, larger than the curve moves in u within beta
    // (400 px * 0.05 = 20 px), so no nearby parameter can satisfy condition b.
    const auto right = sample_curve(100, -30.0);
    std::array<StereoMatch, 100> out{};
    CHECK(sb::recon::match_by_spline_parameter(left.data(), 100, right.data(), 100, {}, out.data(), 100) == 0);
}

TEST_CASE("rows further apart than alpha are not matched") {
    // A horizontal thread: no neighbouring parameter can make up the row offset.
    auto left = sample_curve(100, 0.0);
    for (auto& s : left) s.px.y() = 200.0;
    auto right = sample_curve(100, 20.0);
    for (auto& s : right) s.px.y() = 206.0; // beyond alpha = 5
    std::array<StereoMatch, 100> out{};
    auto far = sb::recon::match_stereo_splines(left.data(), 100, right.data(), 100, {}, out.data(), 100);
    REQUIRE(far.has_value());
    CHECK(far->count == 0);
    for (auto& s : right) s.px.y() -= 2.0; // 4 px: within alpha
    auto near = sb::recon::match_stereo_splines(left.data(), 100, right.data(), 100, {}, out.data(), 100);
    REQUIRE(near.has_value());
    CHECK(near->count == 100);
    CHECK(near->mean_row_error_px == Approx(4.0));
}

TEST_CASE("parameters further apart than beta are not matched") {
    // Right spline sampled only on t in [0.5, 1]: left samples with t < 0.45 have no partner.
    const auto left = sample_curve(101, 0.0);
    std::vector<SplineSample2d> right;
    for (const auto& s : sample_curve(101, 10.0))
        if (s.t >= 0.5) right.push_back(s);
    std::array<StereoMatch, 101> out{};
    const int n = sb::recon::match_by_spline_parameter(left.data(), 101, right.data(), static_cast<int>(right.size()),
                                                       {}, out.data(), 101);
    REQUIRE(n > 0);
    for (int i = 0; i < n; ++i) {
        const auto& m = out[static_cast<std::size_t>(i)];
        CHECK(std::abs(left[static_cast<std::size_t>(m.left)].t - right[static_cast<std::size_t>(m.right)].t) <= 0.05);
    }
    CHECK(left[static_cast<std::size_t>(out[0].left)].t >= 0.45 - 1e-12);
}

TEST_CASE("matches advance monotonically along the right spline") {
    const auto left = sample_curve(200, 0.0);
    const auto right = sample_curve(57, 25.0); // coarser right sampling: several lefts want the same right
    std::array<StereoMatch, 200> out{};
    const int n = sb::recon::match_by_spline_parameter(left.data(), 200, right.data(), 57, {}, out.data(), 200);
    REQUIRE(n > 10);
    for (int i = 1; i < n; ++i) CHECK(out[static_cast<std::size_t>(i)].right > out[static_cast<std::size_t>(i - 1)].right);
}

TEST_CASE("a right trace running the other way is detected and matched consistently") {
    const auto left = sample_curve(150, 0.0);
    const auto right = sample_curve(150, 30.0, /*reversed=*/true);
    std::array<StereoMatch, 150> out{};
    auto r = sb::recon::match_stereo_splines(left.data(), 150, right.data(), 150, {}, out.data(), 150);
    REQUIRE(r.has_value());
    CHECK(r->orientation == sb::recon::TraceOrientation::reversed);
    CHECK(r->count == 150);
    for (int i = 0; i < r->count; ++i) {
        const auto& m = out[static_cast<std::size_t>(i)];
        // the physical point must be the same: same row, disparity 30 px
        CHECK(left[static_cast<std::size_t>(m.left)].px.y() == Approx(right[static_cast<std::size_t>(m.right)].px.y()));
        CHECK(left[static_cast<std::size_t>(m.left)].px.x() - right[static_cast<std::size_t>(m.right)].px.x() ==
              Approx(30.0));
    }
}

TEST_CASE("matching respects the output capacity and allocates nothing") {
    REQUIRE(sb::diag::alloc_hook_active());
    const auto left = sample_curve(200, 0.0);
    const auto right = sample_curve(200, 12.0);
    std::array<StereoMatch, 50> out{};
    sb::diag::AllocCounterScope scope;
    auto r = sb::recon::match_stereo_splines(left.data(), 200, right.data(), 200, {}, out.data(), 50);
    const auto allocations = scope.thread_allocations();
    REQUIRE(r.has_value());
    CHECK(r->count == 50);
    CHECK(allocations == 0);
}

TEST_CASE("condition b follows the principal offset and the baseline sign") {
    const auto left = sample_curve(100, 0.0);
    const auto right = sample_curve(100, -30.0); // right points 30 px to the right of the left ones
    std::array<StereoMatch, 100> out{};
    sb::recon::StereoMatchParams usual;
    CHECK(sb::recon::match_by_spline_parameter(left.data(), 100, right.data(), 100, usual, out.data(), 100) == 0);
    sb::recon::StereoMatchParams mirrored; // right camera at -x: disparity u_l - u_r < 0 in front of the rig
    mirrored.baseline_sign = -1.0;
    CHECK(sb::recon::match_by_spline_parameter(left.data(), 100, right.data(), 100, mirrored, out.data(), 100) == 100);
    sb::recon::StereoMatchParams shifted; // cx_r = cx_l + 40: u_l - u_r = -30 is still a positive disparity of 10
    shifted.principal_offset_px = -40.0;
    CHECK(sb::recon::match_by_spline_parameter(left.data(), 100, right.data(), 100, shifted, out.data(), 100) == 100);
}

TEST_CASE("unsorted samples and bad tolerances are rejected as values") {
    auto left = sample_curve(20, 0.0);
    const auto right = sample_curve(20, 5.0);
    std::array<StereoMatch, 20> out{};
    sb::recon::StereoMatchParams bad;
    bad.beta = 0.0;
    auto r1 = sb::recon::match_stereo_splines(left.data(), 20, right.data(), 20, bad, out.data(), 20);
    REQUIRE_FALSE(r1.has_value());
    CHECK(r1.error().code == sb::Errc::invalid_argument);
    std::swap(left[3], left[10]);
    auto r2 = sb::recon::match_stereo_splines(left.data(), 20, right.data(), 20, {}, out.data(), 20);
    REQUIRE_FALSE(r2.has_value());
}

TEST_CASE("alignment by rows re-parametrizes a left trace that runs further than the right one") {
    // The same thread in both views; the left trace runs 15% further at its
    // end (an end the right tracer stopped short of), so equal normalized arc
    // length is not the same point and the paper's beta window fails.
    const int n = 200;
    std::vector<sb::recon::SplineSample2d> left(n), right(n), aligned(n);
    const auto thread = [](double s) { return Eigen::Vector2d(300.0 + 400.0 * s, 200.0 + 300.0 * s); };
    for (int i = 0; i < n; ++i) {
        const double t = i / (n - 1.0);
        left[static_cast<std::size_t>(i)] = {t, thread(1.15 * t)};
        right[static_cast<std::size_t>(i)] = {t, thread(t) - Eigen::Vector2d(40.0, 0.0)};
    }
    sb::recon::StereoMatchParams params;
    std::vector<sb::recon::StereoMatch> matches(n);
    auto plain = sb::recon::match_stereo_splines(left.data(), n, right.data(), n, params, matches.data(), n);
    REQUIRE(plain.has_value());
    std::vector<std::uint8_t> back(n * n);
    std::vector<double> score(2 * (n + 1));
    auto a = sb::recon::align_stereo_samples(left.data(), n, right.data(), n, params, back.data(), back.size(), score.data(),
                                             score.size(), aligned.data());
    REQUIRE(a.has_value());
    CHECK(a->orientation == sb::recon::TraceOrientation::same);
    auto after = sb::recon::match_stereo_splines(aligned.data(), n, right.data(), n, params, matches.data(), n);
    REQUIRE(after.has_value());
    INFO("plain " << plain->count << " aligned " << after->count);
    CHECK(after->count > plain->count + 20);
    CHECK(after->count >= 0.8 * n);
    // Every match pairs the same physical point: rows agree within alpha.
    for (int k = 0; k < after->count; ++k) {
        const auto& m = matches[static_cast<std::size_t>(k)];
        CHECK(std::abs(left[static_cast<std::size_t>(m.left)].px.y() - right[static_cast<std::size_t>(m.right)].px.y()) <= params.alpha_px);
    }
    // Short scratch is refused.
    CHECK(sb::recon::align_stereo_samples(left.data(), n, right.data(), n, params, back.data(), 10, score.data(),
                                          score.size(), aligned.data())
              .error()
              .code == sb::Errc::capacity_exceeded);
}
