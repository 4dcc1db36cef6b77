#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "calib_fixtures.hpp"
#include "suturebox/core/no_heap.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"

namespace {

using P34 = Eigen::Matrix<double, 3, 4>;

P34 projection(double f, double cx, double cy, double tx_f) {
    P34 P = P34::Zero();
    P(0, 0) = P(1, 1) = f;
    P(0, 2) = cx;
    P(1, 2) = cy;
    P(2, 2) = 1.0;
    P(0, 3) = tx_f;
    return P;
}

// A ZED-Mini-like rectified pair in metres, and one whose right principal
// point differs (a rectification without CALIB_ZERO_DISPARITY).
sb::RectifiedStereo zed_pair() {
    return *sb::RectifiedStereo::from_projections(projection(700.0, 640.5, 360.25, 0.0),
                                                  projection(700.0, 640.5, 360.25, -700.0 * 0.063));
}
sb::RectifiedStereo shifted_pair() {
    return *sb::RectifiedStereo::from_projections(projection(520.0, 300.0, 240.0, 0.0),
                                                  projection(520.0, 352.5, 240.0, -520.0 * 6.0));
}

} // namespace

TEST_CASE("RectifiedStereo reads f cx cy baseline from P1 P2", "[geometry][stereo]") {
    const auto s = shifted_pair();
    CHECK(s.fx() == 520.0);
    CHECK(s.fy() == 520.0);
    CHECK(s.cx_left() == 300.0);
    CHECK(s.cx_right() == 352.5);
    CHECK(s.cy() == 240.0);
    CHECK(s.baseline() == Approx(6.0));

    // From our own rectification of a real-looking rig: baseline = |T|.
    const auto c = sb::test::endoscope();
    const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
    REQUIRE(rect.has_value());
    const auto r = sb::RectifiedStereo::from_projections(rect->P1, rect->P2);
    REQUIRE(r.has_value());
    CHECK(r->baseline() == Approx(c.T.norm()).epsilon(1e-12));
}

TEST_CASE("RectifiedStereo refuses projections it cannot use", "[geometry][stereo]") {
    const P34 P1 = projection(700, 640, 360, 0);
    auto expect_invalid = [](const P34& a, const P34& b) {
        const auto r = sb::RectifiedStereo::from_projections(a, b);
        REQUIRE_FALSE(r.has_value());
        CHECK(r.error().code == sb::Errc::invalid_argument);
    };
    expect_invalid(P1, projection(700, 640, 360, 0));       // zero baseline
    expect_invalid(P1, projection(705, 640, 360, -44));     // different focal length
    expect_invalid(P1, projection(700, 640, 362, -44));     // rows do not align
    expect_invalid(projection(-700, 640, 360, 0), projection(-700, 640, 360, -44));
    P34 vertical = projection(700, 640, 360, 0);
    vertical(1, 3) = -44;
    expect_invalid(P1, vertical);
    P34 nan = projection(700, 640, 360, -44);
    nan(0, 2) = NAN;
    expect_invalid(P1, nan);
    // A vertical rig's rectification is refused as such.
    const auto rect = sb::geo::stereo_rectify_zero_disparity(sb::test::vertical_rig());
    REQUIRE(rect.has_value());
    expect_invalid(rect->P1, rect->P2);
}

TEST_CASE("project then triangulate round trip", "[geometry][stereo]") {
    for (const auto& s : {zed_pair(), shifted_pair()}) {
        const double B = s.baseline();
        for (double x : {-0.7, -0.1, 0.0, 0.3}) {
            for (double y : {-0.4, 0.0, 0.25}) {
                for (double z : {2.0, 5.0, 40.0}) {
                    const Eigen::Vector3d p = Eigen::Vector3d(x, y, z) * B * 3.0;
                    const auto px = s.project(p);
                    REQUIRE(px.has_value());
                    CHECK(px->left.y() == px->right.y());
                    const auto t = s.triangulate({px->left.x(), px->left.y(), px->right.x()});
                    REQUIRE(t.has_value());
                    CHECK((t->point - p).norm() <= 1e-9 * p.norm());
                }
            }
        }
    }
}

