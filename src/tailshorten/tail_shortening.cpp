#include "suturebox/tailshorten/tail_shortening.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sb::tail {

const char* to_string(State s) noexcept {
    switch (s) {
        case State::idle: return "idle";
        case State::wait_arm: return "wait_arm";
        case State::acquire: return "acquire";
        case State::lift: return "lift";
        case State::localize: return "localize";
        case State::shift: return "shift";
        case State::pull: return "pull";
        case State::settle: return "settle";
        case State::confirm: return "confirm";
        case State::hold: return "hold";
        case State::paused: return "paused";
        case State::done: return "done";
        case State::aborted: return "aborted";
    }
    return "?";
}

const char* to_string(OperatorCommand c) noexcept {
    switch (c) {
        case OperatorCommand::none: return "none";
        case OperatorCommand::start: return "start";
        case OperatorCommand::pause: return "pause";
        case OperatorCommand::resume: return "resume";
        case OperatorCommand::stop: return "stop";
        case OperatorCommand::reset: return "reset";
    }
    return "?";
}

namespace {

constexpr double kNs = 1e-9;

/// Median of the first n values (n <= N), by a bounded insertion sort of a copy.
template <std::size_t N>
double median_of(const std::array<double, N>& v, int n) noexcept {
    std::array<double, N> s = v;
    const auto un = static_cast<std::size_t>(std::clamp(n, 1, static_cast<int>(N)));
    for (std::size_t i = 1; i < un; ++i)
        for (std::size_t j = i; j > 0 && s[j - 1] > s[j]; --j) std::swap(s[j - 1], s[j]);
    return un % 2 ? s[un / 2] : 0.5 * (s[un / 2 - 1] + s[un / 2]);
}

/// `v` into a ring kept newest first; `count` (the values held) up to its size.
template <std::size_t N>
void push_newest(std::array<double, N>& ring, int& count, double v) noexcept {
    for (std::size_t i = N - 1; i > 0; --i) ring[i] = ring[i - 1];
    ring[0] = v;
    count = std::min(count + 1, static_cast<int>(N));
}

Eigen::Vector3d horizontal(const Eigen::Vector3d& v) noexcept { return {v.x(), v.y(), 0.0}; }

Eigen::Vector3d rotate_z(const Eigen::Vector3d& v, double a) noexcept {
    const double c = std::cos(a), s = std::sin(a);
    return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()};
}

} // namespace

TailShorteningMachine::TailShorteningMachine(const TailShorteningConfig& config) noexcept : config_(config) {}

int TailShorteningMachine::transition_count() const noexcept {
    return static_cast<int>(std::min<std::uint64_t>(transitions_total_, kTransitionLogCapacity));
}

const Transition& TailShorteningMachine::transition(int i) const noexcept {
    const std::uint64_t first = transitions_total_ > kTransitionLogCapacity ? transitions_total_ - kTransitionLogCapacity : 0;
    return log_[static_cast<std::size_t>((first + static_cast<std::uint64_t>(i)) % kTransitionLogCapacity)];
}

void TailShorteningMachine::enter(State to, const char* reason, hal::Timestamp now) noexcept {
    localize_misses_ = 0;
    disagreements_in_row_ = 0;
    Transition& t = log_[static_cast<std::size_t>(transitions_total_ % kTransitionLogCapacity)];
    t.at = now;
    t.from = state_;
    t.to = to;
    t.reason = reason;
    t.tail_mm = estimate_.valid ? estimate_.tail_mm : std::numeric_limits<double>::quiet_NaN();
    ++transitions_total_;
    state_ = to;
    entered_ = now;
    window_count_ = 0;
    all_well_ = false;
    if (to == State::done || to == State::aborted) finished_at_ = now;
}

void TailShorteningMachine::abort(const char* reason, hal::Timestamp now) noexcept {
    abort_reason_ = reason;
    target_.mode = target_.mode == TargetMode::none ? TargetMode::none : TargetMode::stand;
    enter(State::aborted, reason, now);
}

void TailShorteningMachine::go_hold(const char* reason, hal::Timestamp now) noexcept {
    if (state_ != State::hold) resume_to_ = state_ <= State::acquire ? state_ : State::localize;
    target_.mode = target_.mode == TargetMode::none ? TargetMode::none : TargetMode::stand;
    enter(State::hold, reason, now);
}

double TailShorteningMachine::state_age_s(hal::Timestamp now) const noexcept {
    return static_cast<double>(now.ns - entered_.ns) * kNs;
}

bool TailShorteningMachine::arm_ready(const StepInputs& in) const noexcept {
    return in.arm.valid && in.arm.state == hal::OperatingState::enabled && in.arm.homed && !in.arm.busy &&
           static_cast<double>(in.now.ns - in.arm.measured_at.ns) * kNs <= config_.max_arm_pose_age_s;
}

bool TailShorteningMachine::take_model(const StepInputs& in, const char*& why) noexcept {
    why = "";
    skipped_outlier_ = false;
    if (!in.model || in.model_count == last_model_count_) return false;
    last_model_count_ = in.model_count;
    if (static_cast<double>(in.now.ns - in.model_capture.ns) * kNs > config_.max_model_age_s) {
        why = "the model is stale";
        return false;
    }
    sample_model(*in.model, config_.T_world_camera, samples_);
    if (!samples_.finite || samples_.length < 20.0) {
        why = "the model is not finite, or too short to be the thread";
        return false;
    }
    if (have_reference_) estimate_.on_surface_mm = length_on_surface(surface_z_);
    // The length is checked against the taut model's (set when the wound
    // was located) wherever the tail is measured along the model. Before,
    // the slack thread's model length is a poor guide (the tracker's
    // model of a hanging, moving strand varies by tens of mm), and a wrong
    // model only fails the localisation; a lift that drags the tail's end
    // is stopped instead (step_lift).
    const bool measuring = have_wound_ && (state_ == State::pull || state_ == State::confirm ||
                                           state_ == State::settle || state_ == State::hold);
    if (have_reference_ && measuring &&
        std::abs(samples_.length - reference_length_) > 15.0 + config_.max_length_change * reference_length_)
        return outlier("the model's length jumped from the thread's", why);
    // The pull checks its tail's jump after this, and counts on from here.
    if (state_ != State::pull) outliers_in_row_ = 0;
    return true;
}

