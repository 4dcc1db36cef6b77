// Module 5's state machine and its geometry, on synthetic thread models:
// no simulator (this binary links sb::tailshorten, which links nothing of
// hal/sim; the aarch64 build, which has no simulator, builds and runs it).
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/nurbs/fit.hpp"
#include "suturebox/tailshorten/tail_shortening_task.hpp"

using namespace sb;
using namespace sb::tail;

namespace {

using Fitter = nurbs::CurveFitter<3, recon::kThreadControlPoints, 400>;

/// A thread in the world frame (identity camera): a needle side from
/// `needle` straight down to the wound at the origin (taut), or sagging
/// (slack), then a tail of `tail_mm` along +x on the surface z = 0.
std::vector<Eigen::Vector3d> thread_points(const Eigen::Vector3d& needle, double tail_mm, bool taut) {
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d wound = Eigen::Vector3d::Zero();
    const int n_needle = 120;
    for (int i = 0; i < n_needle; ++i) {
        const double f = static_cast<double>(i) / n_needle;
        Eigen::Vector3d p = needle + f * (wound - needle);
        if (!taut) p += Eigen::Vector3d(0.0, -25.0 * std::sin(M_PI * f), -10.0 * std::sin(M_PI * f)); // a sag
        pts.push_back(p);
    }
    const int n_tail = 200;
    for (int i = 0; i <= n_tail; ++i) pts.push_back(Eigen::Vector3d(-tail_mm * i / n_tail, 0.0, 0.0));
    return pts;
}

recon::ThreadCurve3d fit_curve(const std::vector<Eigen::Vector3d>& pts) {
    static Fitter fitter; // a few hundred kB of workspace
    recon::ThreadCurve3d c;
    nurbs::FitOptions o;
    o.num_control_points = recon::kThreadControlPoints;
    o.knot_turn_weight = 2.0;
    REQUIRE(fitter.fit(pts, o, c));
    return c;
}

} // namespace

TEST_CASE("tail geometry: a taut needle side gives the wound at the sharp angle and the tail behind it") {
    const recon::ThreadCurve3d c = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, true));
    ModelSamples m;
    sample_model(c, Eigen::Isometry3d::Identity(), m);
    REQUIRE(m.finite);
    CHECK(m.point[0].z() == Approx(80.0).margin(1.0)); // the needle end first: the highest
    const WoundFix fix = localize_wound(m, LocalizeParams{});
    INFO(fix.why);
    REQUIRE(fix.found);
    // At the corner, not past it on the tail where the spline's rounding
    // puts the sharpest turn (that sample lay 1.5 mm along the tail).
    CHECK(fix.wound.norm() < 0.5);
    CHECK(fix.tail_mm == Approx(60.0).margin(0.5));
    CHECK(fix.angle_rad > 1.2); // ~84 deg between the needle side and the tail
    const TailFromWound t = tail_from_wound(m, Eigen::Vector3d::Zero());
    CHECK(t.distance_mm < 1.0);
    CHECK(t.tail_mm == Approx(60.0).margin(1.5));
}

TEST_CASE("tail geometry: a tail curled back to the wound is measured from where the needle side ends") {
    // The needle side straight down to the wound at the origin, then a
    // tail of ~75 mm out along -x and back on a circle, its end 2 mm from
    // the wound (seen in the trials: a curled tail's end nearer the wound
    // than the model's pass through it, the tail measured as 7 mm).
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d needle(10.0, 20.0, 80.0);
    for (int i = 0; i < 120; ++i) pts.push_back(needle * (1.0 - static_cast<double>(i) / 120.0));
    const double r = 12.0;
    for (int i = 0; i <= 200; ++i) { // a circle through the wound, centre (-r, -r/2), ending 2 mm short of where it began
        const double a0 = std::atan2(r / 2.0, r), sweep = 2.0 * M_PI - 2.0 / std::hypot(r, r / 2.0);
        const double a = a0 + sweep * i / 200.0;
        pts.push_back(Eigen::Vector3d(-r + std::hypot(r, r / 2.0) * std::cos(a), -r / 2.0 + std::hypot(r, r / 2.0) * std::sin(a), 0.0));
    }
    ModelSamples m;
    sample_model(fit_curve(pts), Eigen::Isometry3d::Identity(), m);
    REQUIRE(m.finite);
    // A located wound a little off the true one, towards the tail's end
    // (the trials' estimate was 2.7 mm off): the end is the nearer point.
    const Eigen::Vector3d end = m.point[kModelSamples - 1];
    REQUIRE(end.norm() < 4.0);
    const Eigen::Vector3d located = 0.65 * end;
    const TailFromWound first = tail_from_wound(m, located, 6.0);
    CHECK(first.tail_mm == Approx(2.0 * M_PI * std::hypot(12.0, 6.0) - 2.0).margin(4.0));
    CHECK(first.distance_mm < 3.0);
    // The nearest point overall is the tail's end: no measure.
    CHECK(tail_from_wound(m, located).tail_mm < 5.0);
}

TEST_CASE("tail geometry: a model that rounds the corner wide of the wound and ends near it misses the wound") {
    // Seed 18013: the model's needle side came no nearer the located wound
    // than 8.5 mm (it cut the corner above the skin), its curled tail ended
    // 4.4 mm from it, and the tail was measured from there as 0 mm on every
    // model; the machine never looked for the wound again.
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d needle(0.0, 40.0, 80.0), corner(0.0, 6.0, 6.0);
    for (int i = 0; i < 120; ++i) pts.push_back(needle + (static_cast<double>(i) / 120.0) * (corner - needle));
    const std::vector<Eigen::Vector3d> tail = {corner, {0.0, 12.0, 0.0}, {0.0, 30.0, 0.0}, {15.0, 30.0, 0.0}, {15.0, 5.0, 0.0}, {4.0, -1.0, 0.0}};
    for (std::size_t k = 0; k + 1 < tail.size(); ++k)
        for (int i = 0; i < 40; ++i) pts.push_back(tail[k] + (static_cast<double>(i) / 40.0) * (tail[k + 1] - tail[k]));
    pts.push_back(tail.back());
    ModelSamples m;
    sample_model(fit_curve(pts), Eigen::Isometry3d::Identity(), m);
    REQUIRE(m.finite);
    REQUIRE(m.point[kModelSamples - 1].norm() < 6.0); // the end is near the wound
    const TailFromWound t = tail_from_wound(m, Eigen::Vector3d::Zero(), 6.0);
    CHECK(t.distance_mm > 6.0);                 // the first approach misses it: no measure
    CHECK(t.needle_side_mm < 0.7 * m.length);   // and it is the corner's, not the end's
}

