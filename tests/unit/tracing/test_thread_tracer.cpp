#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

using sb::trace::ThreadTracer;
using sb::trace::TracerParams;

namespace {

using Curve = std::function<Eigen::Vector2d(double)>;

std::vector<Eigen::Vector2d> sample_curve(const Curve& c, int n, double t0 = 0.0, double t1 = 1.0) {
    std::vector<Eigen::Vector2d> pts;
    for (int k = 0; k < n; ++k) pts.push_back(c(t0 + (t1 - t0) * k / (n - 1)));
    return pts;
}

/// One centre line from consecutive pieces, each starting where the one
/// before ends (its first point is dropped).
std::vector<Eigen::Vector2d> join_pieces(std::initializer_list<std::vector<Eigen::Vector2d>> pieces) {
    std::vector<Eigen::Vector2d> line;
    for (const auto& piece : pieces) line.insert(line.end(), piece.begin() + (line.empty() ? 0 : 1), piece.end());
    return line;
}

/// Draws a thread of `width` px along the polyline into `img` as a
/// probability ridge: 255 on the centre line falling linearly to 0 at
/// width / 2 + 1 px, like the detector's output on a thin thread.
void draw(sb::ImageBuffer& img, const std::vector<Eigen::Vector2d>& line, double width, int peak = 255) {
    const double r = 0.5 * width + 1.0;
    for (std::size_t k = 0; k + 1 < line.size(); ++k) {
        const Eigen::Vector2d a = line[k], b = line[k + 1], ab = b - a;
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)));
        const int x1 = std::min(img.width() - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r)));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)));
        const int y1 = std::min(img.height() - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r)));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const Eigen::Vector2d q(x, y);
                const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
                const double d = (a + ab * t - q).norm();
                const double v = d <= 0.5 * width ? 1.0 : std::max(0.0, 1.0 - (d - 0.5 * width));
                auto& px = img.data()[static_cast<std::size_t>(y) * img.stride() + x];
                px = std::max<int>(px, static_cast<int>(std::lround(peak * v)));
            }
    }
}

double distance_to(const std::vector<Eigen::Vector2d>& line, const Eigen::Vector2d& q, double* param = nullptr) {
    double best = 1e300;
    for (std::size_t k = 0; k + 1 < line.size(); ++k) {
        const Eigen::Vector2d a = line[k], ab = line[k + 1] - a;
        const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
        const double d = (a + ab * t - q).norm();
        if (d < best) {
            best = d;
            if (param) *param = (static_cast<double>(k) + t) / static_cast<double>(line.size() - 1);
        }
    }
    return best;
}

/// How far the trace strays from `line` (the farthest of its points).
double stray(const std::vector<Eigen::Vector2d>& line, std::span<const Eigen::Vector2d> trace) {
    double worst = 0.0;
    for (const auto& p : trace) worst = std::max(worst, distance_to(line, p));
    return worst;
}

/// How close the trace comes to `at` (the nearest of its points).
double reach(std::span<const Eigen::Vector2d> trace, const Eigen::Vector2d& at) {
    double nearest = 1e300;
    for (const auto& q : trace) nearest = std::min(nearest, (q - at).norm());
    return nearest;
}

/// A crop of a detector map from tests/data/tracing, a binary PGM (P5,
/// maxval 255, no comments) as tools write it, pasted at (x0, y0) into a
/// blank 1280x720 map: where it was in the image (the tracer's pixel
/// quantities scale with the image width).
sb::ImageBuffer load_map_crop(const std::string& name, int x0, int y0) {
    std::ifstream in(std::string(SB_TRACING_TEST_DIR) + "/" + name, std::ios::binary);
    std::string magic;
    int width = 0, height = 0, maxval = 0;
    in >> magic >> width >> height >> maxval;
    in.get(); // the one whitespace byte before the pixels
    REQUIRE(in.good());
    REQUIRE(magic == "P5");
    REQUIRE(maxval == 255);
    REQUIRE(x0 + width <= 1280);
    REQUIRE(y0 + height <= 720);
    std::vector<char> crop(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    in.read(crop.data(), static_cast<std::streamsize>(crop.size()));
    REQUIRE(in.gcount() == static_cast<std::streamsize>(crop.size()));
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            img.data()[static_cast<std::size_t>(y0 + y) * img.stride() + static_cast<std::size_t>(x0 + x)] =
                static_cast<std::uint8_t>(crop[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)]);
    return img;
}

