#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/nurbs/arc_length.hpp"
#include "suturebox/tracking/thread_tracker.hpp"
#include "thread_maps.hpp"

using sb::recon::ThreadModel;
using sb::track::CorrectionMode;
using sb::track::ThreadTracker;
using sb::track::TrackState;

namespace {

sb::RectifiedStereo zed_mini() { return sb::test::zed_mini_like_stereo(); }

// A thread 25-30 cm from the camera (mm), moved by `shift` and visible from
// s = 0 to s = `visible`.
struct Thread {
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    double visible = 1.0;
    Eigen::Vector3d operator()(double s) const {
        s *= visible;
        return Eigen::Vector3d(-60.0 + 120.0 * s, 40.0 - 70.0 * s + 15.0 * std::sin(4.0 * s), 260.0 + 30.0 * s) + shift;
    }
    double length() const {
        double L = 0.0;
        for (int k = 1; k <= 4000; ++k) L += ((*this)(k / 4000.0) - (*this)((k - 1) / 4000.0)).norm();
        return L;
    }
};

struct Maps {
    sb::ImageBuffer left{1280, 720, sb::PixelFormat::gray8};
    sb::ImageBuffer right{1280, 720, sb::PixelFormat::gray8};
    explicit Maps(const Thread& t) { REQUIRE(sb::test::draw_thread_pair(zed_mini(), t, left, right)); }
    Maps() = default;
};

double mean_distance(const ThreadModel& model, const Thread& t) {
    double sum = 0.0;
    for (int i = 0; i < 200; ++i) {
        const Eigen::Vector3d p = model.arc_length.point_at_arclength(model.curve, i / 199.0);
        double best = 1e300;
        for (int k = 0; k <= 2000; ++k) best = std::min(best, (t(k / 2000.0) - p).norm());
        sum += best;
    }
    return sum / 200.0;
}

std::unique_ptr<ThreadTracker> make_tracker(CorrectionMode mode = CorrectionMode::full) {
    sb::track::TrackingParams params;
    params.mode = mode;
    auto t = ThreadTracker::create(zed_mini(), {}, {}, params, 1280, 720, std::nullopt);
    REQUIRE(t.has_value());
    return std::move(*t);
}

} // namespace

TEST_CASE("the tracker follows a moving thread frame to frame without touching the heap") {
    auto tracker = make_tracker();
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    Maps first(thread);
    auto r = tracker->step(first.left.view(), first.right.view(), *model);
    REQUIRE(r.state == TrackState::init);
    CHECK(tracker->tracking());
    CHECK(mean_distance(*model, thread) < 0.5);
    for (int frame = 1; frame <= 6; ++frame) {
        thread.shift = Eigen::Vector3d(1.5 * frame, -0.8 * frame, 0.5 * frame);
        Maps maps(thread);
        sb::diag::AllocCounterScope scope;
        r = tracker->step(maps.left.view(), maps.right.view(), *model);
        const auto allocations = scope.thread_allocations();
        INFO("frame " << frame << ": " << r.reason_text());
        REQUIRE(r.state == TrackState::tracked);
        CHECK(allocations == 0);
        CHECK(r.traced);
        CHECK(r.mask_support > 0.95);
        CHECK(r.trace_agreement > 0.95);
        CHECK(mean_distance(*model, thread) < 0.5);
        CHECK(model->arc_length.total_length() == Approx(thread.length()).epsilon(0.02));
    }
    // The prediction for the detector's tiles is the model's projection.
    std::vector<float> xl(400), xr(400);
    REQUIRE(tracker->predicted(xl, xr) == 200);
    auto px = zed_mini().project(model->arc_length.point_at_arclength(model->curve, 0.0));
    REQUIRE(px.has_value());
    CHECK(std::hypot(xl[0] - px->left.x(), xl[1] - px->left.y()) < 0.5);
}

TEST_CASE("the tracked model grows and shrinks with the visible thread") {
    auto tracker = make_tracker();
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    thread.visible = 0.9;
    for (int frame = 0; frame < 8; ++frame) {
        // Pulled in for four frames, then let out again.
        thread.visible = frame < 4 ? 0.9 - 0.04 * frame : 0.78 + 0.04 * (frame - 4);
        Maps maps(thread);
        const auto r = tracker->step(maps.left.view(), maps.right.view(), *model);
        INFO("frame " << frame << ": " << r.reason_text());
        REQUIRE(r.state == (frame == 0 ? TrackState::init : TrackState::tracked));
        CHECK(model->arc_length.total_length() == Approx(thread.length()).epsilon(0.03));
    }
}

