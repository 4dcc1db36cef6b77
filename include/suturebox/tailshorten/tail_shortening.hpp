#pragma once
// TailShorteningMachine: module 5, the suture tail-shortening task as a
// state machine (the paper's Module 5, with what a lab would add).
//
//   idle --start--> wait_arm --arm enabled, homed, pose fresh--> acquire
//   acquire --a fresh, plausible model--> lift
//   lift (the needle up along +z) --the taut needle side and a sharp angle
//        found on consecutive models, the angle point still while the
//        needle rises--> localize
//   localize (arm still) --the wound and the tail agreed on over several
//        models; a pull direction with room--> pull | confirm
//        --no wound found in time--> shift
//   shift (the needle sideways, across the camera's view, so that a tail
//        running along the needle side in the images parts from it; once
//        the wound was located, a swing about it)
//        --at its place--> lift (before the wound was located) | localize
//        (at most max_shifts times each)
//   pull (horizontally away from the wound, slower as the target nears)
//        --the tail's running median reaches the target plus the lead-->
//        settle --the arm still for settle time--> confirm
//   confirm (arm still) --median of several models, small spread-->
//        done (within tolerance) | pull (still long)
//   hold: the model missing, stale or implausible, the arm not ready; the
//        arm stands; back to localize once all is well for a while,
//        aborted after the hold timeout
//   paused (the operator) --resume--> localize (or where it was before lift)
//   aborted / done: terminal, the arm stands; reset --> idle
//
// Every state has an entry condition, an exit condition and a timeout;
// every transition is logged with its time and reason. The machine never
// moves the arm without a fresh measured pose and a fresh, plausible model
// (after acquire); what it moves is a target for the fast group, whose
// commands go through the SafetySupervisor. A latched safe stop aborts it.
//
// It reads only what a rig has: the tracker's model (with its capture
// time), the arm's measured pose and state, the clock, the operator. It
// knows nothing of the simulator. Allocation-free after construction;
// step() is bounded (a fixed number of model samples).
#include <array>
#include <cstdint>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/hal/robot_link.hpp"
#include "suturebox/tailshorten/thread_geometry.hpp"