// The drawn ridge reaches the threshold up to 1.2 px beyond the centre
// line's end points (half the width plus the fall-off), and so does the
// trace: the largest error allowed anywhere.
constexpr double kEndSlackPx = 1.3;

struct TraceCheck {
    double mean_error = 0.0;     // trace points to the true centre line
    double max_error = 0.0;
    double coverage = 0.0;       // true centre-line samples within 2 px of the trace
    int order_violations = 0;    // steps backwards along the true parameter (beyond 0.02)
};

TraceCheck check(const std::vector<Eigen::Vector2d>& truth, std::span<const Eigen::Vector2d> trace) {
    TraceCheck c;
    std::vector<Eigen::Vector2d> tr(trace.begin(), trace.end());
    // Order: each trace point's parameter is that of the truth points within
    // 1.5 px nearest in parameter to the previous one, so at a crossing the
    // strand the trace is on is taken, not the other.
    const double n = static_cast<double>(truth.size() - 1);
    double last = -1.0;
    int forward = 0, backward = 0;
    for (const auto& q : tr) {
        const double d = distance_to(truth, q);
        c.mean_error += d;
        c.max_error = std::max(c.max_error, d);
        double t = -1.0;
        for (std::size_t k = 0; k < truth.size(); ++k) {
            if ((truth[k] - q).norm() > 1.5) continue;
            const double tk = static_cast<double>(k) / n;
            if (t < 0.0 || (last >= 0.0 && std::abs(tk - last) < std::abs(t - last))) t = tk;
        }
        if (t < 0.0) continue;
        if (last >= 0.0) {
            if (t > last + 0.02) ++forward;
            if (t < last - 0.02) ++backward;
        }
        if (last < 0.0 || std::abs(t - last) > 0.02) last = t;
    }
    c.mean_error /= static_cast<double>(tr.size());
    c.order_violations = std::min(forward, backward);
    int covered = 0;
    for (const auto& q : truth) covered += distance_to(tr, q) <= 2.0 ? 1 : 0;
    c.coverage = static_cast<double>(covered) / static_cast<double>(truth.size());
    return c;
}

std::unique_ptr<ThreadTracer> make_tracer(int w = 1280, int h = 720, TracerParams p = {}) {
    auto t = ThreadTracer::create(p, w, h);
    REQUIRE(t);
    return std::move(*t);
}

} // namespace

TEST_CASE("a straight thin thread is traced end to end with sub-pixel accuracy") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    const auto truth = sample_curve([](double t) { return Eigen::Vector2d(300.0 + 500.0 * t, 200.0 + 180.3 * t); }, 200);
    draw(img, truth, 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck c = check(truth, r->points);
    INFO("segments " << r->stats.segments << " mean " << c.mean_error << " max " << c.max_error);
    CHECK(c.mean_error < 0.15);
    CHECK(c.max_error < kEndSlackPx);
    CHECK(c.coverage > 0.99);
    CHECK(c.order_violations == 0);
    CHECK(r->stats.dropped_segments == 0);
    CHECK(r->stats.caps_hit == 0);
    // Both ends reached (within 2 px), whichever way the trace runs.
    const Eigen::Vector2d a = r->points.front(), b = r->points.back();
    CHECK(std::min((a - truth.front()).norm() + (b - truth.back()).norm(),
                   (a - truth.back()).norm() + (b - truth.front()).norm()) < 4.0);
}

TEST_CASE("a curved thread with gaps in the detection becomes one ordered path") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    const Curve c = [](double t) { return Eigen::Vector2d(200.0 + 700.0 * t, 360.0 + 120.0 * std::sin(2.0 * M_PI * t)); };
    const auto truth = sample_curve(c, 400);
    // Three gaps of 8-20 px.
    for (const auto& [t0, t1] : {std::pair{0.0, 0.2}, {0.215, 0.5}, {0.52, 0.8}, {0.81, 1.0}})
        draw(img, sample_curve(c, 200, t0, t1), 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " mean " << k.mean_error << " max "
                     << k.max_error << " coverage " << k.coverage);
    CHECK(r->stats.dropped_segments == 0);
    CHECK(k.coverage > 0.98);
    CHECK(k.mean_error < 0.3);
    CHECK(k.max_error < 2.0);
    CHECK(k.order_violations == 0);
}