bool TailShorteningMachine::outlier(const char* reason, const char*& why) noexcept {
    // One implausible model among good ones is the tracker's noise (a
    // fresh tracing that ran a loop of the tail twice): skip it, the arm
    // standing meanwhile. Several in a row are a fault: hold.
    skipped_outlier_ = true;
    why = ++outliers_in_row_ > config_.max_outliers_in_row ? reason : "";
    return false;
}

Eigen::Vector3d TailShorteningMachine::clamp_to_reach(const Eigen::Vector3d& p) const noexcept {
    const Eigen::Vector3d m = Eigen::Vector3d::Constant(config_.workspace_margin_mm);
    return p.cwiseMax(config_.workspace.min() + m).cwiseMin(config_.workspace.max() - m);
}

namespace {

/// Distance from `from` along unit `d` to the edge of [lo, hi].
double room_in_box(const Eigen::Vector3d& from, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
                   const Eigen::Vector3d& hi) noexcept {
    double room = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] > 1e-9) room = std::min(room, (hi[a] - from[a]) / d[a]);
        if (d[a] < -1e-9) room = std::min(room, (lo[a] - from[a]) / d[a]);
    }
    return std::max(room, 0.0);
}

} // namespace

double TailShorteningMachine::room_along(const Eigen::Vector3d& from, const Eigen::Vector3d& d) const noexcept {
    const Eigen::Vector3d lo = config_.workspace.min().array() + config_.workspace_margin_mm;
    const Eigen::Vector3d hi = config_.workspace.max().array() - config_.workspace_margin_mm;
    return room_in_box(from, d, lo, hi);
}

double TailShorteningMachine::pull_room(const Eigen::Vector3d& tip, const Eigen::Vector3d& d) const noexcept {
    const double r = room_along(tip, d);
    if (!have_needle_offset_) return r;
    return std::min(r, room_in_box(tip + needle_offset_, d, config_.needle_region.min(), config_.needle_region.max()));
}

void TailShorteningMachine::push_tail(double tail) noexcept {
    for (std::size_t i = recent_tail_.size() - 1; i > 0; --i) recent_tail_[i] = recent_tail_[i - 1];
    recent_tail_[0] = tail;
    recent_count_ = std::min(recent_count_ + 1, static_cast<int>(recent_tail_.size()));
    estimate_.valid = true;
    estimate_.last_mm = tail;
    estimate_.tail_mm = median_recent(config_.pull_median_models);
}

double TailShorteningMachine::spread_of_lengths(int n) const noexcept {
    const auto cap = static_cast<int>(lengths_.size());
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int i = 0; i < std::min(n, length_count_); ++i) {
        const double v = lengths_[static_cast<std::size_t>((length_count_ - 1 - i) % cap)];
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    return hi - lo;
}

double TailShorteningMachine::length_on_surface(double surface_z) const noexcept {
    double on = 0.0;
    for (int i = 1; i < kModelSamples; ++i) {
        const auto a = static_cast<std::size_t>(i - 1), b = static_cast<std::size_t>(i);
        if (samples_.point[a].z() <= surface_z + config_.surface_band_mm && samples_.point[b].z() <= surface_z + config_.surface_band_mm)
            on += (samples_.point[b] - samples_.point[a]).norm();
    }
    return on;
}

void TailShorteningMachine::push_length(double length) noexcept {
    lengths_[static_cast<std::size_t>(length_count_ % static_cast<int>(lengths_.size()))] = length;
    ++length_count_;
}

double TailShorteningMachine::median_of_lengths(int n) const noexcept {
    const auto cap = static_cast<int>(lengths_.size());
    const int k = std::clamp(std::min(n, length_count_), 1, cap);
    std::array<double, 8> newest{};
    for (int i = 0; i < k; ++i)
        newest[static_cast<std::size_t>(i)] = lengths_[static_cast<std::size_t>((length_count_ - 1 - i) % cap)];
    return median_of(newest, k);
}

double TailShorteningMachine::median_recent(int n) const noexcept {
    return median_of(recent_tail_, std::min(n, recent_count_));
}

const ArmTarget& TailShorteningMachine::step(const StepInputs& in) noexcept {
    const hal::Timestamp now = in.now;
    const bool terminal = state_ == State::done || state_ == State::aborted;
    switch (in.command) {
        case OperatorCommand::start:
            if (state_ == State::idle) {
                started_at_ = now;
                enter(State::wait_arm, "the operator's start", now);
            }
            break;
        case OperatorCommand::pause:
            if (!terminal && state_ != State::idle && state_ != State::paused) {
                resume_to_ = state_ <= State::acquire ? state_ : State::localize;
                if (target_.mode != TargetMode::none) target_.mode = TargetMode::stand;
                enter(State::paused, "the operator's pause", now);
            }
            break;
        case OperatorCommand::resume:
            if (state_ == State::paused) enter(resume_to_, "the operator's resume", now);
            break;
        case OperatorCommand::stop:
            if (!terminal && state_ != State::idle) abort("the operator's stop", now);
            break;
        case OperatorCommand::reset:
            if (terminal) {
                target_ = ArmTarget{};
                estimate_ = TailEstimate{};
                have_reference_ = false;
                have_last_tail_ = false;
                have_needle_offset_ = false;
                have_wound_ = false;
                have_pull_direction_ = false;
                pull_along_line_ = false;
                recent_count_ = 0;
                re_pulls_ = 0;
                motion_bounded_ = 0;
                length_count_ = 0;
                taut_count_ = 0;
                ever_taut_ = false;
                shifts_ = 0;
                abort_reason_ = "";
                enter(State::idle, "the operator's reset", now);
            }
            break;
        case OperatorCommand::none: break;
    }
    if (state_ == State::idle || state_ == State::done || state_ == State::aborted) return target_;
    if (in.safety_stopped) {
        target_.mode = TargetMode::none; // the fast group streams the supervisor's hold
        abort("the safety supervisor latched a safe stop", now);
        return target_;
    }
    switch (state_) {
        case State::wait_arm: step_wait_arm(in); break;
        case State::acquire: step_acquire(in); break;
        case State::lift: step_lift(in); break;
        case State::localize: step_localize(in); break;
        case State::shift: step_shift(in); break;
        case State::pull: step_pull(in); break;
        case State::settle: step_settle(in); break;
        case State::confirm: step_confirm(in); break;
        case State::hold: step_hold(in); break;
        case State::paused: step_paused(in); break;
        default: break;
    }
    return target_;
}