TEST_CASE("triangulation Jacobian matches finite differences", "[geometry][stereo]") {
    for (const auto& s : {zed_pair(), shifted_pair()}) {
        const auto px = s.project(Eigen::Vector3d(0.05, -0.02, 0.3) * (s.baseline() / 0.063));
        REQUIRE(px.has_value());
        const sb::RectifiedMatch m{px->left.x(), px->left.y(), px->right.x()};
        const auto t = s.triangulate(m);
        REQUIRE(t.has_value());
        const double h = 1e-4;
        for (int j = 0; j < 3; ++j) {
            sb::RectifiedMatch plus = m, minus = m;
            double* fp = j == 0 ? &plus.u_left : j == 1 ? &plus.v : &plus.u_right;
            double* fm = j == 0 ? &minus.u_left : j == 1 ? &minus.v : &minus.u_right;
            *fp += h;
            *fm -= h;
            const Eigen::Vector3d fd = (s.triangulate(plus)->point - s.triangulate(minus)->point) / (2 * h);
            for (int i = 0; i < 3; ++i) {
                INFO("d" << "XYZ"[i] << "/d" << j);
                CHECK(t->jacobian(i, j) == Approx(fd[i]).epsilon(1e-6).margin(1e-12));
            }
        }
    }
}

TEST_CASE("zero and negative disparity and points behind are error values", "[geometry][stereo]") {
    const auto s = shifted_pair();
    // Zero disparity once the principal points are removed: u_l - cx1 == u_r - cx2.
    const auto zero = s.triangulate({310.0, 200.0, 362.5});
    REQUIRE_FALSE(zero.has_value());
    CHECK(zero.error().code == sb::Errc::zero_disparity);
    const auto neg = s.triangulate({310.0, 200.0, 370.0});
    REQUIRE_FALSE(neg.has_value());
    CHECK(neg.error().code == sb::Errc::negative_disparity);
    const auto nan = s.triangulate({NAN, 200.0, 370.0});
    REQUIRE_FALSE(nan.has_value());
    CHECK(nan.error().code == sb::Errc::invalid_argument);
    for (double z : {0.0, -1.0, static_cast<double>(NAN)}) {
        const auto p = s.project(Eigen::Vector3d(0.1, 0.1, z));
        REQUIRE_FALSE(p.has_value());
        CHECK(p.error().code == sb::Errc::behind_camera);
    }
    // A rig whose right camera is on the left (T_x > 0): disparities flip sign.
    const auto flipped = *sb::RectifiedStereo::from_projections(projection(700, 640, 360, 0),
                                                                projection(700, 640, 360, 700 * 0.063));
    CHECK(flipped.baseline() < 0);
    const auto pf = flipped.project({0.01, 0.02, 0.5});
    REQUIRE(pf.has_value());
    CHECK(pf->right.x() > pf->left.x());
    const auto tf = flipped.triangulate({pf->left.x(), pf->left.y(), pf->right.x()});
    REQUIRE(tf.has_value());
    CHECK(tf->point.z() == Approx(0.5));
    CHECK(flipped.triangulate({400, 300, 390}).error().code == sb::Errc::negative_disparity);
}

TEST_CASE("batch triangulation and projection do not allocate", "[geometry][stereo][alloc]") {
    REQUIRE(sb::diag::alloc_hook_active());
    const auto s = zed_pair();
    std::array<Eigen::Vector3d, 200> points;
    for (std::size_t i = 0; i < points.size(); ++i)
        points[i] = {0.001 * static_cast<double>(i) - 0.1, 0.02 * std::sin(0.1 * static_cast<double>(i)), 0.3 + 0.001 * static_cast<double>(i)};
    std::array<sb::ProjectedEntry, 200> projected;
    std::array<sb::RectifiedMatch, 201> matches;
    std::array<sb::TriangulatedEntry, 201> out;

    std::size_t n_projected = 0, n_triangulated = 0;
    std::uint64_t allocations = 0;
    {
        sb::NoHeapScope no_heap;
        sb::diag::AllocCounterScope counter;
        const auto pr = s.project(points, projected);
        n_projected = pr ? *pr : 0;
        for (std::size_t i = 0; i < points.size(); ++i)
            matches[i] = {projected[i].value.left.x(), projected[i].value.left.y(), projected[i].value.right.x()};
        matches[200] = {100.0, 100.0, 100.0}; // zero disparity
        const auto tr = s.triangulate(matches, out);
        n_triangulated = tr ? *tr : 0;
        allocations = counter.thread_allocations();
    }
    CHECK(allocations == 0);
    CHECK(n_projected == 200);
    CHECK(n_triangulated == 200);
    CHECK(out[200].status == sb::Errc::zero_disparity);
    for (std::size_t i = 0; i < points.size(); ++i) {
        REQUIRE(out[i].status == sb::Errc::ok);
        CHECK((out[i].value.point - points[i]).norm() <= 1e-9 * points[i].norm());
    }
    // Too small an output buffer is an error, not an overrun.
    std::array<sb::TriangulatedEntry, 3> small;
    const auto r = s.triangulate(matches, small);
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().code == sb::Errc::capacity_exceeded);
}