TEST_CASE("tail geometry: a sagging needle side is not taut, and a reversed curve gives the same needle end") {
    std::vector<Eigen::Vector3d> pts = thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, false);
    ModelSamples m;
    sample_model(fit_curve(pts), Eigen::Isometry3d::Identity(), m);
    const WoundFix slack = localize_wound(m, LocalizeParams{});
    CHECK_FALSE(slack.found);
    std::vector<Eigen::Vector3d> rev(pts.rbegin(), pts.rend());
    pts = thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, true);
    rev.assign(pts.rbegin(), pts.rend());
    ModelSamples r;
    sample_model(fit_curve(rev), Eigen::Isometry3d::Identity(), r);
    CHECK(r.point[0].z() == Approx(80.0).margin(1.0));
    CHECK(localize_wound(r, LocalizeParams{}).found);
}

TEST_CASE("tail geometry: a bend in the air above where the thread reaches the skin is not the wound") {
    // Straight down from the needle to a bend 10 mm above the surface, then
    // down at a slant to the wound at the origin, then the tail on the surface.
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d needle(25.0, 0.0, 80.0), bend(25.0, 0.0, 10.0), wound(0.0, 0.0, 0.0);
    for (int i = 0; i < 120; ++i) pts.push_back(needle + (i / 120.0) * (bend - needle));
    for (int i = 0; i < 40; ++i) pts.push_back(bend + (i / 40.0) * (wound - bend));
    for (int i = 0; i <= 200; ++i) pts.push_back(Eigen::Vector3d(-60.0 * i / 200.0, 0.0, 0.0));
    ModelSamples m;
    sample_model(fit_curve(pts), Eigen::Isometry3d::Identity(), m);
    LocalizeParams p;
    const WoundFix fix = localize_wound(m, p);
    CHECK_FALSE(fix.found);
    CHECK(std::string(fix.why).find("above the thread lying past it") != std::string::npos);
    p.max_wound_height_mm = 100.0; // without the check the bend passes for the wound
    const WoundFix fooled = localize_wound(m, p);
    CHECK(fooled.found);
    CHECK((fooled.wound - bend).norm() < 4.0);
}

namespace {

/// Inputs of a ready arm at `z` above the wound and a fresh model.
StepInputs ready_inputs(std::int64_t now_ns, const recon::ThreadCurve3d* model, std::uint64_t count, double arm_z) {
    StepInputs in;
    in.now = hal::Timestamp{now_ns};
    in.model = model;
    in.model_capture = hal::Timestamp{now_ns - 50'000'000};
    in.model_count = count;
    in.arm.valid = true;
    in.arm.state = hal::OperatingState::enabled;
    in.arm.homed = true;
    in.arm.pose.position = Eigen::Vector3d(10.0, 30.0, arm_z);
    in.arm.measured_at = hal::Timestamp{now_ns - 1'000'000};
    return in;
}

} // namespace

TEST_CASE("tail-shortening machine: nothing moves before the operator's start, nor without a ready arm") {
    const recon::ThreadCurve3d c = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, true));
    TailShorteningMachine m(TailShorteningConfig{});
    std::uint64_t count = 0;
    for (int i = 0; i < 20; ++i) {
        const ArmTarget& t = m.step(ready_inputs(i * 100'000'000LL, &c, ++count, 90.0));
        CHECK(t.mode == TargetMode::none);
        CHECK(m.state() == State::idle);
    }
    StepInputs in = ready_inputs(2'000'000'000, &c, ++count, 90.0);
    in.command = OperatorCommand::start;
    in.arm.state = hal::OperatingState::disabled; // not powered yet
    CHECK(m.step(in).mode == TargetMode::none);
    CHECK(m.state() == State::wait_arm);
    // The arm never becomes ready: aborted after the timeout, still nothing sent.
    for (int i = 1; i <= 110; ++i) {
        StepInputs w = ready_inputs(2'000'000'000 + i * 100'000'000LL, &c, ++count, 90.0);
        w.arm.state = hal::OperatingState::disabled;
        CHECK(m.step(w).mode == TargetMode::none);
    }
    CHECK(m.state() == State::aborted);
    CHECK(std::string(m.abort_reason()) == "the arm did not become ready in time");
    REQUIRE(m.transition_count() == 2);
    CHECK(m.transition(0).to == State::wait_arm);
    CHECK(m.transition(1).to == State::aborted);
    CHECK(m.transition(1).at.ns == 2'000'000'000 + 101 * 100'000'000LL); // the first step past 10 s
}

TEST_CASE("tail-shortening machine: lifts on a steady model, stands and holds when the model goes stale, aborts on a safe stop") {
    const recon::ThreadCurve3d c = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, false));
    TailShorteningMachine m(TailShorteningConfig{});
    std::uint64_t count = 0;
    std::int64_t t = 0;
    StepInputs in = ready_inputs(t, &c, ++count, 90.0);
    in.command = OperatorCommand::start;
    m.step(in);
    for (int i = 0; i < 5; ++i) m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0));
    REQUIRE(m.state() == State::lift);
    ArmTarget lift = m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0));
    CHECK(lift.mode == TargetMode::move);
    CHECK(lift.position.z() > 90.0);
    CHECK(lift.speed_mm_s == Approx(10.0));
    // The model stops coming: stale after 0.6 s -> hold, the arm stands.
    StepInputs stale = ready_inputs(t += 700'000'000, &c, count, 90.0);
    stale.model_capture = hal::Timestamp{t - 700'000'000};
    CHECK(m.step(stale).mode == TargetMode::stand);
    CHECK(m.state() == State::hold);
    // Back for longer than hold_recover_s: lift again (before a wound, hold goes back where it was).
    for (int i = 0; i < 8; ++i) m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0));
    CHECK(m.state() == State::localize); // hold returns through localize, which lifts on when no wound is seen
    // A latched safe stop: aborted, and the fast group streams the supervisor's hold instead.
    StepInputs stop = ready_inputs(t += 100'000'000, &c, ++count, 90.0);
    stop.safety_stopped = true;
    CHECK(m.step(stop).mode == TargetMode::none);
    CHECK(m.state() == State::aborted);
    CHECK(std::string(m.abort_reason()) == "the safety supervisor latched a safe stop");
}