void TailShorteningMachine::step_wait_arm(const StepInputs& in) noexcept {
    target_.mode = TargetMode::none;
    // The thread lies still while the arm comes up: its models' lengths are
    // the thread's length, for acquire's median (one of three slack models
    // may be 30 mm long).
    if (const char* why = ""; take_model(in, why)) push_length(samples_.length);
    if (arm_ready(in)) {
        target_.mode = TargetMode::stand;
        enter(State::acquire, "the arm is enabled and homed, its pose fresh", in.now);
        return;
    }
    if (state_age_s(in.now) > config_.wait_arm_timeout_s) abort("the arm did not become ready in time", in.now);
}

bool TailShorteningMachine::alive(const StepInputs& in) noexcept {
    if (!arm_ready(in)) {
        target_.mode = TargetMode::none;
        go_hold("the arm is not enabled, or its pose is stale", in.now);
        return false;
    }
    if (!in.model || static_cast<double>(in.now.ns - in.model_capture.ns) * kNs > config_.max_model_age_s) {
        go_hold("no fresh model", in.now);
        return false;
    }
    if (in.camera_fault) {
        go_hold("the camera reports failing frames", in.now);
        return false;
    }
    return true;
}

void TailShorteningMachine::step_acquire(const StepInputs& in) noexcept {
    target_.mode = TargetMode::stand;
    if (state_age_s(in.now) > config_.acquire_timeout_s) {
        abort("no usable model of the thread in time", in.now);
        return;
    }
    if (!arm_ready(in)) {
        go_hold("the arm is not enabled, or its pose is stale", in.now);
        return;
    }
    const char* why = "";
    if (!take_model(in, why)) return;
    push_length(samples_.length);
    if (length_count_ < 3) return;
    // The thread's length does not change: a model whose length wanders
    // is not one to pull on.
    if (spread_of_lengths(3) > config_.max_length_spread_mm) return;
    reference_length_ = median_of_lengths(3);
    // The thread's length for the located tail's check: the median of all
    // the ring holds (eight, with those of wait_arm), not of the three
    // newest: seed 17066's three were 143-158 mm for a 123 mm thread, and
    // the check refused every correct fix for 15 s.
    acquire_length_ = median_of_lengths(static_cast<int>(lengths_.size()));
    have_reference_ = true;
    lift_start_ = in.arm.pose.position;
    // Where the tail's far end lies: while the needle side is slack,
    // lifting leaves it there; once taut, lifting drags it towards the wound.
    tail_end_start_ = samples_.point[kModelSamples - 1];
    tail_end_count_ = 0;
    // The highest surface the thread lies on (the skin; a tail over the
    // pad's edge lies lower, on the table, and is left on a surface too):
    // the highest height around which an eighth of the model's samples lie
    // within surface_band_mm (a stretch of ~16 mm or more lying flat; the
    // needle side rising to the gripper spreads its samples thinly over
    // its heights). (The 10th percentile of the heights was the table's
    // under a tail over the edge: the tail on the pad was not counted, and
    // the guard below stopped lifts at once on tails of 80-100 mm.)
    {
        std::array<double, kModelSamples> zs{};
        for (int i = 0; i < kModelSamples; ++i) zs[static_cast<std::size_t>(i)] = samples_.point[static_cast<std::size_t>(i)].z();
        std::sort(zs.begin(), zs.end());
        constexpr int flat = kModelSamples / 8;
        surface_z_ = zs[static_cast<std::size_t>(kModelSamples / 10)];
        for (int lo = 0, hi = 0; lo < kModelSamples; ++lo) {
            while (hi < kModelSamples && zs[static_cast<std::size_t>(hi)] <= zs[static_cast<std::size_t>(lo)] + config_.surface_band_mm) ++hi;
            if (hi - lo >= flat) surface_z_ = std::max(surface_z_, zs[static_cast<std::size_t>(lo)]);
        }
    }
    on_surface_count_ = 0;
    taut_count_ = 0;
    lift_after_taut_mm_ = config_.max_lift_after_taut_mm;
    enter(State::lift, "the thread's model is steady", in.now);
}