TEST_CASE("a thread does not stretch: an update that changes the model's length too much is lost") {
    // From 60% of the thread in view to all of it in one frame: the
    // update cannot follow (the trace corrections draw the model out
    // further than max_length_change allows), so the frame re-traces afresh.
    // (The trace's agreement would catch this one too: it is left out, so
    // that the length alone decides.)
    sb::track::TrackingParams params;
    params.min_trace_agreement = 0.0;
    auto made = ThreadTracker::create(zed_mini(), {}, {}, params, 1280, 720, std::nullopt);
    REQUIRE(made.has_value());
    auto& tracker = *made;
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    thread.visible = 0.6;
    Maps first(thread);
    REQUIRE(tracker->step(first.left.view(), first.right.view(), *model).state == TrackState::init);
    const double before = model->arc_length.total_length();
    thread.visible = 1.0;
    Maps longer(thread);
    const auto r = tracker->step(longer.left.view(), longer.right.view(), *model);
    INFO(r.reason_text());
    REQUIRE(r.state == TrackState::reinit);
    CHECK(std::string(r.reason_text()).find("length changed from") != std::string::npos);
    CHECK(model->arc_length.total_length() == Approx(thread.length()).epsilon(0.03));
    CHECK(model->arc_length.total_length() > 1.5 * before);

    // Without the guard the stretched update would pass as tracked.
    params.max_length_change = 1.0;
    auto loose = ThreadTracker::create(zed_mini(), {}, {}, params, 1280, 720, std::nullopt);
    REQUIRE(loose.has_value());
    REQUIRE((*loose)->step(first.left.view(), first.right.view(), *model).state == TrackState::init);
    CHECK((*loose)->step(longer.left.view(), longer.right.view(), *model).state == TrackState::tracked);

    sb::track::TrackingParams bad;
    bad.max_length_change = 0.0;
    CHECK_FALSE(ThreadTracker::create(zed_mini(), {}, {}, bad, 1280, 720, std::nullopt).has_value());
}

TEST_CASE("the tracker gives the same model bit for bit on the same frames") {
    auto a = make_tracker();
    auto b = make_tracker();
    auto ma = std::make_unique<ThreadModel>();
    auto mb = std::make_unique<ThreadModel>();
    for (int frame = 0; frame < 3; ++frame) {
        Thread thread;
        thread.shift = Eigen::Vector3d(2.0 * frame, 0.0, 0.0);
        Maps maps(thread);
        REQUIRE(a->step(maps.left.view(), maps.right.view(), *ma).has_model());
        REQUIRE(b->step(maps.left.view(), maps.right.view(), *mb).has_model());
        for (int i = 0; i < ma->curve.num_control_points(); ++i) {
            const Eigen::Vector3d pa = ma->curve.control_point(i), pb = mb->curve.control_point(i);
            REQUIRE(std::memcmp(pa.data(), pb.data(), sizeof(double) * 3) == 0);
        }
        // And the model is the thread that was drawn: on it, and as long.
        INFO("frame " << frame);
        CHECK(mean_distance(*ma, thread) < 0.5);
        CHECK(ma->arc_length.total_length() == Approx(thread.length()).epsilon(0.03));
    }
}

TEST_CASE("the tracker knows when it is lost: it reinitialises from a fresh 3D tracing, or reports no model") {
    auto tracker = make_tracker();
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    Maps maps(thread);
    REQUIRE(tracker->step(maps.left.view(), maps.right.view(), *model).state == TrackState::init);

    SECTION("a jump the corrections cannot follow") {
        thread.shift = Eigen::Vector3d(40.0, 25.0, 0.0); // ~100 px in the image
        Maps jumped(thread);
        const auto r = tracker->step(jumped.left.view(), jumped.right.view(), *model);
        CHECK(r.state == TrackState::reinit);
        CHECK(std::string(r.reason_text()).find("mask") != std::string::npos);
        CHECK(mean_distance(*model, thread) < 0.5);
        CHECK(tracker->tracking());
    }
    SECTION("an empty detection: no traces, no mask") {
        Maps empty;
        const auto r = tracker->step(empty.left.view(), empty.right.view(), *model);
        CHECK(r.state == TrackState::lost);
        CHECK_FALSE(r.has_model());
        CHECK_FALSE(r.traced);
        CHECK(std::string(r.reason_text()).find("trace left failed") != std::string::npos);
        CHECK_FALSE(tracker->tracking());
        // The next good frame starts again.
        CHECK(tracker->step(maps.left.view(), maps.right.view(), *model).state == TrackState::init);
    }
}