namespace {

/// A needle side from `needle` straight down to the surface at (`pad_x`,
/// 0, 0), along the surface to the wound at the origin, then a tail of
/// `tail_mm` on along -x: with pad_x > 0 the angle point is where the
/// hanging thread meets the pad, not the wound.
std::vector<Eigen::Vector3d> touchdown_points(const Eigen::Vector3d& needle, double pad_x, double tail_mm) {
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d touch(pad_x, 0.0, 0.0);
    for (int i = 0; i < 120; ++i) pts.push_back(needle + (static_cast<double>(i) / 120.0) * (touch - needle));
    const int n = 240;
    for (int i = 0; i <= n; ++i) pts.push_back(Eigen::Vector3d(pad_x - (pad_x + tail_mm) * i / n, 0.0, 0.0));
    return pts;
}

/// Lifts at the machine's speed for `steps` models, the thread given by
/// `shape(rise)`; returns the state after each step. With `waiting` > 0 the
/// arm comes up only after that many models of `waiting_shape()` (wait_arm).
template <class Shape, class WaitingShape>
std::vector<State> lift_with(TailShorteningMachine& m, int steps, Shape shape, int waiting, WaitingShape waiting_shape) {
    std::vector<State> states;
    std::uint64_t count = 0;
    std::int64_t t = 0;
    if (waiting > 0) {
        const recon::ThreadCurve3d w = fit_curve(waiting_shape());
        for (int i = 0; i < waiting; ++i) {
            StepInputs not_yet = ready_inputs(t, &w, ++count, 90.0);
            not_yet.arm.homed = false;
            if (i == 0) not_yet.command = OperatorCommand::start;
            m.step(not_yet);
            REQUIRE(m.state() == State::wait_arm);
            t += 100'000'000;
        }
    }
    recon::ThreadCurve3d c = fit_curve(shape(0.0));
    StepInputs in = ready_inputs(t, &c, ++count, 90.0);
    if (waiting == 0) in.command = OperatorCommand::start;
    m.step(in);
    for (int i = 0; i < 5 && m.state() != State::lift; ++i) m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0));
    REQUIRE(m.state() == State::lift);
    double rise = 0.0;
    for (int i = 0; i < steps && m.state() == State::lift; ++i) {
        rise += 1.0; // 10 mm/s at 10 Hz
        c = fit_curve(shape(rise));
        m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0 + rise));
        states.push_back(m.state());
    }
    return states;
}

template <class Shape>
std::vector<State> lift_with(TailShorteningMachine& m, int steps, Shape shape) {
    return lift_with(m, steps, shape, 0, [] { return std::vector<Eigen::Vector3d>{}; });
}

} // namespace

TEST_CASE("tail-shortening machine: the lift's taut test tells the wound from where hanging thread meets the pad") {
    // The hanging thread's angle point slides towards the wound at half a
    // millimetre per millimetre of lift: it is not the wound, the lift goes on.
    {
        TailShorteningMachine m(TailShorteningConfig{});
        const auto states = lift_with(m, 30, [](double rise) {
            return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 20.0 - 0.5 * rise, 60.0);
        });
        CHECK(states.back() == State::lift);
        // A test that let the angle move as fast as the lift would stop there.
        TailShorteningConfig loose;
        loose.max_taut_wound_motion_per_mm = 1.0;
        TailShorteningMachine fooled(loose);
        CHECK(lift_with(fooled, 30, [](double rise) {
                  return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 20.0 - 0.5 * rise, 60.0);
              }).back() == State::localize);
    }
    // The angle point stands still while the needle rises: taut, localize.
    {
        TailShorteningMachine m(TailShorteningConfig{});
        const auto states = lift_with(m, 30, [](double rise) {
            return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 0.0, 60.0);
        });
        REQUIRE(states.back() == State::localize);
        CHECK(states.size() >= 10); // the window needs the needle to rise first
        CHECK(std::string(m.transition(m.transition_count() - 1).reason).find("stays put") != std::string::npos);
    }
}

TEST_CASE("tail-shortening machine: a lift that never sees the needle side taut stops before the tail left on the skin reaches the target") {
    // The needle side sags (no straight stretch, no fix), yet every
    // millimetre of lift draws a millimetre of tail through the wound. (The
    // dragged tail's end allows 14 mm more lift and then aborts; that bound
    // is lifted here so that the surface's guard alone decides.)
    TailShorteningConfig cfg;
    cfg.max_lift_after_taut_mm = 200.0;
    TailShorteningMachine m(cfg);
    double tail_at_stop = 0.0;
    const auto states = lift_with(m, 60, [&](double rise) {
        tail_at_stop = 60.0 - rise;
        return thread_points(Eigen::Vector3d(10.0, 20.0, 80.0 + rise), 60.0 - rise, false);
    });
    REQUIRE(states.back() == State::localize);
    CHECK(std::string(m.transition(m.transition_count() - 1).reason).find("left on the surface") != std::string::npos);
    CHECK(tail_at_stop >= 30.0);       // the target not passed
    CHECK(tail_at_stop <= 30.0 + 12.0); // and not stopped long before it
}