void TailShorteningMachine::step_lift(const StepInputs& in) noexcept {
    if (!alive(in)) return;
    if (state_age_s(in.now) > config_.lift_timeout_s) {
        abort("no taut needle side while lifting, in time", in.now);
        return;
    }
    const Eigen::Vector3d top = clamp_to_reach(lift_start_ + Eigen::Vector3d(0.0, 0.0, config_.max_lift_mm));
    target_.mode = TargetMode::move;
    target_.position = Eigen::Vector3d(in.arm.pose.position.x(), in.arm.pose.position.y(), top.z());
    target_.speed_mm_s = config_.lift_speed_mm_s;
    if (in.arm.pose.position.z() >= top.z() - 1.0) {
        target_.mode = TargetMode::stand;
        abort("lifted as far as allowed without a taut needle side", in.now);
        return;
    }
    // Once the needle side was seen taut, lifting further pulls the tail
    // through blind: only a little more is allowed, then the arm stands and
    // the wound is looked for on the models of a still needle side (by
    // then it is drawn straight; the trials' fixes there lay 3 mm from the
    // true wound, but the window of the taut test had no room left; the
    // localization's own timeout bounds the look).
    if (ever_taut_ && in.arm.pose.position.z() >= taut_lift_z_ + lift_after_taut_mm_) {
        target_.mode = TargetMode::stand;
        enter(State::localize, "the needle side was taut and the lift is at its bound: stand and look", in.now);
        return;
    }
    const char* why = "";
    if (!take_model(in, why)) {
        if (*why) go_hold(why, in.now);
        return;
    }
    // The tail's end dragged: the lift is pulling the thread through, taut
    // or not as the model sees it. Stop and look (localize), never lift on
    // blind. Where the end lay must be vacated (the thread's end retreats
    // along its own path, so the end of a model that runs the tail in
    // another order, or stops short of it, is no measure), by a model as
    // long as the thread's, by no more than the needle rose (an
    // inextensible thread's end cannot retreat faster), on the median of
    // three such models.
    {
        const double rise = in.arm.pose.position.z() - lift_start_.z();
        const bool full_length = std::abs(samples_.length - reference_length_) <= config_.max_length_spread_mm;
        const double vacated = tail_from_wound(samples_, tail_end_start_).distance_mm;
        if (full_length && rise < config_.tail_end_settle_rise_mm && vacated > config_.max_taut_wound_motion_mm) {
            // Nothing can have been dragged yet: the end seen at the start
            // was not where this model has it; take this one.
            tail_end_start_ = samples_.point[kModelSamples - 1];
        } else if (full_length && vacated <= rise + config_.max_taut_wound_motion_mm) {
            push_newest(tail_end_moved_, tail_end_count_, vacated);
        }
        if (!ever_taut_ && tail_end_count_ >= 3 && median_of(tail_end_moved_, 3) >= config_.max_tail_end_motion_mm) {
            // The thread is drawn through; the needle side may still lie
            // on the skin in part, with a bend where it leaves it that
            // looks like the wound. Lift on a little (bounded by
            // max_lift_after_taut_mm) for the angle to stand still.
            ever_taut_ = true;
            taut_lift_z_ = in.arm.pose.position.z();
        }
    }
    // Whatever the model's shape says: the tail lies on the skin, so it is
    // no longer than the thread left on the surface. When that is near the
    // target the lift must stop, before it draws the tail through
    // unmeasured (seen in the trials: a lift that never saw the needle
    // side taut pulled a tail out of the tissue). The median of three
    // models, against a model that misses a part.
    {
        push_newest(on_surface_, on_surface_count_, estimate_.on_surface_mm); // take_model's, of this model
        if (on_surface_count_ >= 3 &&
            median_of(on_surface_, 3) <= config_.target_tail_mm + config_.lift_stop_margin_mm + config_.surface_band_mm) {
            target_.mode = TargetMode::stand;
            ever_taut_ = true; // no more lifting unmeasured
            taut_lift_z_ = in.arm.pose.position.z();
            enter(State::localize, "the thread left on the surface is near the target: stop lifting and look", in.now);
            return;
        }
    }
    const WoundFix fix = localize_wound(samples_, config_.localize);
    last_fix_ = fix;
    // Interactive perception: the angle point must stay put while the
    // needle rises. Where hanging thread meets the pad the angle moves
    // too, but at about half a millimetre or more per millimetre of lift;
    // the wound does not move. A single fix is noisy (a few millimetres),
    // so the window's older and newer halves are compared by their
    // medians, over at least taut_min_rise_mm of rise. Misses (the model's
    // noise) do not enter the window.
    if (!fix.found) return;
    const auto cap = static_cast<int>(taut_wound_.size());
    taut_wound_[static_cast<std::size_t>(taut_count_ % cap)] = fix.wound;
    taut_needle_z_[static_cast<std::size_t>(taut_count_ % cap)] = samples_.point[0].z();
    taut_tail_[static_cast<std::size_t>(taut_count_ % cap)] = fix.tail_mm;
    ++taut_count_;
    const int n = config_.taut_window;
    const bool near_target = taut_count_ >= 3 && [&] {
        std::array<double, 3> t{};
        for (int i = 0; i < 3; ++i) t[static_cast<std::size_t>(i)] = taut_tail_[static_cast<std::size_t>((taut_count_ - 1 - i) % cap)];
        return median_of(t, 3) <= config_.target_tail_mm + config_.lift_stop_margin_mm;
    }();
    bool still = false;
    if (taut_count_ >= n) {
        const auto at = [&](int age) { return static_cast<std::size_t>((taut_count_ - 1 - age) % cap); };
        std::array<double, 16> xs{}, ys{}, zs{}, needle{};
        const int h = n / 2;
        const auto half_median = [&](int first_age, double& needle_z) {
            for (int i = 0; i < h; ++i) {
                const Eigen::Vector3d& w = taut_wound_[at(first_age + i)];
                xs[static_cast<std::size_t>(i)] = w.x();
                ys[static_cast<std::size_t>(i)] = w.y();
                zs[static_cast<std::size_t>(i)] = w.z();
                needle[static_cast<std::size_t>(i)] = taut_needle_z_[at(first_age + i)];
            }
            needle_z = median_of(needle, h);
            return Eigen::Vector3d(median_of(xs, h), median_of(ys, h), median_of(zs, h));
        };
        double newer_z = 0.0, older_z = 0.0;
        const Eigen::Vector3d newer = half_median(0, newer_z);
        const Eigen::Vector3d older = half_median(h, older_z);
        // The angle point's motion per millimetre the needle rose between
        // the halves: about half or more where hanging thread meets the
        // pad, nothing (the fixes' noise) at the wound.
        const double rise = newer_z - older_z;
        still = rise >= config_.taut_min_rise_mm && (newer - older).norm() <= config_.max_taut_wound_motion_per_mm * rise;
    }
    if (still && !ever_taut_) {
        ever_taut_ = true;
        taut_lift_z_ = in.arm.pose.position.z();
    }
    // Lifting a taut thread pulls the tail through: stop at once when the
    // tail is already near the target.
    if (still || near_target) {
        target_.mode = TargetMode::stand;
        enter(State::localize, still ? "the needle side is taut: a straight segment and a sharp angle that stays put"
                                     : "the tail seen past the angle is near the target: stop lifting and look",
              in.now);
    }
}

void TailShorteningMachine::start_pull(const StepInputs& in, double speed_cap) noexcept {
    pull_origin_ = in.arm.pose.position;
    pull_start_tail_ = estimate_.tail_mm;
    recent_count_ = 0;
    push_tail(pull_start_tail_);
    target_.speed_mm_s = std::min(speed_cap, config_.max_pull_speed_mm_s);
    enter(State::pull, "the wound is located and the tail is long: pull", in.now);
}

