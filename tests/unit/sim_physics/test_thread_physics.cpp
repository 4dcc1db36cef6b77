// Tests of sb::sim::ThreadPhysics. Threads are short (10-15 cm, ~150-190
// nodes) and runs last at most a few simulated seconds so the Debug+ASan
// binary stays fast; the 40 cm figures are the benchmark's job.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/sim/random.hpp"
#include "suturebox/sim/thread_layout.hpp"
#include "suturebox/sim/thread_physics.hpp"
#include "suturebox/sim/world.hpp"

using sb::Errc;
using sb::sim::DrapeSpec;
using sb::sim::Phantom;
using sb::sim::Rng;
using sb::sim::ThreadParams;
using sb::sim::ThreadPhysics;
using sb::sim::ThreadPolyline;

namespace {

Phantom test_phantom() {
    Phantom ph;
    ph.wound_local = Eigen::Vector2d(0.0, 0.0);
    return ph; // 150 x 100 x 12 mm at the origin
}

// Closest distance between segments p0-p1 and q0-q1, by dense sampling of
// one against exact point-segment distance to the other (an independent
// check of the library's closed-form version).
double seg_seg_distance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
    double best = 1e300;
    const Eigen::Vector3d e = q1 - q0;
    for (int a = 0; a <= 32; ++a) {
        const Eigen::Vector3d p = p0 + (a / 32.0) * (p1 - p0);
        const double t = std::clamp((p - q0).dot(e) / e.squaredNorm(), 0.0, 1.0);
        best = std::min(best, (q0 + t * e - p).norm());
    }
    return best;
}

// Smallest distance between segments i and j >= i + 2, skipping pairs
// that both touch the wound (both sides leave that one point by design).
double min_self_distance(const ThreadPhysics& t) {
    const auto x = t.nodes();
    const int k = t.wound_engaged() ? static_cast<int>(t.wound_coordinate() / t.rest_segment_length()) : -100;
    double best = 1e300;
    for (std::size_t i = 0; i + 1 < x.size(); ++i)
        for (std::size_t j = i + 2; j + 1 < x.size(); ++j) {
            if (std::abs(static_cast<int>(i) - k) <= 2 && std::abs(static_cast<int>(j) - k) <= 2) continue;
            // Bounding test first: midpoints more than 2 segments apart cannot be close.
            if ((0.5 * (x[i] + x[i + 1]) - 0.5 * (x[j] + x[j + 1])).norm() > 2.0) continue;
            best = std::min(best, seg_seg_distance(x[i], x[i + 1], x[j], x[j + 1]));
        }
    return best;
}

// How far the deepest node is inside the pad (inflated by the thread
// radius) or below the table, in mm (<= 0: nothing penetrates).
double deepest_penetration(const ThreadPhysics& t) {
    const Phantom& ph = t.phantom();
    const double r = 0.5 * t.params().diameter_mm;
    double worst = -1e300;
    for (const auto& p : t.nodes()) {
        worst = std::max(worst, r - p.z());
        const Eigen::Vector2d l = ph.to_local(p.head<2>());
        const double in_x = 0.5 * ph.size_x + r - std::abs(l.x());
        const double in_y = 0.5 * ph.size_y + r - std::abs(l.y());
        const double in_z = ph.thickness + r - p.z();
        if (in_x > 0 && in_y > 0 && in_z > 0) worst = std::max(worst, std::min({in_x, in_y, in_z}));
    }
    return worst;
}

// Needle side straight up from the wound, tail straight along +x on the pad.
std::vector<Eigen::Vector3d> vertical_drape(const ThreadPhysics& t, double needle_mm, double tail_mm) {
    const Eigen::Vector3d w = t.wound_point();
    return {w + Eigen::Vector3d(0, 0, needle_mm), w, w + Eigen::Vector3d(tail_mm + 5.0, 0, 0)};
}

// 1 mm spacing (the coarsest allowed) keeps the Debug+ASan run short.
ThreadParams short_params(double length) {
    ThreadParams p;
    p.length_mm = length;
    p.spacing_mm = 1.0;
    return p;
}

} // namespace