TEST_CASE("tail-shortening machine: a tail over the pad's edge is left on a surface too: the lift goes on") {
    // 40 mm of tail on the pad past the wound, over the edge 12 mm down,
    // 30 mm on the table. All of it lies on a surface; counting only the
    // lowest one (the table's 30 mm) once stopped the lift at its start.
    TailShorteningMachine m(TailShorteningConfig{});
    const auto over_edge = [](double rise) {
        std::vector<Eigen::Vector3d> pts = touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 20.0 - 0.5 * rise, 40.0);
        for (int i = 1; i <= 8; ++i) pts.push_back(Eigen::Vector3d(-40.0, 0.0, -12.0 * i / 8.0));
        for (int i = 1; i <= 25; ++i) pts.push_back(Eigen::Vector3d(-40.0 - 30.0 * i / 25.0, 0.0, -12.0));
        return pts;
    };
    const auto states = lift_with(m, 12, over_edge);
    CHECK(states.back() == State::lift);
    for (int i = 0; i < m.transition_count(); ++i)
        CHECK(std::string(m.transition(i).reason).find("left on the surface") == std::string::npos);
}

TEST_CASE("tail-shortening machine: the step allocates nothing") {
    const recon::ThreadCurve3d c = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, true));
    TailShorteningMachine m(TailShorteningConfig{});
    std::uint64_t count = 0;
    std::int64_t t = 0;
    StepInputs in = ready_inputs(t, &c, ++count, 90.0);
    in.command = OperatorCommand::start;
    sb::diag::AllocCounterScope scope;
    m.step(in);
    for (int i = 0; i < 200; ++i) m.step(ready_inputs(t += 100'000'000, &c, ++count, 90.0 + 0.1 * i));
    CHECK(scope.thread_allocations() == 0);
    CHECK(m.transitions_total() >= 3);
}

TEST_CASE("LatestValue carries an arm target whole, and counts what was published") {
    rt::LatestValue<ArmTargetWords> v;
    ArmTargetWords w;
    CHECK_FALSE(v.read(w));
    ArmTarget t;
    t.mode = TargetMode::move;
    t.position = Eigen::Vector3d(1.0, 2.0, 3.0);
    t.speed_mm_s = 12.5;
    v.publish(to_words(t));
    REQUIRE(v.read(w));
    const ArmTarget back = from_words(w);
    CHECK(back.mode == TargetMode::move);
    CHECK(back.position == t.position);
    CHECK(back.speed_mm_s == 12.5);
    CHECK(v.published() == 1);
}

#include "suturebox/hal/dry_run_link.hpp"
#include "suturebox/hal/fakes.hpp"

namespace {

/// The fast group (link, command with the follower, supervise) on the fake link, ticked by hand.
struct FastGroup {
    hal::LockstepClock clock{hal::Timestamp{0}};
    hal::FakeRobotLink link;
    rt::SafetyLimits limits;
    std::unique_ptr<rt::SafetySupervisor> supervisor;
    rt::FastGroupContext context;
    TaskSlots slots;
    std::unique_ptr<ArmFollower> follower;
    FastGroup() {
        limits.checkpoints = rt::kFastCheckpoints;
        limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-100, -100, 0), Eigen::Vector3d(100, 100, 200));
        supervisor = std::make_unique<rt::SafetySupervisor>(limits);
        context = {&clock, &link, supervisor.get(), nullptr, nullptr};
        follower = std::make_unique<ArmFollower>(context, slots, 1e-3, 0.5, 40.0);
        context.commands = follower.get();
        REQUIRE(link.enable());
        link.measured.position = Eigen::Vector3d(10.0, 20.0, 50.0);
    }
    void tick() {
        rt::CycleContext c{clock.now(), clock.now(), 0, 0};
        REQUIRE(rt::LinkTask(context).run(c));
        (void)rt::CommandTask(context).run(c);
        REQUIRE(rt::SuperviseTask(context).run(c));
        clock.advance(1'000'000);
    }
    void target(TargetMode mode, const Eigen::Vector3d& p, double speed) {
        ArmTarget t;
        t.mode = mode;
        t.position = p;
        t.speed_mm_s = speed;
        slots.target.publish(to_words(t));
    }
};

} // namespace

TEST_CASE("arm follower: sends nothing without a target, starts from the measured pose, follows at the target's speed within its limits") {
    FastGroup g;
    for (int i = 0; i < 50; ++i) g.tick();
    CHECK(g.context.sent == 0); // no target yet: nothing reaches the link
    ArmViewWords w;
    REQUIRE(g.slots.arm.read(w));
    const ArmView v = from_words(w);
    CHECK(v.valid);
    CHECK(v.state == hal::OperatingState::enabled);
    CHECK(v.pose.position == Eigen::Vector3d(10.0, 20.0, 50.0));
    // Stand: the measured pose, every tick.
    g.target(TargetMode::stand, Eigen::Vector3d::Zero(), 0.0);
    for (int i = 0; i < 10; ++i) g.tick();
    CHECK(g.context.sent == 10);
    CHECK(g.link.last_goal.position == Eigen::Vector3d(10.0, 20.0, 50.0));
    // Move 20 mm up at 12 mm/s: 12 um a tick, 1000 ticks -> 12 mm.
    g.target(TargetMode::move, Eigen::Vector3d(10.0, 20.0, 70.0), 12.0);
    for (int i = 0; i < 1000; ++i) g.tick();
    CHECK(g.link.last_goal.position.z() == Approx(62.0).margin(1e-9));
    // A fast target is limited to the follower's 40 mm/s (below the
    // supervisor's 50 mm/s), and never passed.
    g.target(TargetMode::move, Eigen::Vector3d(10.0, 20.0, 70.0), 1000.0);
    g.tick();
    CHECK(g.link.last_goal.position.z() == Approx(62.04).margin(1e-9));
    for (int i = 0; i < 300; ++i) g.tick();
    CHECK(g.link.last_goal.position.z() == Approx(70.0).margin(1e-9));
    CHECK(g.context.refused == 0);
    CHECK_FALSE(g.supervisor->stopped());
    // none again: nothing more is sent.
    const auto sent = g.context.sent;
    g.target(TargetMode::none, Eigen::Vector3d::Zero(), 0.0);
    for (int i = 0; i < 10; ++i) g.tick();
    CHECK(g.context.sent == sent);
}