namespace sb::tail {

enum class State : std::uint8_t { idle, wait_arm, acquire, lift, localize, shift, pull, settle, confirm, hold, paused, done, aborted };
const char* to_string(State s) noexcept;
inline constexpr int kStateCount = 13;

enum class OperatorCommand : std::uint8_t { none, start, pause, resume, stop, reset };
const char* to_string(OperatorCommand c) noexcept;

struct TailShorteningConfig {
    double target_tail_mm = 30.0;
    /// Success as the machine sees it: the confirmed tail within this of the target.
    double done_tolerance_mm = 2.0;
    /// The pull stops this far above the target plus speed x latency (the model lags the arm).
    double stop_lead_mm = 0.0;
    double latency_s = 0.3;
    double lift_speed_mm_s = 10.0;
    double max_lift_mm = 110.0;
    double max_tail_end_motion_mm = 8.0; ///< the tail's far end moved this much while lifting: taut, stop
    double tail_end_settle_rise_mm = 2.0; ///< below this rise the tail's end cannot have moved: its start is re-taken
    double max_pull_speed_mm_s = 12.0;
    double min_pull_speed_mm_s = 2.0;
    double pull_gain_per_s = 0.35;       ///< pull speed per mm of tail still to go
    double re_pull_speed_mm_s = 3.0;     ///< a second pull after confirm found the tail long
    int max_re_pulls = 4;
    /// Model checks.
    double max_model_age_s = 0.6;        ///< a model older than this (capture time) is stale
    double max_length_change = 0.12;     ///< of the reference length (plus 15 mm), while pulling and confirming
    double max_tail_jump_mm = 12.0;      ///< between consecutive models (plus twice the pull's travel)
    double max_wound_distance_mm = 6.0;  ///< the model must pass this close to the located wound
    double max_needle_offset_change_mm = 12.0; ///< the needle end follows the arm tip
    double max_motion_disagreement_mm = 15.0;  ///< a model's tail longer than the arm's motion says by this: re-localize
    /// A model's tail shorter than the arm's motion allows by more than
    /// this (the motion's tail is a lower bound while the needle side is
    /// taut, given the located tail) is measured from the wrong place, or
    /// the located tail was: skipped as a disagreement (several in a row
    /// re-localize), never taken.
    double max_short_of_motion_mm = 6.0;
    /// The pull's floor: no pull once the arm's travel since the wound was
    /// first located says the tail is this much below the target (the
    /// first located tail less what the needle side grew since; it is
    /// never re-anchored, where the motion's tail above is at every
    /// localisation). A re-localisation on models that run long can
    /// re-anchor that one high, and the pull then follows them through
    /// the target (seed 19093 went to 17.7 mm); the first located tail
    /// was within 3 mm of the true one in 35 of 40 trials' run logs.
    double first_location_floor_mm = 6.0;
    /// At the floor, a confirmed tail at most this far above the target is
    /// done (the models and the motion put it within the band between
    /// them); a longer one aborts, the arm standing.
    double floor_done_band_mm = 10.0;
    /// A located tail shorter than the thread's length (its models' at
    /// acquire) less the taut needle side by more than this is refused.
    double max_tail_deficit_mm = 25.0;
    /// Implausible models (length or tail jumped) skipped in a row, the arm
    /// standing, before the machine holds.
    int max_outliers_in_row = 6;
    /// Decisions over several models.
    int localize_models = 5;             ///< of which one may lie apart from the others' median
    double max_length_spread_mm = 15.0;  ///< the newest models' lengths agree this well (acquire, localize)
    double max_wound_spread_mm = 3.0;
    int confirm_models = 5;
    double max_tail_spread_mm = 3.0;
    int pull_median_models = 3;
    /// The lift's taut test: of the newest taut_window fixes, the older
    /// and the newer half's median angle points moved at most
    /// max_taut_wound_motion_per_mm per millimetre the needle rose between
    /// the halves (their median heights), that rise at least
    /// taut_min_rise_mm. Where hanging thread meets the pad the angle moves
    /// too, at about half a millimetre or more per millimetre of lift (over
    /// 5 mm, with single fixes, it looked still); the wound does not.
    int taut_window = 12;                ///< even, at most 16
    double max_taut_wound_motion_per_mm = 0.3;
    double max_taut_wound_motion_mm = 2.0; ///< a point of the model this still is not moving (the tail's end)
    int max_taut_misses = 3;             ///< localisations that may miss in localize before lifting on
    double taut_min_rise_mm = 5.0;
    double surface_band_mm = 3.0;        ///< thread this close above the skin lies on it (the lift's guard)
    double lift_stop_margin_mm = 6.0;    ///< the lift stops when the median tail past the angle is within this of the target
    double max_lift_after_taut_mm = 14.0; ///< lifting on after the needle side was seen taut pulls the tail
    /// Interactive perception when the lifted thread shows no wound: seen
    /// from the camera the tail may run back from the wound along the
    /// needle side, and the strands' images mix (the model then lies on
    /// both masks at the wrong depth, and has no sharp angle). The needle
    /// moves sideways across the camera's view, away from the tail's end,
    /// and the wound is looked for again; the second time to the other
    /// side of where it stood. A horizontal move of s at a height h over the
    /// wound draws at most sqrt(h^2 + s^2) - h of tail (3 mm for 20 mm at 60 mm).
    double shift_mm = 20.0;
    double shift_speed_mm_s = 10.0;
    int max_shifts = 2; ///< straight shifts before the wound is located, and swings about it after
    double max_lift_after_shift_mm = 8.0; ///< the lift after a shift, once the needle side was seen taut
    double settle_s = 0.8;
    double max_arm_pose_age_s = 0.05;
    /// State timeouts (s).
    double wait_arm_timeout_s = 10.0;
    double acquire_timeout_s = 8.0;
    double lift_timeout_s = 15.0;
    double localize_timeout_s = 5.0;
    double shift_timeout_s = 10.0;
    double pull_timeout_s = 40.0;
    double confirm_timeout_s = 5.0;
    double hold_timeout_s = 6.0;
    double hold_recover_s = 0.5;         ///< all well this long before leaving hold
    double paused_timeout_s = 600.0;
    /// The arm's reach (world frame, the link's units) less a margin.
    Eigen::AlignedBox3d workspace{Eigen::Vector3d(-1e9, -1e9, -1e9), Eigen::Vector3d(1e9, 1e9, 1e9)};
    double workspace_margin_mm = 3.0;
    /// Where the needle end may go: the part of the world both cameras see
    /// well (the pull keeps the thread in view); the rig's configuration.
    Eigen::AlignedBox3d needle_region{Eigen::Vector3d(-1e9, -1e9, -1e9), Eigen::Vector3d(1e9, 1e9, 1e9)};
    Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
    LocalizeParams localize{};
};

/// What the machine tells the fast group.
enum class TargetMode : std::uint8_t {
    none,  ///< send nothing (before the arm is ready)
    stand, ///< keep the arm where it was last commanded
    move,  ///< move the tip towards `position` at `speed`
};

struct ArmTarget {
    TargetMode mode = TargetMode::none;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    double speed_mm_s = 0.0;
};

/// The arm as the fast group last saw it.
struct ArmView {
    bool valid = false; ///< any pose reported yet
    hal::OperatingState state = hal::OperatingState::disabled;
    bool homed = false;
    bool busy = false;
    hal::Pose pose{};
    hal::Timestamp measured_at{};
};

/// One step's inputs: only what a rig has.
struct StepInputs {
    hal::Timestamp now{};
    /// The newest model and its capture time; null when perception has none.
    const recon::ThreadCurve3d* model = nullptr;
    hal::Timestamp model_capture{};
    std::uint64_t model_count = 0; ///< models delivered so far: a new model when it grew
    ArmView arm{};
    bool safety_stopped = false;
    bool camera_fault = false;     ///< the camera reports frames failing
    OperatorCommand command = OperatorCommand::none;
};

struct Transition {
    hal::Timestamp at{};
    State from = State::idle;
    State to = State::idle;
    const char* reason = ""; ///< a static string
    double tail_mm = 0.0;    ///< the tail estimate then (NaN: none)
};

inline constexpr int kTransitionLogCapacity = 128;

/// The machine's view of the tail, for progress and the run log.
struct TailEstimate {
    bool valid = false;
    double tail_mm = 0.0;     ///< the running median
    double last_mm = 0.0;     ///< of the last model
    double pulled_mm = 0.0;   ///< the arm's travel along the pull direction
    /// The tail the arm's motion says since the wound was located (the
    /// located tail less what the needle side grew); NaN before.
    double kinematic_mm = std::numeric_limits<double>::quiet_NaN();
    /// The tail the newest model measures from the located wound, taken
    /// or skipped (NaN: it misses the wound, or none was measured yet), for
    /// the run log.
    double model_mm = std::numeric_limits<double>::quiet_NaN();
    /// The newest model's length lying on the skin (within
    /// surface_band_mm above the surface found at acquire): the tail and
    /// whatever of the needle side lies there; NaN before acquire.
    double on_surface_mm = std::numeric_limits<double>::quiet_NaN();
    Eigen::Vector3d wound = Eigen::Vector3d::Zero();
};

class TailShorteningMachine {
public:
    explicit TailShorteningMachine(const TailShorteningConfig& config) noexcept;

