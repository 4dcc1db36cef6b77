#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/nurbs/reverse.hpp"
#include "suturebox/reconstruction/stereo_tracing.hpp"
#include "thread_maps.hpp"

using sb::recon::StereoThreadTracing;
using sb::recon::ThreadModel;

namespace {

sb::RectifiedStereo zed_mini() { return sb::test::zed_mini_like_stereo(); }

// A thread 25-30 cm from the camera (mm), s = 0 at the end furthest down the
// image (largest y) and nearest the camera.
Eigen::Vector3d thread_point(double s) {
    return {-60.0 + 120.0 * s, 40.0 - 70.0 * s + 15.0 * std::sin(4.0 * s), 260.0 + 30.0 * s};
}

void draw_pair(const sb::RectifiedStereo& stereo, sb::ImageBuffer& left, sb::ImageBuffer& right) {
    REQUIRE(sb::test::draw_thread_pair(stereo, thread_point, left, right));
}

double mean_distance_to_truth(const ThreadModel& model) {
    double sum = 0.0;
    for (int i = 0; i < 200; ++i) {
        const Eigen::Vector3d p = model.arc_length.point_at_arclength(model.curve, i / 199.0);
        double best = 1e300;
        for (int k = 0; k <= 2000; ++k) best = std::min(best, (thread_point(k / 2000.0) - p).norm());
        sum += best;
    }
    return sum / 200.0;
}

} // namespace

TEST_CASE("a reversed NURBS curve is the same curve traversed the other way") {
    sb::recon::ThreadCurve3d curve, reversed;
    std::vector<Eigen::Vector3d> ctrl;
    std::vector<double> weights;
    for (int i = 0; i < 8; ++i) {
        ctrl.emplace_back(i, std::sin(i), 0.5 * i * i);
        weights.push_back(1.0 + 0.1 * i);
    }
    const std::vector<double> knots = {0, 0, 0, 0, 0.1, 0.3, 0.6, 0.7, 1, 1, 1, 1};
    REQUIRE(curve.assign(ctrl, weights, knots));
    REQUIRE(sb::nurbs::reverse(curve, reversed));
    for (double u : {0.0, 0.05, 0.3, 0.55, 0.9, 1.0})
        CHECK((reversed.point(1.0 - u) - curve.point(u)).norm() < 1e-12);
    sb::recon::ThreadCurve3d empty;
    CHECK_FALSE(sb::nurbs::reverse(empty, reversed));
}

TEST_CASE("a stereo pair of probability maps becomes a 3D thread model, head end first") {
    const auto stereo = zed_mini();
    sb::ImageBuffer left(1280, 720, sb::PixelFormat::gray8), right(1280, 720, sb::PixelFormat::gray8);
    draw_pair(stereo, left, right);
    auto model = std::make_unique<ThreadModel>();

    SECTION("without the camera's pose the end higher in the image is the head") {
        auto tracing = StereoThreadTracing::create(stereo, {}, {}, 1280, 720, std::nullopt);
        REQUIRE(tracing);
        const auto report = (*tracing)->trace(left.view(), right.view(), *model);
        INFO("stage '" << report.failed_stage << "' " << report.error.reason << " rejection " << report.model.rejection);
        REQUIRE(report.failed_stage == std::string());
        REQUIRE(report.model.accepted);
        CHECK(report.model.mean_reprojection_error_px < 0.5);
        CHECK(mean_distance_to_truth(*model) < 1.0);
        // thread_point(1) is higher in the image (smaller y / z).
        const Eigen::Vector3d head = model->arc_length.point_at_arclength(model->curve, 0.0);
        CHECK((head - thread_point(1.0)).norm() < 3.0);
        CHECK((*tracing)->left_trace().size() > 100);
        CHECK((*tracing)->right_trace().size() > 100);
    }
    SECTION("with the camera's pose the end higher in the world is the head") {
        // World z along camera +y (camera looking along world -y, image
        // upside down): the end lower in the image is higher in the world.
        Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
        T.block<3, 3>(0, 0) << 1, 0, 0, 0, 0, 1, 0, 1, 0;
        T.block<3, 3>(0, 0).row(1) *= -1.0; // keep it a rotation
        auto tracing = StereoThreadTracing::create(stereo, {}, {}, 1280, 720, T);
        REQUIRE(tracing);
        const auto report = (*tracing)->trace(left.view(), right.view(), *model);
        REQUIRE(report.model.accepted);
        // (The ends are 150 mm apart; a few millimetres of depth error at
        // an end are the fit's, not the orientation's.)
        const Eigen::Vector3d head = model->arc_length.point_at_arclength(model->curve, 0.0);
        CHECK((head - thread_point(0.0)).norm() < 6.0);
    }
    SECTION("tracing a pair does not touch the heap") {
        auto tracing = StereoThreadTracing::create(stereo, {}, {}, 1280, 720, std::nullopt);
        REQUIRE(tracing);
        (void)(*tracing)->trace(left.view(), right.view(), *model);
        sb::diag::AllocCounterScope scope;
        for (int i = 0; i < 3; ++i) REQUIRE((*tracing)->trace(left.view(), right.view(), *model).model.accepted);
        CHECK(scope.thread_allocations() == 0);
    }
}

TEST_CASE("an empty map or an unmatched pair is reported, not modelled") {
    const auto stereo = zed_mini();
    sb::ImageBuffer left(1280, 720, sb::PixelFormat::gray8), right(1280, 720, sb::PixelFormat::gray8);
    auto tracing = StereoThreadTracing::create(stereo, {}, {}, 1280, 720, std::nullopt);
    REQUIRE(tracing);
    auto model = std::make_unique<ThreadModel>();
    auto report = (*tracing)->trace(left.view(), right.view(), *model);
    CHECK(report.failed_stage == std::string("trace left"));
    CHECK(report.error.code == sb::Errc::not_converged);
    // A thread in the left map only, and one 60 rows lower in the right.
    draw_pair(stereo, left, right);
    sb::ImageBuffer shifted(1280, 720, sb::PixelFormat::gray8);
    for (int y = 60; y < 720; ++y)
        std::copy(right.data() + (y - 60) * right.stride(), right.data() + (y - 59) * right.stride(), shifted.data() + y * shifted.stride());
    report = (*tracing)->trace(left.view(), shifted.view(), *model);
    CHECK(report.failed_stage == std::string());
    CHECK_FALSE(report.model.accepted);
}