namespace {

/// ready_inputs with the arm's tip at `tip`.
StepInputs inputs_at(std::int64_t now_ns, const recon::ThreadCurve3d* model, std::uint64_t count, const Eigen::Vector3d& tip) {
    StepInputs in = ready_inputs(now_ns, model, count, tip.z());
    in.arm.pose.position = tip;
    return in;
}

/// Steps with the arm following the machine's targets at their speed (a
/// perfect arm), the model fixed, until the state is no longer `in_state`
/// or `max_steps` passed; returns the tip.
Eigen::Vector3d follow(TailShorteningMachine& m, State in_state, const recon::ThreadCurve3d& model, std::int64_t& t,
                       std::uint64_t& count, Eigen::Vector3d tip, int max_steps) {
    for (int i = 0; i < max_steps && m.state() == in_state; ++i) {
        const ArmTarget a = m.step(inputs_at(t += 100'000'000, &model, ++count, tip));
        if (a.mode == TargetMode::move) {
            const Eigen::Vector3d d = a.position - tip;
            const double step = std::min(d.norm(), a.speed_mm_s * 0.1);
            if (d.norm() > 1e-12) tip += d * (step / d.norm());
        }
    }
    return tip;
}

/// The touchdown thread with its wound at the origin, lifted until taut
/// (lift_with), the wound located on the lifted model and the pull begun.
struct Pulling {
    double rise = 0.0;               ///< the lift's
    recon::ThreadCurve3d on;         ///< the lifted model
    std::int64_t t = 0;              ///< the clock of the last step
    std::uint64_t count = 1'000'000; ///< models delivered so far
    Eigen::Vector3d tip;             ///< the arm's
};

Pulling start_pulling(TailShorteningMachine& m) {
    const auto shape = [](double rise) { return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 0.0, 60.0); };
    const auto states = lift_with(m, 30, shape);
    REQUIRE(states.back() == State::localize);
    Pulling p;
    p.rise = static_cast<double>(states.size());
    p.on = fit_curve(shape(p.rise));
    // On from the lift's clock (a step each 100 ms after at most 6 to start and acquire).
    p.t = (6 + static_cast<std::int64_t>(states.size())) * 100'000'000;
    p.tip = Eigen::Vector3d(10.0, 30.0, 90.0 + p.rise);
    for (int i = 0; i < 20 && m.state() == State::localize; ++i) m.step(inputs_at(p.t += 100'000'000, &p.on, ++p.count, p.tip));
    REQUIRE(m.state() == State::pull);
    return p;
}

} // namespace

TEST_CASE("tail-shortening machine: in the pull one model off the wound is skipped with the arm standing, several in a row re-localize") {
    // A fresh tracing that runs another route through a tangle misses the
    // wound for a frame: the pull must not stop and start over for it, nor
    // pull on it.
    TailShorteningMachine m(TailShorteningConfig{});
    Pulling p = start_pulling(m);
    const recon::ThreadCurve3d& on = p.on;
    std::int64_t& t = p.t;
    std::uint64_t& count = p.count;
    const double arm_z = p.tip.z();
    std::vector<Eigen::Vector3d> shifted = touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + p.rise), 0.0, 60.0);
    for (Eigen::Vector3d& q : shifted) q.y() += 20.0;
    const recon::ThreadCurve3d off = fit_curve(shifted);
    CHECK(m.step(ready_inputs(t += 100'000'000, &on, ++count, arm_z)).mode == TargetMode::move);
    // One off the wound: skipped, the arm stands; the next good one pulls on.
    CHECK(m.step(ready_inputs(t += 100'000'000, &off, ++count, arm_z)).mode == TargetMode::stand);
    CHECK(m.state() == State::pull);
    CHECK(m.step(ready_inputs(t += 100'000'000, &on, ++count, arm_z)).mode == TargetMode::move);
    // max_outliers_in_row of them in a row are still skipped; one more and the machine re-localizes.
    const int skipped = TailShorteningConfig{}.max_outliers_in_row;
    for (int i = 0; i < skipped; ++i) {
        CHECK(m.step(ready_inputs(t += 100'000'000, &off, ++count, arm_z)).mode == TargetMode::stand);
        REQUIRE(m.state() == State::pull);
    }
    m.step(ready_inputs(t += 100'000'000, &off, ++count, arm_z));
    CHECK(m.state() == State::localize);
    CHECK(std::string(m.transition(m.transition_count() - 1).reason) == "the model no longer passes the wound: re-localize");
}