TEST_CASE("bad configurations are rejected with an error value") {
    auto t = std::make_unique<ThreadPhysics>();
    const Phantom ph = test_phantom();
    ThreadParams p;
    p.length_mm = 50.0;
    CHECK(t->configure(p, ph).error().code == Errc::invalid_argument);
    p.length_mm = 450.0;
    CHECK(t->configure(p, ph).error().code == Errc::invalid_argument);
    p = ThreadParams{};
    p.diameter_mm = 0.2;
    CHECK(t->configure(p, ph).error().code == Errc::invalid_argument);
    p = ThreadParams{};
    p.length_mm = 400.0;
    p.spacing_mm = 0.5; // 801 nodes > 512
    CHECK(t->configure(p, ph).error().code == Errc::capacity_exceeded);
    p = ThreadParams{};
    p.wound_kinetic_force = 2.0 * p.wound_static_force;
    CHECK(t->configure(p, ph).error().code == Errc::invalid_argument);
    Phantom off = ph;
    off.wound_local = Eigen::Vector2d(500.0, 0.0);
    CHECK(t->configure(ThreadParams{}, off).error().code == Errc::invalid_argument);

    // Not ready before reset; bad polylines; bad steps.
    REQUIRE(t->configure(short_params(120.0), ph));
    CHECK(t->step(0.01, Eigen::Vector3d::Zero()).error().code == Errc::not_ready);
    const std::vector<Eigen::Vector3d> short_line = {Eigen::Vector3d(0, 0, 20), Eigen::Vector3d(50, 0, 20)};
    CHECK(t->reset(short_line).error().code == Errc::invalid_argument);
    const std::vector<Eigen::Vector3d> far_from_wound = {Eigen::Vector3d(0, 30, 20), Eigen::Vector3d(200, 30, 20)};
    CHECK(t->reset(far_from_wound).error().code == Errc::invalid_argument);
    const std::vector<Eigen::Vector3d> inside_pad = {Eigen::Vector3d(-60, 0, 5), Eigen::Vector3d(100, 0, 5)};
    CHECK(t->reset(inside_pad).error().code == Errc::invalid_argument);
    REQUIRE(t->reset(vertical_drape(*t, 20.0, 100.0)));
    CHECK(t->step(0.0, t->anchor()).error().code == Errc::invalid_argument);
    CHECK(t->step(2.0, t->anchor()).error().code == Errc::invalid_argument);
    CHECK(t->step(0.01, Eigen::Vector3d(NAN, 0, 0)).error().code == Errc::invalid_argument);
    CHECK(t->settle(0.0).error().code == Errc::invalid_argument);
}

TEST_CASE("reset resamples the polyline at the exact node spacing") {
    auto t = std::make_unique<ThreadPhysics>();
    ThreadParams p = short_params(120.0);
    p.spacing_mm = 0.8;
    REQUIRE(t->configure(p, test_phantom()));
    REQUIRE(t->reset(vertical_drape(*t, 20.0, 100.0)));
    CHECK(t->node_count() == 151);
    CHECK(t->rest_segment_length() == Approx(0.8));
    const auto x = t->nodes();
    for (std::size_t i = 0; i + 1 < x.size(); ++i) REQUIRE((x[i + 1] - x[i]).norm() == Approx(0.8).epsilon(1e-9));
    // The corner at the wound is cut by one chord, so the wound coordinate
    // (closest material point) is within a segment of 20 mm.
    CHECK(t->wound_coordinate() == Approx(20.0).margin(0.8));
    CHECK(t->tail_length() == Approx(120.0 - t->wound_coordinate()));
    CHECK(t->polyline_length() == Approx(120.0));
}

TEST_CASE("a hanging free thread keeps its length and carries its weight") {
    auto t = std::make_unique<ThreadPhysics>();
    ThreadParams p = short_params(100.0);
    p.wound_enabled = false;
    Phantom ph = test_phantom();
    ph.centre = Eigen::Vector2d(1000.0, 0.0); // out of the way
    REQUIRE(t->configure(p, ph));
    ThreadPolyline line;
    REQUIRE(sb::sim::make_straight_polyline(Eigen::Vector3d(0, 0, 150), Eigen::Vector3d(1, 0, 0), 100.0, line));
    REQUIRE(t->reset(line.span()));
    double worst = 0.0;
    for (int f = 0; f < 18; ++f) { // 0.6 s: it falls, swings and hangs
        REQUIRE(t->step(1.0 / 30.0, t->anchor()));
        worst = std::max(worst, std::abs(t->polyline_length() - 100.0));
    }
    CHECK(worst < 1.0); // < 1 %
    CHECK(!t->wound_engaged());
    CHECK(t->tail_length() == 0.0);
    // The top segment carries (roughly: it still swings) the whole weight.
    const double weight = p.density_g_mm3 * M_PI * 0.19 * 0.19 * 100.0 * sb::sim::kGravity_mm_s2;
    CHECK(t->max_tension() == Approx(weight).epsilon(0.5));
    CHECK(t->nodes().back().z() < 150.0 - 30.0); // it does hang down
}