void TailShorteningMachine::step_localize(const StepInputs& in) noexcept {
    target_.mode = TargetMode::stand;
    if (!alive(in)) return;
    if (state_age_s(in.now) > config_.localize_timeout_s) {
        if (begin_shift(in)) return;
        abort("the wound could not be located steadily in time", in.now);
        return;
    }
    const char* why = "";
    if (!take_model(in, why)) {
        if (*why) go_hold(why, in.now);
        return;
    }
    push_length(samples_.length);
    // The wound is a point of the tissue: once located it stays. Again
    // (after a hold, or when the model left it) the model passing close
    // to it on several models is enough.
    if (have_wound_) {
        const TailFromWound t = measure_from_wound();
        // The arm stands: the tail is what it was (a model that passes the
        // wound's place on another strand, where the tail loops back near
        // it, measures it from the wrong point).
        const bool as_before = std::abs(t.tail_mm - estimate_.tail_mm) <= config_.max_tail_jump_mm;
        if (t.distance_mm <= config_.max_wound_distance_mm && !as_before) return; // an outlier: skipped
        if (t.distance_mm <= config_.max_wound_distance_mm) {
            localize_misses_ = 0;
            const auto cap = static_cast<int>(window_tail_.size());
            window_tail_[static_cast<std::size_t>(window_count_ % cap)] = t.tail_mm;
            ++window_count_;
            if (window_count_ < config_.localize_models) return;
            std::array<double, 16> ts{};
            for (int i = 0; i < config_.localize_models; ++i)
                ts[static_cast<std::size_t>(i)] = window_tail_[static_cast<std::size_t>((window_count_ - 1 - i) % cap)];
            found_wound(in, estimate_.wound, median_of(ts, config_.localize_models), -1);
            return;
        }
        // A model that misses the wound is the tracker's noise (a fresh
        // tracing that took another route) until several in a row do: then
        // the model keeps away from it, and the angle is looked for again
        // (its fixes start a window of their own).
        if (++localize_misses_ <= config_.max_taut_misses) return;
        window_count_ = 0;
    }
    const WoundFix fix = localize_wound(samples_, config_.localize);
    last_fix_ = fix;
    if (!fix.found) {
        // With the wound known the needle side stays taut while the arm
        // stands: wait (the timeout decides). Before: the thread relaxed
        // while the arm stood, lift on (after a few misses; one may be
        // the model's noise).
        // Once the needle side was seen taut, lifting on would pull the
        // tail through unmeasured: wait instead.
        if (have_wound_ || ever_taut_) return;
        if (++localize_misses_ > config_.max_taut_misses) {
            taut_count_ = 0;
            enter(State::lift, fix.why, in.now);
        }
        return;
    }
    const auto cap = static_cast<int>(window_tail_.size());
    const int slot = window_count_ % cap;
    window_tail_[static_cast<std::size_t>(slot)] = fix.tail_mm;
    window_wound_[static_cast<std::size_t>(slot)] = fix.wound;
    ++window_count_;
    const int n = std::min(window_count_, config_.localize_models);
    if (window_count_ < config_.localize_models) return;
    // The newest n fixes must agree.
    std::array<double, 16> xs{}, ys{}, zs{}, ts{};
    for (int i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>((window_count_ - 1 - i) % cap);
        xs[static_cast<std::size_t>(i)] = window_wound_[k].x();
        ys[static_cast<std::size_t>(i)] = window_wound_[k].y();
        zs[static_cast<std::size_t>(i)] = window_wound_[k].z();
        ts[static_cast<std::size_t>(i)] = window_tail_[k];
    }
    const Eigen::Vector3d wound(median_of(xs, n), median_of(ys, n), median_of(zs, n));
    int apart = 0; // one fix in the window may be the model's noise
    for (int i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>((window_count_ - 1 - i) % cap);
        apart += (window_wound_[k] - wound).norm() > config_.max_wound_spread_mm ? 1 : 0;
    }
    if (apart > 1) return; // not steady yet
    found_wound(in, wound, median_of(ts, n), fix.index);
}

bool TailShorteningMachine::begin_shift(const StepInputs& in) noexcept {
    if (shifts_ >= config_.max_shifts || !samples_.finite) return false;
    const Eigen::Vector3d tip = in.arm.pose.position;
    const Eigen::Vector3d needle = samples_.point[0];
    // Room for the move: the tip in the arm's reach, the needle end (the
    // model's) where the camera sees it well.
    const auto room = [&](const Eigen::Vector3d& to) {
        const Eigen::Vector3d way = to - tip;
        const double len = way.norm();
        if (len < 1e-9) return false;
        const Eigen::Vector3d d = way / len;
        return room_along(tip, d) >= len &&
               room_in_box(needle, d, config_.needle_region.min(), config_.needle_region.max()) >= len;
    };
    // With the wound located the needle swings about the vertical through
    // it, keeping its distance from the wound and its height, so that the
    // needle side draws no tail; before, it moves straight (the lift after
    // it takes up what the move slackened).
    const Eigen::Vector3d radius = horizontal(needle - estimate_.wound);
    if (shifts_ == 0) shift_swing_ = have_wound_ && radius.norm() >= 10.0;
    const bool swing = shift_swing_;
    const auto place = [&](double sign) -> Eigen::Vector3d {
        if (!swing) {
            Eigen::Vector3d to = shift_origin_ + sign * config_.shift_mm * shift_direction_;
            to.z() = tip.z(); // never down: the lift after the last shift stays
            return to;
        }
        const double angle = sign * std::min(0.5, config_.shift_mm / shift_radius_.norm());
        const Eigen::Vector3d turned = rotate_z(shift_radius_, angle);
        Eigen::Vector3d to = shift_origin_ + (turned - shift_radius_);
        to.z() = shift_origin_.z();
        return to;
    };
    Eigen::Vector3d to;
    if (shifts_ == 0) {
        shift_origin_ = tip;
        shift_radius_ = radius;
        // Across the camera's view: its x axis made horizontal, or for a
        // swing the circle's tangent.
        Eigen::Vector3d across = horizontal(config_.T_world_camera.linear().col(0));
        if (across.norm() < 1e-6) across = Eigen::Vector3d::UnitX();
        across.normalize();
        shift_direction_ = swing ? Eigen::Vector3d(rotate_z(radius, 0.5 * M_PI).normalized()) : across;
        // Away from the tail's end (the model's far end lies on the skin,
        // where the strands' mix matters least); where the end is about
        // straight below in the image, the first side with room.
        const double side = (needle - samples_.point[kModelSamples - 1]).dot(across);
        double sign = (shift_direction_.dot(across) >= 0.0) == (side >= 0.0) ? 1.0 : -1.0;
        if (!room(place(sign))) sign = -sign;
        if (!room(place(sign))) return false;
        shift_sign_ = sign;
        to = place(sign);
    } else {
        // The other side of where the needle stood first.
        shift_sign_ = -shift_sign_;
        to = place(shift_sign_);
        if (!room(to)) return false;
    }
    ++shifts_;
    shift_target_ = clamp_to_reach(to);
    target_.mode = TargetMode::move;
    target_.position = shift_target_;
    target_.speed_mm_s = config_.shift_speed_mm_s;
    enter(State::shift,
          swing ? "the wound is lost on the models: swing the needle about it, across the camera's view"
                : "no wound found on the lifted thread: move the needle sideways, across the camera's view",
          in.now);
    return true;
}