TEST_CASE("while the tracer fails the mask term holds the model, for a bounded number of frames") {
    // A tracer that refuses maps of more than 4000 mask pixels, and frames
    // with a large false detection in a far corner: the tracer fails
    // (capacity), the distance transform around the model does not see it.
    sb::trace::TracerParams tracer;
    tracer.max_mask_pixels = 4000;
    sb::track::TrackingParams params;
    auto made = ThreadTracker::create(zed_mini(), tracer, {}, params, 1280, 720, std::nullopt);
    REQUIRE(made.has_value());
    ThreadTracker& tracker = **made;
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    Maps maps(thread);
    REQUIRE(tracker.step(maps.left.view(), maps.right.view(), *model).state == TrackState::init);
    for (int frame = 1; frame <= params.max_trace_failures + 1; ++frame) {
        thread.shift = Eigen::Vector3d(0.5 * frame, 0.0, 0.0);
        Maps blotted(thread);
        for (int y = 0; y < 80; ++y)
            for (int x = 0; x < 80; ++x) blotted.left.data()[y * 1280 + x] = blotted.right.data()[y * 1280 + x] = 255;
        const auto r = tracker.step(blotted.left.view(), blotted.right.view(), *model);
        INFO("frame " << frame << ": " << r.reason_text());
        CHECK_FALSE(r.traced);
        CHECK(r.trace_failures == frame);
        if (frame <= params.max_trace_failures) {
            REQUIRE(r.state == TrackState::tracked);
            CHECK(mean_distance(*model, thread) < 0.5);
        } else {
            CHECK(r.state == TrackState::lost);
            CHECK(std::string(r.reason_text()).find("the tracer failed 4 frames running") != std::string::npos);
            CHECK_FALSE(tracker.tracking());
        }
    }
}

TEST_CASE("tracking mode none traces every frame afresh, and bad parameters are refused") {
    auto tracker = make_tracker(CorrectionMode::none);
    auto model = std::make_unique<ThreadModel>();
    Thread thread;
    Maps maps(thread);
    for (int i = 0; i < 2; ++i) CHECK(tracker->step(maps.left.view(), maps.right.view(), *model).state == TrackState::init);

    sb::track::TrackingParams bad;
    bad.correction_points = 20;
    CHECK_FALSE(ThreadTracker::create(zed_mini(), {}, {}, bad, 1280, 720, std::nullopt).has_value());
    bad = {};
    bad.min_mask_support = 1.5;
    auto refused = ThreadTracker::create(zed_mini(), {}, {}, bad, 1280, 720, std::nullopt);
    REQUIRE_FALSE(refused.has_value());
    CHECK(std::string(refused.error().reason).find("min_mask_support") != std::string::npos);
    CHECK(sb::track::correction_mode_from("trace") == CorrectionMode::trace);
    CHECK_FALSE(sb::track::correction_mode_from("kalman").has_value());
}

TEST_CASE("when the full update fails its checks, the mask term from the same start may hold the model, by its own bars") {
    // A length bar no full update can meet (the trace term always moves the
    // length a little) makes every full update fail; the mask term's retry,
    // with its own bars, then holds the model from where it was.
    sb::track::TrackingParams params;
    params.max_length_change = 1e-6;
    params.retry_min_mask_support = 0.9;
    params.retry_min_trace_agreement = 0.7;
    params.retry_max_length_change = 0.15;
    Thread thread;
    Maps first(thread);
    thread.shift = Eigen::Vector3d(1.0, -0.5, 0.3);
    Maps moved(thread);
    const auto run = [&](const sb::track::TrackingParams& p) {
        auto made = ThreadTracker::create(zed_mini(), {}, {}, p, 1280, 720, std::nullopt);
        REQUIRE(made.has_value());
        auto model = std::make_unique<ThreadModel>();
        REQUIRE((*made)->step(first.left.view(), first.right.view(), *model).state == TrackState::init);
        sb::diag::AllocCounterScope scope;
        const auto r = (*made)->step(moved.left.view(), moved.right.view(), *model);
        CHECK(scope.thread_allocations() == 0);
        return std::make_pair(r, mean_distance(*model, thread));
    };
    const auto [held, held_distance] = run(params);
    INFO(held.reason_text());
    CHECK(held.state == TrackState::tracked);
    CHECK(held.held_by_mask);
    CHECK(std::string(held.reason_text()).find("full update: the model's length changed") == 0);
    CHECK(held_distance < 0.5); // the mask term followed the move

    // Its bars are its own: one it cannot meet, and the frame is traced afresh.
    sb::track::TrackingParams strict = params;
    strict.retry_min_mask_support = 1.0;
    strict.retry_max_length_change = 1e-6;
    const auto [fresh, fresh_distance] = run(strict);
    CHECK(fresh.state == TrackState::reinit);
    CHECK_FALSE(fresh.held_by_mask);
    CHECK(std::string(fresh.reason_text()).find("; mask term: ") != std::string::npos);

    // And without the retry (when_full_fails: fresh) the full update's failure is a fresh tracing at once.
    sb::track::TrackingParams no_retry = params;
    no_retry.retry_with_mask_term = false;
    const auto [direct, direct_distance] = run(no_retry);
    CHECK(direct.state == TrackState::reinit);
    CHECK_FALSE(direct.held_by_mask);
    CHECK(direct_distance < 0.5);
}