TEST_CASE("the wound holds while the gripper is still") {
    auto t = std::make_unique<ThreadPhysics>();
    REQUIRE(t->configure(short_params(100.0), test_phantom()));
    REQUIRE(t->reset(vertical_drape(*t, 25.0, 75.0)));
    REQUIRE(t->settle(0.2));
    const double s0 = t->wound_coordinate();
    const double tail0 = t->tail_length();
    for (int f = 0; f < 18; ++f) REQUIRE(t->step(1.0 / 30.0, t->anchor())); // 0.6 s
    CHECK(t->wound_coordinate() == s0); // not a hair: sticking is exact
    CHECK(t->tail_length() == tail0);
    CHECK(std::abs(t->wound_needle_tension() - t->wound_tail_tension()) < t->params().wound_static_force);
    CHECK(std::abs(t->polyline_length() - 100.0) < 1.0);
}

TEST_CASE("pulling the needle side taut slides the thread through the wound") {
    auto t = std::make_unique<ThreadPhysics>();
    REQUIRE(t->configure(short_params(100.0), test_phantom()));
    REQUIRE(t->reset(vertical_drape(*t, 25.0, 75.0)));
    REQUIRE(t->settle(0.2));
    const double tail0 = t->tail_length();
    const double d0 = (t->anchor() - t->wound_point()).norm();
    const Eigen::Vector3d a0 = t->anchor();
    double worst_len = 0.0;
    for (int f = 1; f <= 18; ++f) { // 8 mm up in 0.6 s
        REQUIRE(t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0, 0, 8.0 * f / 18.0)));
        worst_len = std::max(worst_len, std::abs(t->polyline_length() - 100.0));
    }
    const double pulled = (t->anchor() - t->wound_point()).norm() - d0;
    CHECK(pulled == Approx(8.0));
    // Taut from the start: the tail shortens by what was pulled out.
    CHECK(tail0 - t->tail_length() == Approx(pulled).margin(1.0));
    CHECK(worst_len < 1.0); // < 1 %
    CHECK(t->tail_length() == Approx(100.0 - t->wound_coordinate()));
}

TEST_CASE("a slack needle side is pulled out of slack before the wound slides") {
    auto t = std::make_unique<ThreadPhysics>();
    REQUIRE(t->configure(short_params(100.0), test_phantom()));
    // 30 mm of thread in a bow between the wound and a gripper 20 mm above it.
    const Eigen::Vector3d w = t->wound_point();
    const std::vector<Eigen::Vector3d> bow = {w + Eigen::Vector3d(0, 0, 20), w + Eigen::Vector3d(-9, 0, 14), w + Eigen::Vector3d(-8, 0, 5), w,
                                              w + Eigen::Vector3d(80, 0, 0)};
    REQUIRE(t->reset(bow));
    REQUIRE(t->settle(0.2));
    const double s0 = t->wound_coordinate();
    const Eigen::Vector3d a0 = t->anchor();
    // 3 mm up: the bow straightens a little, nothing slides.
    for (int f = 1; f <= 9; ++f) REQUIRE(t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0, 0, 3.0 * f / 9.0)));
    CHECK(t->wound_coordinate() == Approx(s0).margin(0.05));
    // 17 mm more at 30 mm/s: taut after ~8 mm, then it slides.
    for (int f = 1; f <= 17; ++f) REQUIRE(t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0, 0, 3.0 + 1.0 * f)));
    CHECK(t->wound_coordinate() > s0 + 4.0);
    CHECK(std::abs(t->polyline_length() - 100.0) < 1.0);
}