TEST_CASE("at a self-crossing the trace goes straight through") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    // A loop (a trochoid: one turn of radius 110 px drifting right; its
    // tightest bend has a radius of about 50 px); it crosses itself once.
    const Curve c = [](double t) {
        const double a = -0.6 * M_PI + 2.2 * M_PI * t;
        return Eigen::Vector2d(640.0 + 250.0 * (t - 0.5) + 110.0 * std::cos(a), 380.0 + 110.0 * std::sin(a));
    };
    const auto truth = sample_curve(c, 800);
    draw(img, truth, 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " mean " << k.mean_error << " max " << k.max_error << " coverage " << k.coverage);
    CHECK(k.coverage > 0.97);
    CHECK(k.order_violations == 0);
    CHECK(k.mean_error < 0.5);
}

TEST_CASE("false detections away from the thread and speckle are dropped") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    const auto truth = sample_curve([](double t) { return Eigen::Vector2d(300.0 + 600.0 * t, 500.0 - 200.0 * t * t); }, 300);
    draw(img, truth, 1.0);
    // A short stroke at right angles, far from the ends, and speckle.
    draw(img, sample_curve([](double t) { return Eigen::Vector2d(200.0, 100.0 + 60.0 * t); }, 20), 1.0);
    std::mt19937 rng(3);
    for (int k = 0; k < 300; ++k) {
        const int x = static_cast<int>(rng() % 1280), y = static_cast<int>(rng() % 720);
        img.data()[static_cast<std::size_t>(y) * img.stride() + x] = 200;
    }
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " dropped " << r->stats.dropped_segments << " removed "
                     << r->stats.removed_small_pixels << " max " << k.max_error);
    CHECK(r->stats.removed_small_pixels >= 250);
    CHECK(r->stats.dropped_segments >= 1);
    CHECK(k.max_error < kEndSlackPx);
    CHECK(k.coverage > 0.98);
}

TEST_CASE("a wide thread in a small endoscope image is centred") {
    sb::ImageBuffer img(640, 480, sb::PixelFormat::gray8);
    const auto truth = sample_curve([](double t) { return Eigen::Vector2d(80.0 + 450.0 * t, 240.0 + 100.0 * std::sin(3.0 * t)); }, 300);
    draw(img, truth, 4.0);
    auto tracer = make_tracer(1280, 720);
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("width " << r->stats.thread_width_px << " segments " << r->stats.segments << " mean " << k.mean_error
                  << " max " << k.max_error);
    CHECK(r->stats.thread_width_px > 2.5);
    CHECK(r->stats.thread_width_px < 7.0);
    CHECK(k.mean_error < 0.3);
    CHECK(k.coverage > 0.98);
    CHECK(r->stats.segments <= 3);
}

TEST_CASE("the tracer reports bad input and empty maps as errors") {
    auto tracer = make_tracer(640, 480);
    sb::ImageBuffer big(1280, 720, sb::PixelFormat::gray8);
    CHECK(tracer->trace(big.view()).error().code == sb::Errc::invalid_argument);
    sb::ImageBuffer rgb(64, 48, sb::PixelFormat::rgb8);
    CHECK(tracer->trace(rgb.view()).error().code == sb::Errc::invalid_argument);
    sb::ImageBuffer empty(640, 480, sb::PixelFormat::gray8);
    CHECK(tracer->trace(empty.view()).error().code == sb::Errc::not_converged);
    sb::ImageBuffer full(640, 480, sb::PixelFormat::gray8);
    std::fill(full.data(), full.data() + full.size_bytes(), 255);
    CHECK(tracer->trace(full.view()).error().code == sb::Errc::capacity_exceeded);
    // The tracer still works after an error (its buffers were cleared).
    const auto truth = sample_curve([](double t) { return Eigen::Vector2d(100.0 + 400.0 * t, 100.0 + 200.0 * t); }, 100);
    draw(empty, truth, 1.0);
    auto r = tracer->trace(empty.view());
    REQUIRE(r);
    CHECK(check(truth, r->points).coverage > 0.98);
}

TEST_CASE("bad tracer parameters are refused with the field's name") {
    TracerParams p;
    p.step_lengths_px[1] = 5.0; // not increasing
    auto r = ThreadTracer::create(p, 640, 480);
    REQUIRE_FALSE(r);
    CHECK(std::string(r.error().reason).find("step_lengths_px") != std::string::npos);
    TracerParams q;
    q.beam_width = 0;
    CHECK_FALSE(ThreadTracer::create(q, 640, 480));
    CHECK_FALSE(ThreadTracer::create(TracerParams{}, 8, 8));
    const auto refused_for = [](const TracerParams& bad) {
        auto refused = ThreadTracer::create(bad, 640, 480);
        return refused ? std::string("accepted") : std::string(refused.error().reason);
    };
    TracerParams ratio;
    ratio.trim_gap_ratio = -1.0;
    CHECK_THAT(refused_for(ratio), Catch::Matchers::Contains("trim_gap_ratio"));
    TracerParams turn;
    turn.trim_min_turn_deg = 200.0;
    CHECK_THAT(refused_for(turn), Catch::Matchers::Contains("trim_min_turn_deg"));
}

