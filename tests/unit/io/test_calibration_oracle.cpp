// Oracle test: our zero-disparity rectification (sb_geometry, Eigen only)
// against OpenCV 4.6's cv::stereoRectify(CALIB_ZERO_DISPARITY, alpha = -1),
// and our undistortion against cv::undistortPoints. calib3d is linked here
// only, as the reference.
#include <catch2/catch.hpp>

#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "../geometry/calib_fixtures.hpp"
#include "suturebox/geometry/distortion.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace {

cv::Mat to_cv(const Eigen::MatrixXd& m) {
    cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
    for (int r = 0; r < out.rows; ++r)
        for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
    return out;
}

cv::Mat to_cv(const std::vector<double>& d) {
    if (d.empty()) return cv::Mat();
    return cv::Mat(1, static_cast<int>(d.size()), CV_64F, const_cast<double*>(d.data())).clone();
}

// Largest element-wise error relative to the element's magnitude; entries
// below 1e-3 in magnitude (near-zero rotation terms, exact zeros) are held to
// an absolute 1e-12 instead.
double max_rel_error(const Eigen::MatrixXd& ours, const cv::Mat& ref, std::string& where) {
    double worst = 0.0;
    for (int r = 0; r < ref.rows; ++r)
        for (int c = 0; c < ref.cols; ++c) {
            const double a = ours(r, c), b = ref.at<double>(r, c);
            const double e = std::fabs(a - b) / std::max(std::fabs(b), 1e-3);
            if (e > worst) {
                worst = e;
                std::ostringstream os;
                os << "(" << r << "," << c << ") ours " << a << " opencv " << b;
                where = os.str();
            }
        }
    return worst;
}

} // namespace

TEST_CASE("stereo_rectify_zero_disparity matches cv::stereoRectify", "[calib][oracle]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        cv::Mat R1, R2, P1, P2, Q;
        cv::stereoRectify(to_cv(c.K1), to_cv(c.D1), to_cv(c.K2), to_cv(c.D2), cv::Size(c.width, c.height),
                          to_cv(c.R), to_cv(c.T), R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, -1,
                          cv::Size(c.width, c.height));
        const auto ours = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(ours.has_value());
        std::string where;
        const double eR1 = max_rel_error(ours->R1, R1, where);
        INFO("R1 " << where);
        const double eR2 = max_rel_error(ours->R2, R2, where);
        INFO("R2 " << where);
        const double eP1 = max_rel_error(ours->P1, P1, where);
        INFO("P1 " << where);
        const double eP2 = max_rel_error(ours->P2, P2, where);
        INFO("P2 " << where);
        const double eQ = max_rel_error(ours->Q, Q, where);
        INFO("Q " << where);
        CHECK(eR1 < 1e-9);
        CHECK(eR2 < 1e-9);
        CHECK(eP1 < 1e-9);
        CHECK(eP2 < 1e-9);
        CHECK(eQ < 1e-9);
        CHECK(sb::geo::is_vertical_rig(c) == (std::fabs(P2.at<double>(1, 3)) > 0.0));
    }
}

TEST_CASE("undistort_to_normalized matches cv::undistortPoints", "[calib][oracle]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        const auto d = sb::geo::make_distortion(c.D1);
        REQUIRE(d.has_value());
        std::vector<cv::Point2d> pix, ref;
        for (double u = 0; u <= c.width; u += c.width / 7.0)
            for (double v = 0; v <= c.height; v += c.height / 5.0) pix.emplace_back(u, v);
        cv::undistortPoints(pix, ref, to_cv(c.K1), to_cv(c.D1));
        for (std::size_t i = 0; i < pix.size(); ++i) {
            const Eigen::Vector2d n = sb::geo::undistort_to_normalized(c.K1, *d, {pix[i].x, pix[i].y});
            CHECK(std::fabs(n.x() - ref[i].x) <= 1e-12 * std::max(1.0, std::fabs(ref[i].x)));
            CHECK(std::fabs(n.y() - ref[i].y) <= 1e-12 * std::max(1.0, std::fabs(ref[i].y)));
        }
    }
}