TEST_CASE("a needle side lifted off the skin is drawn through the wound straight, at its own length") {
    // The trials' lift: the needle side lies on the skin for 30 mm before
    // the wound and rises to the gripper; lifting peels it off, and where
    // it leaves the skin it is bent until the end. Drawn through, a thread
    // at the holding force is straight (sag ~0.1 mm) and as long as its
    // material. (The pre-slip once left the bend in: Newton's line search
    // failed at every substep, and the fallback drew the needle side out
    // 7-12% longer than its material with a 15 mm kink in the air.)
    auto t = std::make_unique<ThreadPhysics>();
    REQUIRE(t->configure(short_params(120.0), test_phantom()));
    const Eigen::Vector3d w = t->wound_point();
    const std::vector<Eigen::Vector3d> lying = {w + Eigen::Vector3d(-30, 0, 25), w + Eigen::Vector3d(-30, 0, 0), w,
                                                w + Eigen::Vector3d(70, 0, 0)};
    REQUIRE(t->reset(lying));
    REQUIRE(t->settle(0.2));
    const double s0 = t->wound_coordinate();
    const double tail0 = t->tail_length();
    const Eigen::Vector3d a0 = t->anchor();
    double worst_len = 0.0, worst_bend = 0.0;
    int sliding_frames = 0;
    for (int f = 1; f <= 120; ++f) { // 40 mm up at 10 mm/s
        REQUIRE(t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0, 0, 40.0 * f / 120.0)));
        worst_len = std::max(worst_len, std::abs(t->polyline_length() - 120.0));
        if (t->wound_coordinate() < s0 + 1.0) continue;
        ++sliding_frames;
        // Every needle-side node's distance from the chord anchor-wound.
        const Eigen::Vector3d a = t->anchor();
        const Eigen::Vector3d u = (t->wound_point() - a).normalized();
        const auto x = t->nodes();
        const auto k = static_cast<std::size_t>(t->wound_coordinate() / t->rest_segment_length());
        for (std::size_t i = 0; i <= k; ++i) {
            const Eigen::Vector3d v = x[i] - a;
            worst_bend = std::max(worst_bend, (v - v.dot(u) * u).norm());
        }
    }
    REQUIRE(sliding_frames > 30); // it did slide, for over a second
    CHECK(worst_bend < 1.5);
    CHECK(worst_len < 1.2); // < 1 %
    // What was drawn through is what the straight needle side gained.
    const double drawn = (t->anchor() - t->wound_point()).norm() - s0;
    CHECK(tail0 - t->tail_length() == Approx(drawn).margin(1.0));
    // Held still afterwards: it settles by a tenth of a millimetre or so
    // within 0.2 s (the sag finding its balance), then nothing creeps.
    const double s1 = t->wound_coordinate();
    for (int f = 0; f < 6; ++f) REQUIRE(t->step(1.0 / 30.0, t->anchor()));
    CHECK(t->wound_coordinate() == Approx(s1).margin(0.2));
    const double s2 = t->wound_coordinate();
    for (int f = 0; f < 45; ++f) REQUIRE(t->step(1.0 / 30.0, t->anchor()));
    CHECK(t->wound_coordinate() == Approx(s2).margin(0.02));
    CHECK(std::abs(t->polyline_length() - 120.0) < 1.2);
}

TEST_CASE("the thread rests on the pad and drapes over its edge onto the table") {
    auto t = std::make_unique<ThreadPhysics>();
    ThreadParams p = short_params(100.0);
    p.wound_enabled = false;
    const Phantom ph = test_phantom();
    REQUIRE(t->configure(p, ph));
    // On the pad top, 40 mm inside the +x edge, running 60 mm out over it.
    const double z = ph.thickness + 0.19;
    ThreadPolyline line;
    REQUIRE(sb::sim::make_straight_polyline(Eigen::Vector3d(35, 0, z), Eigen::Vector3d(1, 0, 0), 100.0, line));
    REQUIRE(t->reset(line.span()));
    double worst = -1e300;
    for (int f = 0; f < 21; ++f) {
        REQUIRE(t->step(1.0 / 30.0, t->anchor()));
        worst = std::max(worst, deepest_penetration(*t));
    }
    CHECK(worst < 0.05);
    const auto x = t->nodes();
    CHECK(x.back().z() == Approx(0.19).margin(0.05));  // the far end lies on the table
    CHECK(x[10].z() == Approx(z).margin(0.05));         // the near part still on the pad
    CHECK(std::abs(t->polyline_length() - 100.0) < 1.0);
}