TEST_CASE("tracing is deterministic and does not touch the heap") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    const Curve c = [](double t) { return Eigen::Vector2d(200.0 + 800.0 * t, 360.0 + 150.0 * std::sin(5.0 * t)); };
    const auto truth = sample_curve(c, 400);
    draw(img, truth, 1.0);
    std::mt19937 rng(11);
    for (int k = 0; k < 2000; ++k) {
        const int x = static_cast<int>(rng() % 1280), y = static_cast<int>(rng() % 720);
        img.data()[static_cast<std::size_t>(y) * img.stride() + x] = static_cast<std::uint8_t>(rng() % 256);
    }
    auto tracer = make_tracer();
    auto first = tracer->trace(img.view());
    REQUIRE(first);
    const std::vector<Eigen::Vector2d> a(first->points.begin(), first->points.end());
    // What the trace is, independently of the tracer: the drawn curve, end
    // to end (200, 360) to (1000, 360 + 150 sin 5), through the speckle.
    CHECK(stray(truth, a) < 2.0);
    CHECK(reach(a, c(0.0)) < 3.0);
    CHECK(reach(a, c(1.0)) < 3.0);
    CHECK(reach(a, c(0.5)) < 2.0);
    sb::diag::AllocCounterScope scope;
    for (int round = 0; round < 5; ++round) {
        auto r = tracer->trace(img.view());
        REQUIRE(r);
        REQUIRE(r->points.size() == a.size());
        for (std::size_t i = 0; i < a.size(); ++i) REQUIRE(std::memcmp(&a[i], &r->points[i], sizeof(Eigen::Vector2d)) == 0);
    }
    CHECK(scope.thread_allocations() == 0);
}

TEST_CASE("the probe budget bounds the work on a pathological map") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    std::mt19937 rng(5);
    // A dense tangle of random strokes: every loop of the tracer has work.
    for (int k = 0; k < 300; ++k) {
        const Eigen::Vector2d a(rng() % 1280, rng() % 720), b(rng() % 1280, rng() % 720);
        draw(img, {a, a + (b - a) * 0.15}, 1.0);
    }
    TracerParams p;
    p.max_step_probes = 50000;
    p.max_mask_pixels = 60000; // the tangle has more mask than the default cap
    auto tracer = make_tracer(1280, 720, p);
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    // At most one fan's worth of probes past the budget.
    CHECK(r->stats.probes <= p.max_step_probes + 4 * 10 * 1);
    CHECK(r->stats.caps_hit != 0);
}

TEST_CASE("a sharp corner (the wound) is one path") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    // Down to the wound at (640, 500), then back up at 35 degrees from the
    // strand coming in: a V, as where the thread enters and leaves the tissue.
    std::vector<Eigen::Vector2d> truth = sample_curve([](double t) { return Eigen::Vector2d(560.0 + 80.0 * t, 200.0 + 300.0 * t); }, 150);
    const auto up = sample_curve([](double t) { return Eigen::Vector2d(640.0 + 230.0 * t, 500.0 - 220.0 * t); }, 150);
    truth.insert(truth.end(), up.begin() + 1, up.end());
    draw(img, truth, 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " coverage " << k.coverage);
    CHECK(k.coverage > 0.97);
    CHECK(k.order_violations == 0);
    CHECK(r->stats.dropped_segments == 0);
}

TEST_CASE("at a junction with a short stub the thread continues along the long sides") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    // A long strand down to (600, 450) that goes on 25 px beyond (the stub,
    // where the thread disappears into the tissue), and the tail leaving
    // from the junction to the right.
    const auto strand = sample_curve([](double t) { return Eigen::Vector2d(580.0 + 20.0 * t, 150.0 + 300.0 * t); }, 200);
    const auto stub = sample_curve([](double t) { return Eigen::Vector2d(600.0 + 2.0 * t, 450.0 + 25.0 * t); }, 20);
    const auto tail = sample_curve([](double t) { return Eigen::Vector2d(600.0 + 300.0 * t, 450.0 - 60.0 * std::sin(1.5 * t)); }, 200);
    draw(img, strand, 1.0);
    draw(img, stub, 1.0);
    draw(img, tail, 1.0);
    std::vector<Eigen::Vector2d> truth = strand;
    truth.insert(truth.end(), tail.begin() + 1, tail.end());
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " coverage " << k.coverage << " max " << k.max_error);
    CHECK(k.coverage > 0.97);
    CHECK(k.order_violations == 0);
}