TEST_CASE("tail-shortening machine: a model measuring less tail than the arm's motion can have drawn is never taken") {
    // A fresh tracing that cuts across a loop at the wound measures the
    // tail short, the same on every model (a wrong "done" in the trials):
    // the arm has not moved, so the tail cannot have shortened.
    TailShorteningMachine m(TailShorteningConfig{});
    Pulling p = start_pulling(m);
    std::int64_t& t = p.t;
    std::uint64_t& count = p.count;
    const Eigen::Vector3d tip = p.tip;
    const recon::ThreadCurve3d cut = fit_curve(touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + p.rise), 0.0, 45.0));
    CHECK(m.estimate().kinematic_mm == Approx(m.estimate().tail_mm).margin(3.0));
    const double before = m.estimate().tail_mm;
    const int skipped = TailShorteningConfig{}.max_outliers_in_row;
    for (int i = 0; i < skipped; ++i) {
        CHECK(m.step(inputs_at(t += 100'000'000, &cut, ++count, tip)).mode == TargetMode::stand);
        REQUIRE(m.state() == State::pull);
        CHECK(m.estimate().tail_mm == Approx(before)); // not taken
    }
    m.step(inputs_at(t += 100'000'000, &cut, ++count, tip));
    CHECK(m.state() == State::localize);
    CHECK(std::string(m.transition(m.transition_count() - 1).reason) ==
          "the model measures less tail than the arm's motion can have drawn: re-localize");
    CHECK(m.motion_bounded() == skipped + 1);
}

namespace {

/// From a pull begun on a 60 mm tail (start_pulling), the arm following the
/// machine's targets: every model is the touchdown thread whose needle end
/// follows the arm, its tail measured `long_by_mm` longer than the true one
/// (the true one: 60 mm less what the needle side grew), or, with `ramp`
/// > 0, longer by `ramp` x what the needle side grew, up to `long_by_mm`.
/// Returns the smallest true tail reached; `m` is left where it ended.
double pull_on_long_models(TailShorteningMachine& m, double long_by_mm, double ramp = 0.0) {
    Pulling p = start_pulling(m);
    const Eigen::Vector3d needle0(25.0, 20.0, 60.0 + p.rise);
    const Eigen::Vector3d offset = needle0 - p.tip;
    double lowest = 60.0;
    Eigen::Vector3d tip = p.tip;
    for (int i = 0; i < 900 && (m.state() == State::pull || m.state() == State::settle || m.state() == State::confirm ||
                                m.state() == State::localize || m.state() == State::hold);
         ++i) {
        const Eigen::Vector3d needle = tip + offset;
        const double truth = 60.0 - (needle.norm() - needle0.norm()); // the wound at the origin
        lowest = std::min(lowest, truth);
        const double grown = 60.0 - truth;
        const double long_by = ramp > 0.0 ? std::min(long_by_mm, ramp * grown) : long_by_mm;
        const recon::ThreadCurve3d c = fit_curve(touchdown_points(needle, 0.0, truth + long_by));
        const ArmTarget a = m.step(inputs_at(p.t += 100'000'000, &c, ++p.count, tip));
        if (a.mode == TargetMode::move) {
            const Eigen::Vector3d d = a.position - tip;
            const double step = std::min(d.norm(), a.speed_mm_s * 0.1);
            if (d.norm() > 1e-12) tip += d * (step / d.norm());
        }
    }
    return lowest;
}

} // namespace

TEST_CASE("tail-shortening machine: models that measure the tail long are never followed past what the arm drew since the wound was first located") {
    // Seed 19093: a re-localisation on models 10-30 mm long re-anchored the
    // motion's tail high, and the pull followed them to 17.7 mm. Here the
    // models measure the tail 12 mm long from the first pull on, within
    // every check of a single model (the length, the jump, the motion's
    // disagreement): only the arm's travel since the first location can
    // say the thread is nearly out.
    const double floor_mm = TailShorteningConfig{}.target_tail_mm - TailShorteningConfig{}.first_location_floor_mm;
    SECTION("with the floor: the pull stops at it; the models within the band above the target: done where it stands") {
        TailShorteningMachine m(TailShorteningConfig{});
        const double lowest = pull_on_long_models(m, 12.0);
        CHECK(lowest >= floor_mm - 1.5); // the models' lag at the slow end of the pull
        CHECK(lowest > 20.0);
        CHECK(m.state() == State::done);
        CHECK(std::string(m.transition(m.transition_count() - 1).reason) ==
              "the pull is at its floor (the arm's travel since the wound was first located) and the models put the tail within the band: done");
        CHECK(m.final_tail_mm() <= TailShorteningConfig{}.target_tail_mm + TailShorteningConfig{}.floor_done_band_mm);
    }
    SECTION("with the floor: models far above the band at it get no second pull: aborted, the arm standing") {
        TailShorteningConfig cfg;
        cfg.max_motion_disagreement_mm = 30.0; // let models 20 mm long pass the single-model checks
        TailShorteningMachine m(cfg);
        const double lowest = pull_on_long_models(m, 20.0, 0.6); // longer as the pull goes on
        CHECK(lowest >= floor_mm - 1.5);
        CHECK(m.state() == State::aborted);
        CHECK(std::string(m.abort_reason()) ==
              "the models say the tail is still long, but the arm's travel since the wound was first located says it is below the target: no more pulling");
    }
    SECTION("without it the same models pull the thread out past 2 cm") {
        TailShorteningConfig cfg;
        cfg.first_location_floor_mm = 1000.0; // no floor
        TailShorteningMachine m(cfg);
        CHECK(pull_on_long_models(m, 12.0) < 20.0);
    }
}