void TailShorteningMachine::step_shift(const StepInputs& in) noexcept {
    if (!alive(in)) return;
    if (state_age_s(in.now) > config_.shift_timeout_s) {
        target_.mode = TargetMode::stand;
        abort("the sideways move did not reach its place in time", in.now);
        return;
    }
    target_.mode = TargetMode::move;
    target_.position = shift_target_;
    target_.speed_mm_s = config_.shift_speed_mm_s;
    const char* why = "";
    if (!take_model(in, why) && *why) {
        go_hold(why, in.now);
        return;
    }
    if ((in.arm.pose.position - shift_target_).norm() > 0.5) return; // on the way
    if (have_wound_) {
        target_.mode = TargetMode::stand;
        enter(State::localize, "the needle swung about the wound: look for it again", in.now);
        return;
    }
    // A move across a needle side that leans towards the wound slackens
    // it: lift again until it is taut (by at most max_lift_after_shift_mm
    // once it was seen taut), on a fresh taut window and fresh guards
    // (the models before the move were the mixed ones).
    target_.mode = TargetMode::stand;
    taut_count_ = 0;
    on_surface_count_ = 0;
    tail_end_count_ = 0;
    if (samples_.finite) tail_end_start_ = samples_.point[kModelSamples - 1];
    // The bound of the lift after the needle side was seen taut counts
    // from here, smaller: the move may have slackened the needle side,
    // or drawn it tighter, and a lift on a taut one draws the tail
    // through unmeasured until the models of the parted strands show
    // the lift's guards (the still angle, the tail's end, the thread
    // left on the skin) what happens.
    if (ever_taut_) {
        taut_lift_z_ = in.arm.pose.position.z();
        lift_after_taut_mm_ = config_.max_lift_after_shift_mm;
    }
    enter(State::lift, "the needle is at its new place: lift until the needle side is taut and look again", in.now);
}

void TailShorteningMachine::found_wound(const StepInputs& in, const Eigen::Vector3d& wound, double tail,
                                        int wound_index) noexcept {
    if (spread_of_lengths(config_.localize_models) > config_.max_length_spread_mm) return; // the model is not steady
    // The thread's length is the needle side's (taut: the straight distance
    // from the needle end to the wound) and the tail's. A tail far shorter
    // than the thread's length at acquire less the needle side is measured
    // from a wrong angle point (a loop at the wound: seed 13022 was declared
    // done at 22.6 mm on its first look, with 85 mm of tail). The models of
    // the slack thread at acquire ran about 10 mm long in the trials, and a
    // needle side not quite taut is longer than its chord: only a gross
    // deficit is refused.
    {
        const double implied = acquire_length_ - (samples_.point[0] - wound).norm();
        if (implied - tail > config_.max_tail_deficit_mm) {
            last_fix_.found = false;
            last_fix_.why = "the tail past the angle is far shorter than the thread's length less the needle side";
            return;
        }
    }
    if (!have_wound_) {
        shifts_ = 0; // the swings about the wound have a budget of their own
        first_tail_ = tail;
        first_wound_ = wound;
        first_needle_ = samples_.point[0];
        first_needle_offset_ = samples_.point[0] - in.arm.pose.position;
    }
    estimate_.wound = wound;
    have_wound_ = true;
    recent_count_ = 0;
    push_tail(tail);
    estimate_.tail_mm = tail;
    last_tail_ = estimate_.tail_mm;
    have_last_tail_ = true;
    needle_offset_ = samples_.point[0] - in.arm.pose.position;
    have_needle_offset_ = true;
    // The arm's motion is counted from here (also when the tail is already
    // at the target and confirm comes next).
    pull_origin_ = in.arm.pose.position;
    pull_start_tail_ = tail;
    estimate_.kinematic_mm = tail;
    // The length the pull is checked against: the taut model's, the median
    // of the models the wound was located on (the slack thread's model at
    // acquire may differ from the taut one's).
    reference_length_ = median_of_lengths(config_.localize_models);
    if (estimate_.tail_mm <= config_.target_tail_mm + config_.done_tolerance_mm) {
        enter(State::confirm, "the wound is located and the tail is already at the target", in.now);
        return;
    }
    // The pull direction: horizontal, away from the wound (the needle's
    // side of it), the one of a few candidates with room for the pull the
    // tail needs.
    Eigen::Vector3d away = horizontal(samples_.point[0] - wound);
    if (have_pull_direction_) {
        away = pull_direction_; // keep the direction of the pull so far
    } else if (away.norm() < 10.0 && wound_index >= 0) {
        // The needle stands over the wound: away from the tail instead.
        const auto far = static_cast<std::size_t>(std::min(kModelSamples - 1, wound_index + 20));
        away = -horizontal(samples_.point[far] - wound);
    }
    if (away.norm() < 1e-6) away = Eigen::Vector3d::UnitX();
    away.normalize();
    const Eigen::Vector3d tip = in.arm.pose.position;
    const Eigen::Vector3d needle = samples_.point[0];
    // First choice: along the taut needle side, away from the wound. Each
    // millimetre of it draws a millimetre of thread through (a horizontal
    // pull from a needle lifted high over the wound draws little, and
    // drags the thread sideways across the wound), as a surgeon pulls a
    // suture along its line.
    const double to_pull = estimate_.tail_mm - config_.target_tail_mm + 10.0;
    if ((!have_pull_direction_ || pull_along_line_) && (needle - wound).norm() > 10.0) {
        const Eigen::Vector3d along = have_pull_direction_ ? pull_direction_ : Eigen::Vector3d((needle - wound).normalized());
        if (pull_room(tip, along) >= to_pull) {
            pull_direction_ = along;
            have_pull_direction_ = true;
            pull_along_line_ = true;
            start_pull(in, re_pulls_ > 0 ? config_.re_pull_speed_mm_s : config_.max_pull_speed_mm_s);
            return;
        }
        if (have_pull_direction_) away = horizontal(pull_direction_); // no room left along it: horizontal, its way
        if (away.norm() < 1e-6) away = Eigen::Vector3d::UnitX();
        away.normalize();
        pull_along_line_ = false;
        have_pull_direction_ = false;
    }
    const double h = needle.z() - wound.z();
    const double taut = (needle - wound).norm();
    const double need_len = taut + (estimate_.tail_mm - config_.target_tail_mm) + 10.0;
    const double need_x = std::sqrt(std::max(0.0, need_len * need_len - h * h));
    double best_room = -1.0;
    Eigen::Vector3d best = away;
    constexpr std::array<double, 12> kTurns = {0.0, 0.35, -0.35, 0.7, -0.7, 1.05, -1.05, 1.57, -1.57, 2.1, -2.1, 3.14};
    for (double a : kTurns) {
        const Eigen::Vector3d d = rotate_z(away, a);
        // Travel needed along d for the needle's horizontal distance from the wound to reach need_x.
        const Eigen::Vector3d r0 = horizontal(needle - wound);
        const double b = r0.dot(d), c = r0.squaredNorm() - need_x * need_x;
        const double travel = -b + std::sqrt(std::max(0.0, b * b - c));
        const double room = pull_room(tip, d);
        if (room >= travel) {
            best = d;
            best_room = travel;
            break; // the first candidate (closest to `away`) with room
        }
    }
    if (best_room < 0.0) {
        abort("no horizontal pull direction has room for the tail's pull in the arm's reach", in.now);
        return;
    }
    pull_direction_ = best;
    have_pull_direction_ = true;
    start_pull(in, re_pulls_ > 0 ? config_.re_pull_speed_mm_s : config_.max_pull_speed_mm_s);
}