TEST_CASE("a small curl on a long thread is spliced back in, not cut across") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    // A straight thread with one loop of 12 px radius in its middle: the
    // steps go straight across the crossing, the loop is traced on its own
    // and spliced back. Its stretch next to the strand lies in the strand's
    // erase corridor, so part of it is covered by the strand only.
    constexpr double kR = 12.0;
    const auto truth = join_pieces({
        sample_curve([](double t) { return Eigen::Vector2d(300.0 + 330.0 * t, 360.0); }, 150),
        sample_curve([](double t) {
            const double a = -M_PI / 2.0 + 2.0 * M_PI * t;
            return Eigen::Vector2d(630.0 + kR * std::cos(a) + 8.0 * t, 360.0 + kR + kR * std::sin(a));
        }, 100),
        sample_curve([](double t) { return Eigen::Vector2d(638.0 + 330.0 * t, 360.0); }, 150),
    });
    draw(img, truth, 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " coverage " << k.coverage << " length " << r->stats.length_px);
    CHECK(r->stats.dropped_segments == 0);
    // (The truth is sampled 3x denser round the loop than along the line, so
    // the corridor's ~14 px of loop weigh 6% here.)
    CHECK(k.coverage > 0.93);
    // Longer than the straight line through the crossing (668 px): the loop
    // (75 px round) is in.
    CHECK(r->stats.length_px > 668.0 + 40.0);
}

TEST_CASE("a teardrop loop traced in two pieces is spliced back in at its crossing") {
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    // The thread comes down to a crossing X, runs out along the upper side
    // of a narrow teardrop to its tip, comes back along the lower side,
    // crosses itself at X and goes on to the left (tiers-300004 frame 3 has
    // one). The tracer takes the short turn at X and traces the two sides
    // as pieces of their own; the merge joins them where they nearly touch,
    // at X, not round the tip, so the joined piece touches the thread only
    // in its middle.
    const auto truth = join_pieces({
        sample_curve([](double t) { return Eigen::Vector2d(600.0, 120.0 + 240.0 * t); }, 120), // down to X
        sample_curve([](double t) { // the upper side
            return Eigen::Vector2d(600.0 + 100.0 * t, 360.0 - 3.0 * std::sin(M_PI * t) - 3.0 * t);
        }, 100),
        sample_curve([](double t) { // round the tip
            const double a = -M_PI / 2.0 + M_PI * t;
            return Eigen::Vector2d(700.0 + 3.5 * std::cos(a), 360.5 + 3.5 * std::sin(a));
        }, 30),
        sample_curve([](double t) { // the lower side, back to X
            return Eigen::Vector2d(700.0 - 100.0 * t, 364.0 + 4.0 * std::sin(M_PI * t) - 4.0 * t);
        }, 100),
        sample_curve([](double t) { return Eigen::Vector2d(600.0 - 300.0 * t, 360.0 - 1.0 * t); }, 150),
    });
    draw(img, truth, 1.5);
    auto tracer = make_tracer(); // the trace's points live in its workspace
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const TraceCheck k = check(truth, r->points);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " coverage " << k.coverage);
    // Measured: 3 segments, 2 merges, coverage 0.978; without the splice
    // at the loop's middle the teardrop was dropped (coverage 0.536).
    CHECK(r->stats.dropped_segments == 0);
    CHECK(k.coverage > 0.95);
    // Not checked: the direction round the teardrop. Its two sides meet X
    // almost parallel, so the angles there do not tell which side the
    // thread took first (here the splice runs it the other way round).
}

TEST_CASE("a long tail that stops short of a small loop joins it, even where the stub it cuts is long") {
    // The learned detector's map of tiers-300004 frame 3 (left), around the
    // thread, pasted where it was in the 1280x720 image (the tracer's pixel
    // quantities scale with the image width). A tail comes up to a small
    // loop, which is traced from its far side; the tail's end lies next to
    // the inside of the loop's segment, 45 px of loop from that segment's
    // end: longer than the stub a T-join could cut before (5 steps), so the
    // 186 px tail was dropped. A long chain may now cut a stub of up to 30%
    // of its own length.
    sb::ImageBuffer img = load_map_crop("tail_meets_loop_611_269.pgm", 611, 269);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " length " << r->stats.length_px);
    // The tail's far end (about (649, 590)) is in the trace.
    CHECK(reach(r->points, Eigen::Vector2d(649.0, 590.0)) < 5.0);
    CHECK(r->stats.length_px > 400.0);
}