    /// One step: at the perception rate, after perception. Bounded, no heap.
    const ArmTarget& step(const StepInputs& in) noexcept;

    State state() const noexcept { return state_; }
    const ArmTarget& target() const noexcept { return target_; }
    const TailEstimate& estimate() const noexcept { return estimate_; }
    /// Why it is aborted (or "" ), a static string.
    const char* abort_reason() const noexcept { return abort_reason_; }
    /// The confirmed tail at done.
    double final_tail_mm() const noexcept { return final_tail_mm_; }
    int re_pulls() const noexcept { return re_pulls_; }
    /// Models skipped for measuring less tail than the arm's motion allows.
    int motion_bounded() const noexcept { return motion_bounded_; }
    /// Why the last localisation found no wound ("" when it did), for the run log.
    const char* localize_note() const noexcept { return last_fix_.found ? "" : last_fix_.why; }
    /// The last localisation (found or not), for the run log.
    const WoundFix& last_fix() const noexcept { return last_fix_; }
    hal::Timestamp started_at() const noexcept { return started_at_; }
    hal::Timestamp finished_at() const noexcept { return finished_at_; }

    /// Transitions, oldest first; at most kTransitionLogCapacity are kept
    /// (the newest), transitions_total() counts all.
    int transition_count() const noexcept;
    const Transition& transition(int i) const noexcept;
    std::uint64_t transitions_total() const noexcept { return transitions_total_; }