TailFromWound TailShorteningMachine::measure_from_wound() noexcept {
    const TailFromWound t = tail_from_wound(samples_, estimate_.wound, config_.max_wound_distance_mm);
    estimate_.model_mm = t.distance_mm <= config_.max_wound_distance_mm ? t.tail_mm : std::numeric_limits<double>::quiet_NaN();
    return t;
}

double TailShorteningMachine::kinematic_tail(const Eigen::Vector3d& tip) const noexcept {
    // The needle side is taut from the wound to the needle end: it grew by
    // as much as the needle's distance from the wound did, and so the tail
    // shrank by that. A needle side slacker than it looked at the start
    // draws less: the true tail is at least this (given the start's).
    const Eigen::Vector3d needle_now = tip + needle_offset_;
    const Eigen::Vector3d needle_then = pull_origin_ + needle_offset_;
    const double grown = (needle_now - estimate_.wound).norm() - (needle_then - estimate_.wound).norm();
    return pull_start_tail_ - grown;
}

double TailShorteningMachine::tail_since_first_location(const Eigen::Vector3d& tip) const noexcept {
    const double grown = (tip + first_needle_offset_ - first_wound_).norm() - (first_needle_ - first_wound_).norm();
    return first_tail_ - grown;
}

bool TailShorteningMachine::at_first_location_floor(const Eigen::Vector3d& tip) const noexcept {
    return have_wound_ && tail_since_first_location(tip) <= config_.target_tail_mm - config_.first_location_floor_mm;
}

void TailShorteningMachine::step_pull(const StepInputs& in) noexcept {
    if (!alive(in)) return;
    if (state_age_s(in.now) > config_.pull_timeout_s) {
        target_.mode = TargetMode::stand;
        abort("the pull did not reach the target in time", in.now);
        return;
    }
    const Eigen::Vector3d tip = in.arm.pose.position;
    estimate_.pulled_mm = (tip - pull_origin_).dot(pull_direction_);
    // The tail the arm's motion alone predicts.
    const double kinematic = kinematic_tail(tip);
    estimate_.kinematic_mm = kinematic;
    const double room = pull_room(tip, pull_direction_);
    target_.mode = TargetMode::move;
    target_.position = clamp_to_reach(tip + pull_direction_ * std::max(room, 0.0));
    if (room < 0.5) {
        target_.mode = TargetMode::stand;
        enter(State::settle, "the pull reached the edge of the arm's reach or the camera's view: stop and look", in.now);
        return;
    }
    // Never pull on where the arm's own motion says the tail is gone.
    if (kinematic <= config_.target_tail_mm - 5.0) {
        target_.mode = TargetMode::stand;
        enter(State::settle, "the arm's travel alone says the tail is at the target: stop and look", in.now);
        return;
    }
    // Nor where it says so counted from the first location: the motion's
    // tail above starts again at every localisation, and one on models
    // that ran long starts it high.
    if (at_first_location_floor(tip)) {
        target_.mode = TargetMode::stand;
        enter(State::settle, "the arm's travel since the wound was first located says the tail is below the target: stop and look", in.now);
        return;
    }
    const char* why = "";
    if (!take_model(in, why)) {
        if (*why) {
            target_.mode = TargetMode::stand;
            go_hold(why, in.now);
        } else if (skipped_outlier_ || outliers_in_row_ > 0) {
            target_.mode = TargetMode::stand; // no pull on a model left out, until a good one
        }
        return;
    }
    const TailFromWound t = measure_from_wound();
    if (t.distance_mm > config_.max_wound_distance_mm) {
        target_.mode = TargetMode::stand;
        disagreed("the model no longer passes the wound: re-localize", in.now);
        return;
    }
    if (have_needle_offset_ &&
        (samples_.point[0] - tip - needle_offset_).norm() > config_.max_needle_offset_change_mm) {
        target_.mode = TargetMode::stand;
        go_hold("the needle end no longer follows the arm (the needle slipped?)", in.now);
        return;
    }
    if (have_last_tail_ &&
        std::abs(t.tail_mm - last_tail_) > config_.max_tail_jump_mm + 2.0 * target_.speed_mm_s * config_.latency_s) {
        target_.mode = TargetMode::stand;
        if (outlier("the tail's length jumped", why); *why) go_hold(why, in.now);
        return;
    }
    outliers_in_row_ = 0;
    if (t.tail_mm - kinematic > config_.max_motion_disagreement_mm) {
        target_.mode = TargetMode::stand;
        disagreed("the model and the arm's motion disagree: re-localize", in.now);
        return;
    }
    if (t.tail_mm < kinematic - config_.max_short_of_motion_mm) {
        target_.mode = TargetMode::stand;
        ++motion_bounded_;
        disagreed("the model measures less tail than the arm's motion can have drawn: re-localize", in.now);
        return;
    }
    disagreements_in_row_ = 0;
    last_tail_ = t.tail_mm;
    have_last_tail_ = true;
    push_tail(t.tail_mm);
    const double to_go = estimate_.tail_mm - config_.target_tail_mm;
    const double cap = re_pulls_ > 0 ? config_.re_pull_speed_mm_s : config_.max_pull_speed_mm_s;
    target_.speed_mm_s = std::clamp(config_.pull_gain_per_s * to_go, config_.min_pull_speed_mm_s, cap);
    const double lead = config_.stop_lead_mm + target_.speed_mm_s * config_.latency_s;
    if (estimate_.tail_mm <= config_.target_tail_mm + lead) {
        target_.mode = TargetMode::stand;
        enter(State::settle, "the tail's running median reached the target: stop and look", in.now);
    }
}