TEST_CASE("friction stops a thread thrown along the table") {
    auto t = std::make_unique<ThreadPhysics>();
    ThreadParams p = short_params(100.0);
    p.wound_enabled = false;
    Phantom ph = test_phantom();
    ph.centre = Eigen::Vector2d(1000.0, 0.0);
    REQUIRE(t->configure(p, ph));
    ThreadPolyline line;
    REQUIRE(sb::sim::make_straight_polyline(Eigen::Vector3d(0, 0, 0.19), Eigen::Vector3d(0, 1, 0), 100.0, line));
    sb::sim::ThreadResetOptions opt;
    opt.initial_velocity = Eigen::Vector3d(50.0, 0.0, 0.0); // sideways, 50 mm/s
    REQUIRE(t->reset(line.span(), opt));
    const double x0 = t->nodes()[50].x();
    REQUIRE(t->step(0.15, t->anchor()));
    const double x1 = t->nodes()[50].x();
    REQUIRE(t->step(0.1, t->anchor()));
    const double x2 = t->nodes()[50].x();
    // Coulomb: stops within v^2 / (2 mu_k g) = 0.21 mm (the held end holds a little more).
    const double stop = 50.0 * 50.0 / (2.0 * p.surface_friction_kinetic * sb::sim::kGravity_mm_s2);
    CHECK(x1 - x0 > 0.3 * stop);
    CHECK(x1 - x0 < 1.5 * stop);
    CHECK(std::abs(x2 - x1) < 1e-3); // and stays put
}

TEST_CASE("a thread dropped across itself rests on itself without passing through") {
    auto t = std::make_unique<ThreadPhysics>();
    ThreadParams p = short_params(100.0);
    p.wound_enabled = false;
    Phantom ph = test_phantom();
    ph.centre = Eigen::Vector2d(1000.0, 0.0);
    REQUIRE(t->configure(p, ph));
    // One turn of a rising helix (radius 12 mm) that ends 3 mm above where
    // it started, then a straight run: the second pass falls across the first.
    std::vector<Eigen::Vector3d> helix;
    for (int i = 0; i <= 96; ++i) {
        const double a = 2.0 * M_PI * i / 80.0;
        helix.emplace_back(12.0 * std::sin(a), 12.0 - 12.0 * std::cos(a), 0.19 + 3.0 * i / 96.0);
    }
    helix.emplace_back(helix.back() + Eigen::Vector3d(40.0, 0.0, 0.0));
    REQUIRE(t->reset(helix));
    double closest = 1e300;
    for (int f = 0; f < 21; ++f) { // 0.7 s
        REQUIRE(t->step(1.0 / 30.0, t->anchor()));
        if (f % 3 == 2) closest = std::min(closest, min_self_distance(*t));
    }
    const double d = p.diameter_mm;
    CHECK(closest >= 0.9 * d);
    // It did come down onto itself: the upper pass rests about one diameter up.
    double top = 0.0;
    for (const auto& q : t->nodes()) top = std::max(top, q.z());
    CHECK(top == Approx(0.19 + d).margin(0.1));
    CHECK(std::abs(t->polyline_length() - 100.0) < 1.0);
}

TEST_CASE("same inputs give the same trajectory bit for bit") {
    const auto run = [](std::uint64_t seed) {
        auto t = std::make_unique<ThreadPhysics>();
        const Phantom ph = test_phantom();
        const ThreadParams p = short_params(100.0);
        REQUIRE(t->configure(p, ph));
        Rng rng(seed);
        DrapeSpec spec;
        spec.anchor = Eigen::Vector3d(0.0, 10.0, 40.0);
        spec.loop_probability = 1.0;
        auto poly = std::make_unique<ThreadPolyline>();
        REQUIRE(sb::sim::make_draped_polyline(ph, p, spec, rng, *poly));
        REQUIRE(t->reset(poly->span()));
        const Eigen::Vector3d a0 = t->anchor();
        for (int f = 1; f <= 6; ++f) REQUIRE(t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0.0, 0.5 * f, 0.3 * f)));
        // And what the steps did, from their inputs: the anchor is where the
        // sixth step put it, 3 mm along y and 1.8 mm up, and the 100 mm
        // thread is still 100 mm long (within 1%).
        CHECK((t->anchor() - (a0 + Eigen::Vector3d(0.0, 3.0, 1.8))).norm() < 1e-9);
        CHECK(t->polyline_length() == Approx(100.0).epsilon(0.01));
        return t->state_hash();
    };
    const auto a = run(11), b = run(11), c = run(12);
    CHECK(a == b);
    CHECK(a != c);
}