    const TailShorteningConfig& config() const noexcept { return config_; }

private:
    void enter(State to, const char* reason, hal::Timestamp now) noexcept;
    void abort(const char* reason, hal::Timestamp now) noexcept;
    void go_hold(const char* reason, hal::Timestamp now) noexcept;
    double state_age_s(hal::Timestamp now) const noexcept;
    bool arm_ready(const StepInputs& in) const noexcept;
    /// What every state that may move the arm checks first: the arm ready,
    /// a fresh model, the camera well. False: it went to hold.
    bool alive(const StepInputs& in) noexcept;
    /// The model's checks; on a new, fresh, plausible model fills samples_ and returns true.
    bool take_model(const StepInputs& in, const char*& why) noexcept;
    Eigen::Vector3d clamp_to_reach(const Eigen::Vector3d& p) const noexcept;
    /// Room along unit horizontal `d` from `from` before the reach's edge.
    double room_along(const Eigen::Vector3d& from, const Eigen::Vector3d& d) const noexcept;
    /// The pull's room along `d`: the tip in the reach, the needle end in its region.
    double pull_room(const Eigen::Vector3d& tip, const Eigen::Vector3d& d) const noexcept;
    double median_recent(int n) const noexcept;
    /// max - min of the newest n model lengths.
    double spread_of_lengths(int n) const noexcept;
    void push_length(double length) noexcept;
    /// The model's length with both ends of a segment within surface_band_mm above `surface_z`.
    double length_on_surface(double surface_z) const noexcept;
    /// An implausible model: skipped (why = "") unless too many came in a row (why = reason).
    bool outlier(const char* reason, const char*& why) noexcept;
    /// The median of the newest n model lengths.
    double median_of_lengths(int n) const noexcept;
    void push_tail(double tail) noexcept;
    void start_pull(const StepInputs& in, double speed_cap) noexcept;
    /// The tail the arm's motion says, the needle's tip at `tip` (see kinematic_mm).
    double kinematic_tail(const Eigen::Vector3d& tip) const noexcept;
    /// The tail the arm's motion says since the wound was first located,
    /// never re-anchored (see first_location_floor_mm).
    double tail_since_first_location(const Eigen::Vector3d& tip) const noexcept;
    /// The pull's floor is reached (see first_location_floor_mm).
    bool at_first_location_floor(const Eigen::Vector3d& tip) const noexcept;
    /// The tail of the current samples from the located wound (as
    /// tail_from_wound, passing within max_wound_distance_mm); records it
    /// in estimate_.model_mm for the run log.
    TailFromWound measure_from_wound() noexcept;
    /// A model off the wound or against the arm's motion: skipped, the arm
    /// standing; too many in a row send the machine to localize.
    void disagreed(const char* reason, hal::Timestamp now) noexcept;
    /// The wound and the tail are agreed on: to confirm, or to pull (a direction with room).
    void found_wound(const StepInputs& in, const Eigen::Vector3d& wound, double tail, int wound_index) noexcept;
    /// Localize found no wound in time: moves the needle sideways (shift);
    /// false when the shifts are used up or there is no room for one.
    bool begin_shift(const StepInputs& in) noexcept;

    void step_wait_arm(const StepInputs& in) noexcept;
    void step_acquire(const StepInputs& in) noexcept;
    void step_lift(const StepInputs& in) noexcept;
    void step_localize(const StepInputs& in) noexcept;
    void step_shift(const StepInputs& in) noexcept;
    void step_pull(const StepInputs& in) noexcept;
    void step_settle(const StepInputs& in) noexcept;
    void step_confirm(const StepInputs& in) noexcept;
    void step_hold(const StepInputs& in) noexcept;
    void step_paused(const StepInputs& in) noexcept;