TEST_CASE("a piece that comes back round a hidden turn joins the thread's end, but a false line crossing near it does not") {
    // A strand to (600, 400), out of sight round a hairpin (an occluder, the
    // pad's edge), and the thread coming back 45 px away heading the other
    // way: a bend of 180 degrees over a gap the merge never joins.
    const auto out = sample_curve([](double t) { return Eigen::Vector2d(200.0 + 400.0 * t, 400.0 - 30.0 * t * t); }, 300);
    const auto back = sample_curve([](double t) { return Eigen::Vector2d(620.0 - 250.0 * t, 330.0 - 60.0 * t); }, 200);
    std::vector<Eigen::Vector2d> truth = out;
    truth.insert(truth.end(), back.begin(), back.end());
    SECTION("the piece beyond the turn is joined") {
        sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
        draw(img, out, 1.0);
        draw(img, back, 1.0);
        auto tracer = make_tracer();
        auto r = tracer->trace(img.view());
        REQUIRE(r);
        const TraceCheck k = check(truth, r->points);
        INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                         << " rejoined " << r->stats.rejoined_pieces << " coverage " << k.coverage);
        CHECK(k.coverage > 0.97);
        CHECK(r->stats.rejoined_pieces == 1);
        CHECK(r->stats.dropped_segments == 0);
        // Without the rejoin the shorter piece is left out.
        TracerParams off;
        off.rejoin_max_gap_px = 0.0;
        auto plain = make_tracer(1280, 720, off);
        auto q = plain->trace(img.view());
        REQUIRE(q);
        CHECK(check(truth, q->points).coverage < 0.7);
        CHECK(q->stats.dropped_segments == 1);
    }
    SECTION("a straight false line passing below the end stays out") {
        // A dark mark on the tissue detected as thread: 150 px long, 35 px
        // below the thread's end (beyond the reach of a T-join), its left
        // end 57 px away.
        sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
        const auto mark = sample_curve([](double t) { return Eigen::Vector2d(555.0 + 150.0 * t, 405.0); }, 100);
        draw(img, out, 1.0);
        draw(img, mark, 1.0);
        auto tracer = make_tracer();
        auto r = tracer->trace(img.view());
        REQUIRE(r);
        INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                         << " rejoined " << r->stats.rejoined_pieces);
        CHECK(r->stats.rejoined_pieces == 0);
        CHECK(stray(out, r->points) < kEndSlackPx + 0.5);
    }
}

TEST_CASE("a T-join's stub is closed at the junction or run out and back, and the piece beyond a hidden stretch joins the thread's end") {
    // tiers-300005 frame 0: the thread comes from the needle to a junction,
    // where a strand runs down 30 px to a hairpin whose two sides overlap
    // (the stub) and up to the pad's back edge; it goes on out of sight
    // along the edge and comes back 35 px to the left as an arc on the table
    // behind. The arc's lower end lies straight ahead of the stub's end at
    // the junction (85 px): a join there would branch off the thread.
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    const auto bezier = [](Eigen::Vector2d a, Eigen::Vector2d c, Eigen::Vector2d b) {
        return [=](double t) { return Eigen::Vector2d((1 - t) * (1 - t) * a + 2 * t * (1 - t) * c + t * t * b); };
    };
    const auto from_needle = sample_curve(bezier({740, 285}, {735, 322}, {688, 334}), 100);
    const auto strand = sample_curve([](double t) { return Eigen::Vector2d(690.0, 364.0 - 98.0 * t); }, 100);
    const auto arc = sample_curve(bezier({654, 266}, {630, 221}, {652, 184}), 100);
    draw(img, from_needle, 1.0);
    draw(img, strand, 1.0);
    draw(img, arc, 1.0);
    const Eigen::Vector2d needle(740, 285), far_end(652, 184), hairpin(690, 364);
    const auto run = [&](double stub_excursion_max_px) {
        TracerParams p;
        p.stub_excursion_max_px = stub_excursion_max_px;
        auto tracer = make_tracer(1280, 720, p);
        auto r = tracer->trace(img.view());
        REQUIRE(r);
        const std::vector<Eigen::Vector2d> trace(r->points.begin(), r->points.end());
        int arc_covered = 0;
        for (const auto& q : arc) arc_covered += distance_to(trace, q) <= 2.0 ? 1 : 0;
        INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                         << " rejoined " << r->stats.rejoined_pieces << " excursions " << r->stats.stub_excursions
                         << " arc covered " << arc_covered);
        // The arc is in the thread, joined to the strand's upper end, and
        // the thread runs from the needle to the arc's far end.
        CHECK(arc_covered >= 95);
        const Eigen::Vector2d head = trace.front(), tip = trace.back();
        CHECK(std::min((head - needle).norm(), (tip - needle).norm()) < 3.0);
        CHECK(std::min((head - far_end).norm(), (tip - far_end).norm()) < 3.0);
        return std::make_pair(r->stats, distance_to(trace, hairpin));
    };
    SECTION("the stub dropped: closed at the junction") {
        const auto [stats, to_hairpin] = run(0.0);
        CHECK(stats.dropped_segments == 1); // the stub
        CHECK(stats.stub_excursions == 0);
        CHECK(to_hairpin > 20.0);
    }
    SECTION("the stub run out to the hairpin and back (the default)") {
        const auto [stats, to_hairpin] = run(TracerParams{}.stub_excursion_max_px);
        CHECK(stats.dropped_segments == 0);
        CHECK(stats.stub_excursions == 1);
        CHECK(to_hairpin < kEndSlackPx + 1.0);
    }
}

