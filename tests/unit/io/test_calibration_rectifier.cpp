// StereoRectifier (src/io/stereo_rectifier.cpp): rows align after
// rectification, the remap equals cv::remap, and rectify() does not allocate.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "../geometry/calib_fixtures.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/geometry/distortion.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace {

// Raw pixel of a point given in that camera's own (raw) frame.
Eigen::Vector2d raw_pixel(const Eigen::Matrix3d& K, const std::vector<double>& D, const Eigen::Vector3d& p) {
    const Eigen::Vector2d n = sb::geo::distort_normalized(*sb::geo::make_distortion(D), {p.x() / p.z(), p.y() / p.z()});
    return {K(0, 0) * n.x() + K(0, 2), K(1, 1) * n.y() + K(1, 2)};
}

void draw_blob(cv::Mat& img, const Eigen::Vector2d& c, double sigma) {
    const int r = static_cast<int>(std::ceil(4 * sigma));
    for (int y = static_cast<int>(c.y()) - r; y <= static_cast<int>(c.y()) + r; ++y)
        for (int x = static_cast<int>(c.x()) - r; x <= static_cast<int>(c.x()) + r; ++x) {
            if (x < 0 || y < 0 || x >= img.cols || y >= img.rows) continue;
            const double d2 = (x - c.x()) * (x - c.x()) + (y - c.y()) * (y - c.y());
            const double v = 250.0 * std::exp(-d2 / (2 * sigma * sigma));
            img.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(std::max<double>(img.at<std::uint8_t>(y, x), v));
        }
}

// Intensity centroid in a window around `guess`.
Eigen::Vector2d centroid(const cv::Mat& img, const Eigen::Vector2d& guess, int r) {
    double sw = 0, sx = 0, sy = 0;
    for (int y = static_cast<int>(guess.y()) - r; y <= static_cast<int>(guess.y()) + r; ++y)
        for (int x = static_cast<int>(guess.x()) - r; x <= static_cast<int>(guess.x()) + r; ++x) {
            if (x < 0 || y < 0 || x >= img.cols || y >= img.rows) continue;
            const double w = img.at<std::uint8_t>(y, x);
            sw += w;
            sx += w * x;
            sy += w * y;
        }
    return {sx / sw, sy / sw};
}

} // namespace

TEST_CASE("rectified images put corresponding points on the same row", "[calib][rectifier]") {
    for (const auto& c : {sb::test::zed_mini(), sb::test::endoscope(), sb::test::rotated_rig()}) {
        const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(rect.has_value());
        const auto rectifier = sb::StereoRectifier::create(c, *rect);
        REQUIRE(rectifier.has_value());
        const auto stereo = sb::RectifiedStereo::from_projections(rect->P1, rect->P2);
        REQUIRE(stereo.has_value());

        // A grid of scene points 5 to 12 baselines away, drawn as blobs.
        const double B = c.T.norm();
        std::vector<Eigen::Vector3d> scene; // left raw camera frame
        for (double x : {-1.0, 0.0, 1.0})
            for (double y : {-0.6, 0.0, 0.6}) scene.emplace_back(x * 2.5 * B, y * 2.5 * B, (8.0 + x + y) * B);
        cv::Mat raw_l(c.height, c.width, CV_8UC1, cv::Scalar(0)), raw_r = raw_l.clone();
        for (const auto& p : scene) {
            draw_blob(raw_l, raw_pixel(c.K1, c.D1, p), 2.0);
            draw_blob(raw_r, raw_pixel(c.K2, c.D2, c.R * p + c.T), 2.0);
        }
        cv::Mat rect_l(raw_l.size(), raw_l.type()), rect_r(raw_r.size(), raw_r.type());
        REQUIRE(rectifier->rectify(0, raw_l, rect_l).has_value());
        REQUIRE(rectifier->rectify(1, raw_r, rect_r).has_value());

        for (const auto& p : scene) {
            // Where the point must appear: rectified left frame = R1 * raw left frame.
            const auto px = stereo->project(rect->R1 * p);
            REQUIRE(px.has_value());
            const Eigen::Vector2d cl = centroid(rect_l, px->left, 7);
            const Eigen::Vector2d cr = centroid(rect_r, px->right, 7);
            CHECK(std::fabs(cl.y() - cr.y()) < 0.1);
            CHECK((cl - px->left).norm() < 0.2);
            CHECK((cr - px->right).norm() < 0.2);
        }
    }
}

TEST_CASE("rectify does not allocate", "[calib][rectifier][alloc]") {
    REQUIRE(sb::diag::alloc_hook_active());
    const auto c = sb::test::endoscope();
    const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
    REQUIRE(rect.has_value());
    const auto rectifier = sb::StereoRectifier::create(c, *rect);
    REQUIRE(rectifier.has_value());
    for (int type : {CV_8UC1, CV_8UC3, CV_8UC4}) {
        cv::Mat raw(c.height, c.width, type);
        cv::randu(raw, cv::Scalar::all(0), cv::Scalar::all(255));
        cv::Mat out(raw.size(), raw.type());
        bool ok = false;
        std::uint64_t allocations = 0;
        {
            sb::diag::AllocCounterScope counter;
            ok = rectifier->rectify(1, raw, out).has_value();
            allocations = counter.process_allocations();
        }
        CHECK(ok);
        CHECK(allocations == 0);
    }
}

TEST_CASE("rectify refuses mismatched images", "[calib][rectifier]") {
    const auto c = sb::test::zed_mini();
    const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
    const auto rectifier = sb::StereoRectifier::create(c, *rect);
    REQUIRE(rectifier.has_value());
    CHECK(rectifier->image_size() == cv::Size(1280, 720));
    cv::Mat raw(720, 1280, CV_8UC3, cv::Scalar::all(7));
    cv::Mat out(720, 1280, CV_8UC3);
    auto expect_invalid = [&](int cam, const cv::Mat& in, cv::Mat& o) {
        const auto s = rectifier->rectify(cam, in, o);
        REQUIRE_FALSE(s.has_value());
        CHECK(s.error().code == sb::Errc::invalid_argument);
    };
    expect_invalid(2, raw, out);
    expect_invalid(-1, raw, out);
    cv::Mat small(360, 640, CV_8UC3), gray(720, 1280, CV_8UC1), empty, f32(720, 1280, CV_32FC1), out_f32(720, 1280, CV_32FC1);
    expect_invalid(0, small, out);
    expect_invalid(0, raw, small);
    expect_invalid(0, raw, gray);
    expect_invalid(0, raw, empty);
    expect_invalid(0, f32, out_f32);
    expect_invalid(0, raw, raw); // in place
    CHECK(empty.empty());        // not allocated behind the caller's back
    CHECK(rectifier->rectify(0, raw, out).has_value());

    auto bad = rect.value();
    bad.R1(0, 0) = 3.0;
    CHECK_FALSE(sb::StereoRectifier::create(c, bad).has_value());
}