TEST_CASE("tail-shortening machine: a located tail far shorter than the thread's length less the needle side is refused") {
    // At acquire the thread's model is 40 mm longer than the lifted one's
    // needle side and tail together: the angle point found is not the one
    // the whole tail lies past (seen in the trials: a loop at the wound, a
    // "done" at 22.6 mm on the first look with 85 mm of tail).
    TailShorteningMachine m(TailShorteningConfig{});
    const auto shape = [](double rise) {
        return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 0.0, rise == 0.0 ? 100.0 : 60.0);
    };
    const auto states = lift_with(m, 30, shape);
    REQUIRE(states.back() == State::localize);
    const double rise = static_cast<double>(states.size());
    const recon::ThreadCurve3d lifted = fit_curve(shape(rise));
    std::uint64_t count = 1'000'000;
    std::int64_t t = (6 + static_cast<std::int64_t>(states.size())) * 100'000'000;
    const Eigen::Vector3d tip(10.0, 30.0, 90.0 + rise);
    for (int i = 0; i < 20; ++i) {
        CHECK(m.step(inputs_at(t += 100'000'000, &lifted, ++count, tip)).mode == TargetMode::stand);
        REQUIRE(m.state() == State::localize);
    }
    CHECK(std::string(m.localize_note()) == "the tail past the angle is far shorter than the thread's length less the needle side");
    CHECK_FALSE(m.estimate().valid);
}

TEST_CASE("tail-shortening machine: the thread's length for the located tail's check is the median of the models since the arm came up, not of acquire's three") {
    // The thread lies still while the arm comes up, and its models measure
    // it; the three slack models acquire starts on run 40 mm long, as in
    // the test above (seed 17066's three were 143-158 mm for a 123 mm
    // thread, and the check refused every correct fix for 15 s).
    TailShorteningMachine m(TailShorteningConfig{});
    const auto shape = [](double rise) {
        return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 0.0, rise == 0.0 ? 100.0 : 60.0);
    };
    const auto states = lift_with(m, 30, shape, 5, [] { return touchdown_points(Eigen::Vector3d(25.0, 20.0, 60.0), 0.0, 60.0); });
    REQUIRE(states.back() == State::localize);
    const double rise = static_cast<double>(states.size());
    const recon::ThreadCurve3d lifted = fit_curve(shape(rise));
    std::uint64_t count = 1'000'000;
    std::int64_t t = (6 + 5 + static_cast<std::int64_t>(states.size())) * 100'000'000;
    const Eigen::Vector3d tip(10.0, 30.0, 90.0 + rise);
    for (int i = 0; i < 20 && m.state() == State::localize; ++i) m.step(inputs_at(t += 100'000'000, &lifted, ++count, tip));
    CHECK(m.state() == State::pull);
    REQUIRE(m.estimate().valid);
    CHECK(m.estimate().tail_mm == Approx(60.0).margin(3.0));
}

TEST_CASE("tail-shortening machine: no wound seen on the lifted thread: the needle moves sideways across the camera's view, lifts a little and looks again, twice") {
    // The lift stops on the surface's guard (the needle side sagging, no
    // angle on any model, as on a model whose strands are mixed in the
    // images); the localisation finds no wound in time.
    TailShorteningConfig cfg;
    cfg.max_lift_after_taut_mm = 200.0; // the surface's guard stops the lift (as in the test above)
    TailShorteningMachine m(cfg);
    double rise_at_stop = 0.0;
    const auto states = lift_with(m, 60, [&](double rise) {
        rise_at_stop = rise;
        return thread_points(Eigen::Vector3d(10.0, 20.0, 80.0 + rise), 60.0 - rise, false);
    });
    REQUIRE(states.back() == State::localize);
    const recon::ThreadCurve3d sag = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0 + rise_at_stop), 60.0 - rise_at_stop, false));
    std::int64_t t = (6 + static_cast<std::int64_t>(states.size())) * 100'000'000;
    std::uint64_t count = 1'000'000;
    const Eigen::Vector3d origin(10.0, 30.0, 90.0 + rise_at_stop);
    Eigen::Vector3d tip = follow(m, State::localize, sag, t, count, origin, 80);
    REQUIRE(m.state() == State::shift);
    // Across the camera's view (its x axis: world x here), away from the
    // tail's end (the tail runs along -x): +x, by shift_mm, at the same height.
    const ArmTarget first = m.target();
    CHECK(first.mode == TargetMode::move);
    CHECK(first.position.x() == Approx(origin.x() + cfg.shift_mm));
    CHECK(first.position.y() == Approx(origin.y()));
    CHECK(first.position.z() == Approx(origin.z()));
    CHECK(first.speed_mm_s == Approx(cfg.shift_speed_mm_s));
    tip = follow(m, State::shift, sag, t, count, tip, 40);
    REQUIRE(m.state() == State::lift);
    CHECK((tip - first.position).norm() <= 0.5);
    // The lift after it is bounded (max_lift_after_shift_mm above where the move ended).
    const double z_before_lift = tip.z();
    tip = follow(m, State::lift, sag, t, count, tip, 40);
    REQUIRE(m.state() == State::localize);
    CHECK(tip.z() <= z_before_lift + cfg.max_lift_after_shift_mm + 1.0);
    // Nothing again: the other side of where the needle stood first, at the present height.
    tip = follow(m, State::localize, sag, t, count, tip, 80);
    REQUIRE(m.state() == State::shift);
    CHECK(m.target().position.x() == Approx(origin.x() - cfg.shift_mm));
    CHECK(m.target().position.z() == Approx(tip.z()));
    tip = follow(m, State::shift, sag, t, count, tip, 80);
    REQUIRE(m.state() == State::lift);
    tip = follow(m, State::lift, sag, t, count, tip, 40);
    tip = follow(m, State::localize, sag, t, count, tip, 80);
    // The shifts are used up: aborted with the arm standing.
    CHECK(m.state() == State::aborted);
    CHECK(std::string(m.abort_reason()) == "the wound could not be located steadily in time");
    CHECK(m.target().mode == TargetMode::stand);
}