TEST_CASE("a T-join's stub that is a second trace of thread the path has is removed, not run out and back") {
    // Traces the map crop and checks that the stub was removed as on the
    // path and that the trace passes its tip once: runs of consecutive
    // trace points within 2 px of it (run out and back, the stub added one).
    const auto check_removed = [](const std::string& crop, int x0, int y0, const Eigen::Vector2d& stub_tip) {
        sb::ImageBuffer img = load_map_crop(crop, x0, y0);
        auto tracer = make_tracer();
        auto r = tracer->trace(img.view());
        REQUIRE(r);
        int passes = 0;
        bool inside = false;
        for (const auto& p : r->points) {
            const bool near = (p - stub_tip).norm() <= 2.0;
            passes += near && !inside ? 1 : 0;
            inside = near;
        }
        INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                         << " excursions " << r->stats.stub_excursions << " on path " << r->stats.stubs_on_path
                         << " passes " << passes);
        CHECK(r->stats.stubs_on_path == 1);
        CHECK(passes == 1);
    };
    SECTION("a stub up a strand from where a loop crosses it (tiers-300018 frame 3, left)") {
        // The thread comes down from the needle, loops round and crosses its
        // first strand; a piece traced on from the crossing runs 22 px up
        // that strand to (767, 336). Run out and back, the path passed there
        // twice, and the right image, which sees the crossing elsewhere, got
        // a 17 px spike.
        check_removed("stub_along_strand_700_305.pgm", 700, 305, {766.9, 335.9});
    }
    SECTION("a stub round a small loop that the kept side runs round too (tiers-300013 frame 1, left)") {
        // A piece of a small loop, 22 px from where the loop closes to
        // (596, 300), cut as a stub by a piece that itself runs round the
        // whole loop and on. Run out and back, the path went round that
        // part of the loop three times.
        check_removed("loop_traced_twice_585_258.pgm", 585, 258, {595.7, 299.5});
    }
}

TEST_CASE("a loop whose two ends meet at its crossing is spliced in there, not T-joined to the strand beside it") {
    // The exact mask of tiers-300013 frame 1 (left) as the detection: the
    // thread runs from the needle (664, 271) down into a loop, out along a
    // line to a hairpin (663, 340) whose two sides are one line, back up
    // through a second small loop to the pad's far edge (640, 268). The
    // small loop was traced in two pieces whose ends meet 6 px apart at its
    // crossing. T-joined by an end into the strand beside it, it took that
    // strand's end, and the rest of the thread was left to a join across
    // the 24 px between the thread's two ends at the top.
    sb::ImageBuffer img = load_map_crop("loops_at_two_crossings_588_262.pgm", 588, 262);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    const std::vector<Eigen::Vector2d> trace(r->points.begin(), r->points.end());
    const Eigen::Vector2d needle(664, 271), far_edge(640, 268), hairpin(663, 340), small_loop(596, 307);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " rejoined " << r->stats.rejoined_pieces << " excursions " << r->stats.stub_excursions << " ends "
                     << trace.front().transpose() << " / " << trace.back().transpose());
    const Eigen::Vector2d head = trace.front(), tip = trace.back();
    CHECK(std::min((head - needle).norm(), (tip - needle).norm()) < 4.0);
    CHECK(std::min((head - far_edge).norm(), (tip - far_edge).norm()) < 4.0);
    CHECK(r->stats.rejoined_pieces == 0);
    CHECK(distance_to(trace, hairpin) < 3.0);
    CHECK(distance_to(trace, small_loop) < 2.0);
}