void TailShorteningMachine::disagreed(const char* reason, hal::Timestamp now) noexcept {
    // The arm stands on this model. One model that misses the wound, or
    // whose tail the arm's motion contradicts, is the tracker's noise (a
    // fresh tracing that ran another route through a tangle): skipped, as
    // the outliers are. Several in a row say the wound or the tail is not
    // where the machine has it: re-localize.
    if (++disagreements_in_row_ <= config_.max_outliers_in_row) return;
    enter(State::localize, reason, now); // which counts afresh
}

void TailShorteningMachine::step_settle(const StepInputs& in) noexcept {
    target_.mode = TargetMode::stand;
    if (!alive(in)) return;
    if (state_age_s(in.now) >= config_.settle_s) enter(State::confirm, "the arm stood for the settle time", in.now);
}

void TailShorteningMachine::step_confirm(const StepInputs& in) noexcept {
    target_.mode = TargetMode::stand;
    if (!alive(in)) return;
    if (state_age_s(in.now) > config_.confirm_timeout_s) {
        abort("the tail could not be confirmed steadily in time", in.now);
        return;
    }
    const char* why = "";
    if (!take_model(in, why)) {
        if (*why) go_hold(why, in.now);
        return;
    }
    const TailFromWound t = measure_from_wound();
    if (t.distance_mm > config_.max_wound_distance_mm) {
        disagreed("the model no longer passes the wound: re-localize", in.now);
        return;
    }
    disagreements_in_row_ = 0;
    const double kinematic = kinematic_tail(in.arm.pose.position);
    estimate_.kinematic_mm = kinematic;
    if (t.tail_mm < kinematic - config_.max_short_of_motion_mm) {
        ++motion_bounded_;
        disagreed("the model measures less tail than the arm's motion can have drawn: re-localize", in.now);
        return;
    }
    disagreements_in_row_ = 0;
    const double tail = t.tail_mm;
    // The arm stands: a tail far from the pull's last estimate is measured
    // from the wrong point (another strand near the wound), not confirmed.
    if (std::abs(tail - estimate_.tail_mm) > config_.max_tail_jump_mm) return;
    const auto cap = static_cast<int>(window_tail_.size());
    window_tail_[static_cast<std::size_t>(window_count_ % cap)] = tail;
    ++window_count_;
    if (window_count_ < config_.confirm_models) return;
    const int n = config_.confirm_models;
    std::array<double, 16> ts{};
    for (int i = 0; i < n; ++i) ts[static_cast<std::size_t>(i)] = window_tail_[static_cast<std::size_t>((window_count_ - 1 - i) % cap)];
    const double med = median_of(ts, n);
    // Steady: all but one of the newest models within half the spread of
    // their median (one may be the tracker's noise, as in localize).
    int apart = 0;
    for (int i = 0; i < n; ++i) apart += std::abs(ts[static_cast<std::size_t>(i)] - med) > 0.5 * config_.max_tail_spread_mm ? 1 : 0;
    if (apart > 1) return; // not steady yet: slide on
    recent_count_ = 0;
    push_tail(med);
    last_tail_ = med;
    if (med <= config_.target_tail_mm + config_.done_tolerance_mm) {
        final_tail_mm_ = med;
        enter(State::done, med < config_.target_tail_mm - config_.done_tolerance_mm
                               ? "the tail is confirmed, shorter than the target"
                               : "the tail is confirmed at the target",
              in.now);
        return;
    }
    if (re_pulls_ >= config_.max_re_pulls) {
        abort("the tail is still long after the most pulls allowed", in.now);
        return;
    }
    if (at_first_location_floor(in.arm.pose.position)) {
        // The two measures disagree and no more may be pulled. Both within
        // the band around the target (the floor 6 mm below it, the models
        // at most floor_done_band_mm above): the task is done where it
        // stands; else the arm stands and the operator decides.
        if (med <= config_.target_tail_mm + config_.floor_done_band_mm) {
            final_tail_mm_ = med;
            enter(State::done, "the pull is at its floor (the arm's travel since the wound was first located) and the models put the tail within the band: done", in.now);
            return;
        }
        abort("the models say the tail is still long, but the arm's travel since the wound was first located says it is below the target: no more pulling",
              in.now);
        return;
    }
    if (pull_room(in.arm.pose.position, pull_direction_) < 2.0) {
        abort("the tail is still long and the pull has no room left in the arm's reach and the camera's view", in.now);
        return;
    }
    ++re_pulls_;
    pull_origin_ = in.arm.pose.position;
    pull_start_tail_ = med;
    target_.speed_mm_s = config_.re_pull_speed_mm_s;
    enter(State::pull, "the tail is confirmed still long: pull again, slower", in.now);
}

void TailShorteningMachine::step_hold(const StepInputs& in) noexcept {
    if (state_age_s(in.now) > config_.hold_timeout_s) {
        abort("the cause of the hold did not clear in time", in.now);
        return;
    }
    const bool arm_ok = arm_ready(in);
    target_.mode = arm_ok ? TargetMode::stand : TargetMode::none;
    const bool fresh = in.model && static_cast<double>(in.now.ns - in.model_capture.ns) * kNs <= config_.max_model_age_s;
    const char* why = "";
    bool ok = arm_ok && fresh && !in.camera_fault;
    if (ok && in.model_count != last_model_count_) {
        const bool took = take_model(in, why);
        ok = took || (skipped_outlier_ && !*why); // one outlier among good models does not keep the hold
        if (took) {
            push_length(samples_.length);
        }
        if (took && have_needle_offset_)
            ok = (samples_.point[0] - in.arm.pose.position - needle_offset_).norm() <= config_.max_needle_offset_change_mm;
    }
    if (!ok) {
        all_well_ = false;
        return;
    }
    if (!all_well_) {
        all_well_ = true;
        all_well_since_ = in.now;
        return;
    }
    if (static_cast<double>(in.now.ns - all_well_since_.ns) * kNs >= config_.hold_recover_s) {
        have_last_tail_ = false;
        enter(resume_to_, "the cause of the hold cleared", in.now);
    }
}

void TailShorteningMachine::step_paused(const StepInputs& in) noexcept {
    if (state_age_s(in.now) > config_.paused_timeout_s) abort("paused longer than allowed", in.now);
}

} // namespace sb::tail