TEST_CASE("tail-shortening machine: the wound lost after a pull: the needle swings about it, keeping its distance from it, and looks again") {
    TailShorteningMachine m(TailShorteningConfig{});
    Pulling p = start_pulling(m);
    const double rise = p.rise;
    // Off the wound and no angle: a sagging thread 20 mm aside.
    std::vector<Eigen::Vector3d> aside = thread_points(Eigen::Vector3d(25.0, 20.0, 60.0 + rise), 60.0, false);
    for (Eigen::Vector3d& q : aside) q.y() += 20.0;
    const recon::ThreadCurve3d lost = fit_curve(aside);
    std::uint64_t& count = p.count;
    std::int64_t& t = p.t;
    Eigen::Vector3d tip = p.tip;
    const Eigen::Vector3d wound = m.estimate().wound;
    tip = follow(m, State::pull, lost, t, count, tip, 20);
    REQUIRE(m.state() == State::localize);
    tip = follow(m, State::localize, lost, t, count, tip, 80);
    REQUIRE(m.state() == State::shift);
    // About the vertical through the wound: the model's needle end keeps its
    // horizontal distance from it (so the needle side draws no tail), the tip its height.
    const Eigen::Vector3d needle_end = Eigen::Vector3d(25.0, 40.0, 60.0 + rise);
    const Eigen::Vector3d to = m.target().position;
    const auto horizontal_distance = [&](const Eigen::Vector3d& q) { return std::hypot(q.x() - wound.x(), q.y() - wound.y()); };
    CHECK(to.z() == Approx(tip.z()));
    CHECK(horizontal_distance(needle_end + (to - tip)) == Approx(horizontal_distance(needle_end)).margin(0.5));
    CHECK((to - tip).norm() > 10.0);
    tip = follow(m, State::shift, lost, t, count, tip, 40);
    CHECK(m.state() == State::localize);
    CHECK(std::string(m.transition(m.transition_count() - 1).reason) == "the needle swung about the wound: look for it again");
}

namespace {

/// The model a perception task would deliver: the same curve, a new model
/// every perception activation.
struct SteadyFeed final : ModelFeed {
    const recon::ThreadCurve3d* curve = nullptr;
    std::uint64_t count = 0;
    hal::Timestamp capture{};
    const recon::ThreadCurve3d* latest(hal::Timestamp& c, std::uint64_t& n) const noexcept override {
        c = capture;
        n = count;
        return curve;
    }
};

} // namespace

TEST_CASE("tail-shortening task in the loop: before the operator's start the arm gets heartbeats only, no motion command, and no heap") {
    // The fast group every tick on an arm that is enabled, homed and
    // answers at once (the dry-run link: it reports where it was sent),
    // the machine's task every 100 ticks with a fresh model each time:
    // everything a start needs, but the start.
    const recon::ThreadCurve3d c = fit_curve(thread_points(Eigen::Vector3d(10.0, 20.0, 80.0), 60.0, true));
    hal::LockstepClock clock{hal::Timestamp{0}};
    hal::Pose start_pose;
    start_pose.position = Eigen::Vector3d(10.0, 30.0, 90.0);
    hal::DryRunRobotLink link(start_pose);
    REQUIRE(link.enable());
    rt::SafetyLimits limits;
    limits.checkpoints = rt::kFastCheckpoints;
    limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-100, -100, 0), Eigen::Vector3d(100, 100, 200));
    rt::SafetySupervisor supervisor(limits);
    rt::FastGroupContext fast{&clock, &link, &supervisor, nullptr, nullptr};
    TaskSlots slots;
    ArmFollower follower(fast, slots, 1e-3, 0.5, 40.0);
    fast.commands = &follower;
    rt::LinkTask link_task(fast);
    rt::CommandTask command_task(fast);
    rt::SuperviseTask supervise_task(fast);
    TailShorteningMachine m(TailShorteningConfig{});
    SteadyFeed feed;
    feed.curve = &c;
    TailShorteningTask task(m, feed, clock, supervisor, slots);
    const auto run_ticks = [&](int n) {
        for (int i = 0; i < n; ++i) {
            rt::CycleContext cc{clock.now(), clock.now(), 0, 0};
            REQUIRE(link_task.run(cc));
            (void)command_task.run(cc);
            REQUIRE(supervise_task.run(cc));
            if (clock.now().ns % 100'000'000 == 0) {
                feed.capture = clock.now();
                ++feed.count;
                REQUIRE(task.run(cc));
            }
            clock.advance(1'000'000);
        }
    };
    sb::diag::AllocCounterScope scope;
    run_ticks(5000); // 5 s
    CHECK(scope.thread_allocations() == 0);
    CHECK(m.state() == State::idle);
    // No servo_cp at all: the follower has no target, and nothing is
    // stopped, so the CommandTask sends no hold either.
    CHECK(link.servo_commands() == 0);
    CHECK(link.servo_refused() == 0);
    CHECK(fast.sent == 0);
    CHECK(fast.held == 0);
    CHECK(link.heartbeats() == 5000); // every tick, so the arm's controller keeps it powered
    CHECK_FALSE(supervisor.stopped());
    // pause, resume, stop and reset before the start change nothing either.
    for (OperatorCommand oc : {OperatorCommand::pause, OperatorCommand::resume, OperatorCommand::stop, OperatorCommand::reset}) {
        REQUIRE(task.try_command(oc));
        run_ticks(200);
        CHECK(m.state() == State::idle);
    }
    CHECK(link.servo_commands() == 0);
    CHECK(m.transition_count() == 0);
    // The slot holds one command: a second one waits until the task took the first.
    REQUIRE(task.try_command(OperatorCommand::start));
    CHECK_FALSE(task.try_command(OperatorCommand::pause));
    run_ticks(100);
    CHECK(m.state() != State::idle);
    run_ticks(3000);
    CHECK(link.servo_commands() > 0); // started: the machine moves the arm
    CHECK(fast.refused == 0);
    REQUIRE(m.transition_count() >= 2);
    CHECK(m.transition(0).reason == std::string("the operator's start"));
    CHECK(m.state() == State::lift);
    CHECK(link.measured_cp().pose.position.z() > 90.0); // lifting
    CHECK(link.transport_sends() == 0);
}