TEST_CASE("the draped layout is accepted by reset and settles on the pad") {
    auto t = std::make_unique<ThreadPhysics>();
    const Phantom ph = test_phantom();
    const ThreadParams p = short_params(120.0);
    REQUIRE(t->configure(p, ph));
    Rng rng(3);
    DrapeSpec spec;
    spec.anchor = Eigen::Vector3d(5.0, 15.0, 45.0);
    auto poly = std::make_unique<ThreadPolyline>();
    REQUIRE(sb::sim::make_draped_polyline(ph, p, spec, rng, *poly));
    REQUIRE(t->reset(poly->span()));
    CHECK((t->material_point(t->wound_coordinate()) - t->wound_point()).norm() < 0.5);
    REQUIRE(t->settle(0.3));
    // Where a strand lies under a crossing, the one above presses it into
    // the pad by a residual of the position-based solve: 0.07 mm (a fifth of
    // the diameter) at the 1.5 ms default substep, invisible at 1-3 px.
    CHECK(deepest_penetration(*t) < 0.1);
    CHECK(std::abs(t->polyline_length() - 120.0) < 1.2);
    CHECK(t->tail_length() > 70.0);
    // Bad anchor: below the pad top.
    spec.anchor.z() = 5.0;
    CHECK(sb::sim::make_draped_polyline(ph, p, spec, rng, *poly).error().code == Errc::invalid_argument);
}

TEST_CASE("stepping and settling allocate nothing") {
    REQUIRE(sb::diag::alloc_hook_active());
    auto t = std::make_unique<ThreadPhysics>();
    REQUIRE(t->configure(short_params(100.0), test_phantom()));
    const std::vector<Eigen::Vector3d> line = vertical_drape(*t, 20.0, 80.0);
    REQUIRE(t->reset(line));
    const Eigen::Vector3d a0 = t->anchor();
    sb::diag::AllocCounterScope scope;
    bool ok = true;
    for (int f = 1; f <= 4; ++f) ok = ok && t->step(1.0 / 30.0, a0 + Eigen::Vector3d(0, 0, 0.5 * f)).has_value();
    ok = ok && t->settle(0.05).has_value();
    ok = ok && t->reset(line).has_value();
    const auto count = scope.thread_allocations();
    CHECK(ok);
    CHECK(count == 0);
}

TEST_CASE("a 40 cm thread pulled through the wound at 20 mm/s for 1 s keeps its length within 1 %") {
    // The benchmark's scene: 501 nodes at 0.8 mm, draped from a raised
    // gripper into the wound with a looped tail on the pad, pulled away
    // from the wound (taut after ~1 mm, then sliding through).
    auto t = std::make_unique<ThreadPhysics>();
    Phantom ph;
    ph.wound_local = Eigen::Vector2d(10.0, 0.0);
    ThreadParams p;
    p.length_mm = 400.0;
    REQUIRE(t->configure(p, ph));
    Rng rng(7);
    DrapeSpec spec;
    spec.anchor = Eigen::Vector3d(10.0, 5.0, 50.0);
    spec.loop_probability = 1.0;
    auto poly = std::make_unique<ThreadPolyline>();
    REQUIRE(sb::sim::make_draped_polyline(ph, p, spec, rng, *poly));
    REQUIRE(t->reset(poly->span()));
    REQUIRE(t->settle(2.0)); // as the benchmark
    const Eigen::Vector3d a0 = t->anchor();
    const Eigen::Vector3d away = (a0 - t->wound_point()).normalized();
    const double tail0 = t->tail_length();
    double worst = 0.0;
    for (int f = 1; f <= 30; ++f) {
        REQUIRE(t->step(1.0 / 30.0, a0 + (20.0 * f / 30.0) * away));
        worst = std::max(worst, std::abs(t->polyline_length() - 400.0));
    }
    CHECK(worst < 4.0); // < 1 %
    // Taut almost at once: the tail shortens by about what was pulled.
    CHECK(tail0 - t->tail_length() == Approx(20.0).margin(2.0));
    CHECK(t->wound_engaged());
    // Held still afterwards: nothing creeps through the wound.
    const double s1 = t->wound_coordinate();
    for (int f = 0; f < 15; ++f) REQUIRE(t->step(1.0 / 30.0, t->anchor()));
    CHECK(t->wound_coordinate() == Approx(s1).margin(0.05));
    CHECK(std::abs(t->polyline_length() - 400.0) < 4.0);
}