    TailShorteningConfig config_;
    State state_ = State::idle;
    State resume_to_ = State::idle; ///< where hold/pause go back to
    hal::Timestamp entered_{};
    hal::Timestamp started_at_{};
    hal::Timestamp finished_at_{};
    ArmTarget target_{};
    TailEstimate estimate_{};
    const char* abort_reason_ = "";
    WoundFix last_fix_{};
    double final_tail_mm_ = 0.0;

    ModelSamples samples_{};
    std::uint64_t last_model_count_ = 0;
    double reference_length_ = 0.0;
    double acquire_length_ = 0.0; ///< the slack thread's model length at acquire (the median of the lengths' ring, wait_arm's models in it)
    bool have_reference_ = false;
    double last_tail_ = 0.0;
    bool have_last_tail_ = false;
    bool skipped_outlier_ = false;     ///< the last take_model() left an implausible model out
    int outliers_in_row_ = 0;
    int disagreements_in_row_ = 0; ///< pull and confirm: models off the wound or against the arm's motion, in a row

    // acquire
    std::array<double, 8> lengths_{};
    int length_count_ = 0;
    // lift
    Eigen::Vector3d lift_start_ = Eigen::Vector3d::Zero();
    std::array<Eigen::Vector3d, 16> taut_wound_{}; ///< the lift's fixes (a ring): the angle point,
    std::array<double, 16> taut_needle_z_{};       ///< the needle end's height then,
    std::array<double, 16> taut_tail_{};           ///< and the tail past the angle
    int taut_count_ = 0;
    double surface_z_ = 0.0;                       ///< the highest surface the thread lay on at the lift's start (the skin)
    std::array<double, 3> on_surface_{};           ///< the thread's length on it, newest first
    int on_surface_count_ = 0;
    int localize_misses_ = 0;
    // shift
    int shifts_ = 0;
    Eigen::Vector3d shift_origin_ = Eigen::Vector3d::Zero(); ///< the arm tip before the first shift
    Eigen::Vector3d shift_direction_ = Eigen::Vector3d::Zero(); ///< of the first shift (horizontal, unit)
    Eigen::Vector3d shift_radius_ = Eigen::Vector3d::Zero(); ///< a swing's: the needle end from the wound, horizontal
    double shift_sign_ = 1.0; ///< the side of the last shift along shift_direction_
    bool shift_swing_ = false; ///< the shifts swing about the located wound (else they move straight)
    Eigen::Vector3d shift_target_ = Eigen::Vector3d::Zero();
    bool ever_taut_ = false;
    Eigen::Vector3d tail_end_start_ = Eigen::Vector3d::Zero();
    std::array<double, 3> tail_end_moved_{};
    int tail_end_count_ = 0;
    double taut_lift_z_ = 0.0;
    double lift_after_taut_mm_ = 0.0; ///< the lift's bound past taut_lift_z_ (max_lift_after_taut_mm, or after a shift max_lift_after_shift_mm)
    // localize / confirm: the decision window
    std::array<double, 16> window_tail_{};
    std::array<Eigen::Vector3d, 16> window_wound_{};
    int window_count_ = 0;
    // pull
    Eigen::Vector3d pull_direction_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d pull_origin_ = Eigen::Vector3d::Zero(); ///< the arm tip where the pull began
    double pull_start_tail_ = 0.0;
    Eigen::Vector3d needle_offset_ = Eigen::Vector3d::Zero(); ///< needle end - arm tip at localize
    bool have_needle_offset_ = false;
    bool have_wound_ = false;
    // the first location, for the pull's floor
    double first_tail_ = 0.0;
    Eigen::Vector3d first_wound_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d first_needle_ = Eigen::Vector3d::Zero(); ///< the needle end then
    Eigen::Vector3d first_needle_offset_ = Eigen::Vector3d::Zero(); ///< needle end - arm tip then
    bool have_pull_direction_ = false;
    bool pull_along_line_ = false; ///< the pull runs along the taut needle side (else horizontally)
    std::array<double, 8> recent_tail_{};
    int recent_count_ = 0;
    int re_pulls_ = 0;
    int motion_bounded_ = 0;
    hal::Timestamp all_well_since_{};
    bool all_well_ = false;

    std::array<Transition, kTransitionLogCapacity> log_{};
    std::uint64_t transitions_total_ = 0;
};

} // namespace sb::tail