TEST_CASE("a small loop at the thread's end joins where its ends meet the thread, not across a gap to another end") {
    // The exact mask of tiers-300003 frame 3 (left) as the detection: a
    // teardrop whose crossing lies where the thread comes down from the
    // needle. The loop was traced as a piece of its own, its two ends 3 px
    // apart at the crossing. Its cheapest join ran straight on, 44 px across
    // empty tissue to another strand's end, and the thread ended in the loop
    // (the trace 10.5 px off the mask along that join; the frame's model
    // scored 0.91 px and 1.14 mm, and 0.63 px and 0.73 mm once the loop
    // joined the strands at its crossing).
    sb::ImageBuffer img = load_map_crop("teardrop_at_end_648_289.pgm", 648, 289);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " gap " << r->stats.gap_px << " ends " << r->points.front().transpose() << " / "
                     << r->points.back().transpose());
    // The loop is run round inside the thread, and neither end is in it.
    const Eigen::Vector2d loop_centre(716.0, 308.0);
    CHECK((r->points.front() - loop_centre).norm() > 15.0);
    CHECK((r->points.back() - loop_centre).norm() > 15.0);
    CHECK(r->stats.dropped_segments == 0);
    CHECK(reach(r->points, Eigen::Vector2d(717.0, 303.0)) < 2.0); // the loop's top
}

TEST_CASE("a speck beside the thread's end, joined across a longer gap at a turn, is dropped, but a piece straight on stays") {
    // The thread ends at (600, 400). A speck 14 px long (a scrap of a small
    // loop, a false detection on the pad's edge) lies 20 px away, at right
    // angles: the merge joins it, which draws the thread's end out over
    // empty tissue (tiers-300012 frame 1 with the learned detector).
    const auto thread = sample_curve([](double t) { return Eigen::Vector2d(200.0 + 400.0 * t, 400.0); }, 300);
    const auto speck = sample_curve([](double t) { return Eigen::Vector2d(612.0, 416.0 + 14.0 * t); }, 28);
    sb::ImageBuffer img(1280, 720, sb::PixelFormat::gray8);
    draw(img, thread, 1.0);
    draw(img, speck, 1.0);
    auto tracer = make_tracer();
    auto r = tracer->trace(img.view());
    REQUIRE(r);
    INFO("segments " << r->stats.segments << " merges " << r->stats.merges << " dropped " << r->stats.dropped_segments
                     << " trimmed " << r->stats.trimmed_pieces);
    CHECK(r->stats.trimmed_pieces == 1);
    CHECK(reach(r->points, Eigen::Vector2d(612.0, 423.0)) > 10.0);
    CHECK(stray(thread, r->points) < kEndSlackPx + 0.5);
    CHECK(check(thread, r->points).coverage > 0.97);
    // Without the rule the speck is the thread's end.
    TracerParams off;
    off.trim_gap_ratio = 0.0;
    auto plain = make_tracer(1280, 720, off);
    auto q = plain->trace(img.view());
    REQUIRE(q);
    CHECK(q->stats.trimmed_pieces == 0);
    CHECK(reach(q->points, Eigen::Vector2d(612.0, 423.0)) < 3.0);

    SECTION("a piece beyond an occluder, straight on, stays") {
        // The thread under a tool for 40 px, then 25 px of it in sight.
        const auto before = sample_curve([](double t) { return Eigen::Vector2d(200.0 + 360.0 * t, 400.0); }, 300);
        const auto beyond = sample_curve([](double t) { return Eigen::Vector2d(600.0 + 25.0 * t, 400.0); }, 30);
        sb::ImageBuffer occluded(1280, 720, sb::PixelFormat::gray8);
        draw(occluded, before, 1.0);
        draw(occluded, beyond, 1.0);
        auto s = tracer->trace(occluded.view());
        REQUIRE(s);
        INFO("segments " << s->stats.segments << " dropped " << s->stats.dropped_segments << " trimmed " << s->stats.trimmed_pieces);
        CHECK(s->stats.trimmed_pieces == 0);
        CHECK(s->stats.dropped_segments == 0);
        CHECK(reach(s->points, Eigen::Vector2d(624.0, 400.0)) < 3.0);
    }
}