TEST_CASE("distort_normalized matches cv::projectPoints", "[calib][oracle]") {
    for (const auto& [name, c] : sb::test::all_calibrations()) {
        INFO(name);
        const auto d = sb::geo::make_distortion(c.D2);
        REQUIRE(d.has_value());
        std::vector<cv::Point3d> pts;
        for (double x = -0.5; x <= 0.5; x += 0.25)
            for (double y = -0.4; y <= 0.4; y += 0.2) pts.emplace_back(x, y, 1.0);
        std::vector<cv::Point2d> ref;
        cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), to_cv(c.K2), to_cv(c.D2), ref);
        for (std::size_t i = 0; i < pts.size(); ++i) {
            const Eigen::Vector2d n = sb::geo::distort_normalized(*d, {pts[i].x, pts[i].y});
            const double u = n.x() * c.K2(0, 0) + c.K2(0, 2), v = n.y() * c.K2(1, 1) + c.K2(1, 2);
            CHECK(std::fabs(u - ref[i].x) <= 1e-9);
            CHECK(std::fabs(v - ref[i].y) <= 1e-9);
        }
    }
}

TEST_CASE("StereoRectifier maps and images match OpenCV's", "[calib][oracle][rectifier]") {
    // A subset, to keep the debug build fast: both rigs, the vertical one and
    // the tilted-sensor model.
    const std::vector<sb::test::NamedCalibration> cases = {{"zed_mini", sb::test::zed_mini()},
                                                           {"endoscope", sb::test::endoscope()},
                                                           {"vertical_rig", sb::test::vertical_rig()},
                                                           {"tilted_rig", sb::test::tilted_rig()}};
    for (const auto& [name, c] : cases) {
        INFO(name);
        const auto rect = sb::geo::stereo_rectify_zero_disparity(c);
        REQUIRE(rect.has_value());
        const auto rectifier = sb::StereoRectifier::create(c, *rect);
        REQUIRE(rectifier.has_value());
        cv::Mat raw(c.height, c.width, CV_8UC3);
        cv::randu(raw, cv::Scalar::all(0), cv::Scalar::all(255));
        cv::GaussianBlur(raw, raw, cv::Size(5, 5), 1.5); // smooth, so a 1/32 px map difference moves a value by at most 1
        for (int cam = 0; cam < 2; ++cam) {
            cv::Mat m1, m2, ref;
            cv::initUndistortRectifyMap(to_cv(cam == 0 ? c.K1 : c.K2), to_cv(cam == 0 ? c.D1 : c.D2),
                                        to_cv(cam == 0 ? rect->R1 : rect->R2), to_cv(cam == 0 ? rect->P1 : rect->P2),
                                        raw.size(), CV_16SC2, m1, m2);
            // Maps: equal except where double rounding lands the other side
            // of a 1/32 pixel boundary (OpenCV's SIMD path evaluates the same
            // formula in a different order).
            int differing = 0, worst = 0;
            for (int y = 0; y < raw.rows; ++y) {
                const std::int16_t* a = rectifier->map_xy(cam).ptr<std::int16_t>(y);
                const std::int16_t* b = m1.ptr<std::int16_t>(y);
                const std::uint16_t* fa = rectifier->map_frac(cam).ptr<std::uint16_t>(y);
                const std::uint16_t* fb = m2.ptr<std::uint16_t>(y);
                for (int x = 0; x < raw.cols; ++x) {
                    const int du = (a[2 * x] * 32 + (fa[x] & 31)) - (b[2 * x] * 32 + (fb[x] & 31));
                    const int dv = (a[2 * x + 1] * 32 + (fa[x] >> 5)) - (b[2 * x + 1] * 32 + (fb[x] >> 5));
                    if (du != 0 || dv != 0) ++differing;
                    worst = std::max({worst, std::abs(du), std::abs(dv)});
                }
            }
            CHECK(worst <= 1);
            CHECK(differing <= raw.rows * raw.cols / 10000);
            cv::Mat ours(raw.size(), raw.type());
            REQUIRE(rectifier->rectify(cam, raw, ours).has_value());
            cv::remap(raw, ref, m1, m2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
            cv::Mat diff;
            cv::absdiff(ours, ref, diff);
            double max_diff = 0;
            cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
            CHECK(max_diff <= (differing == 0 ? 0.0 : 2.0));
            // Same remap over identical maps: bit-identical to cv::remap.
            cv::Mat ref_ours_maps;
            cv::remap(raw, ref_ours_maps, rectifier->map_xy(cam), rectifier->map_frac(cam), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar::all(0));
            CHECK(cv::norm(ours, ref_ours_maps, cv::NORM_INF) == 0.0);
        }
    }
}
