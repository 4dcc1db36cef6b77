#pragma once
// One simulated tail-shortening trial in lockstep (`suturebox run`): the
// control box's loop (control_box.hpp: fast group: link, command through
// the supervisor, supervise; perception group: the U-Net and the tracker,
// then the tail-shortening machine) on the simulated rig of a `trial`
// scene, the board composed here. The machine sees only the model, the
// arm's measured pose and the clock; the simulator's truth is read here,
// after each tick, for the outcome only.
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "control_box.hpp"
#include "detection_config.hpp"
#include "rig_config.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"
#include "suturebox/tracing/thread_tracer.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::op {
class OperatorConsole;
}

namespace sb::app {

struct TrialSetup {
    std::uint64_t seed = 1;
    int period_ms = 100;         ///< perception period
    int full_batches = 0;        ///< forwards of a full pass per activation (0: whole; -1: one image's)
    double max_seconds = 90.0;   ///< simulated time from the operator's start
    const RigConfig* rig = nullptr;
    const trace::TracerParams* tracer = nullptr;
    const track::TrackingParams* tracking = nullptr;
    const DetectorSettings* detector = nullptr;
    std::FILE* progress = nullptr; ///< a line per simulated second (null: none)
    std::FILE* run_log = nullptr;  ///< CSV, a row per perception cycle (null: none)
    /// --start: the operator's start given on the command line, at 0 s.
    /// Without it the start comes from `console`, or never.
    bool start_at_once = false;
    op::OperatorConsole* console = nullptr; ///< the operator's terminal (null: none)
    /// --run-marker found its marker in place (the last run did not end
    /// cleanly): the loop runs with the arm disabled and the machine idle,
    /// and neither `start_at_once` nor the console starts them.
    bool held = false;
    /// --record DIR: the frames the perception task grabbed, as a recorded
    /// sequence ("": none).
    std::string record_dir;
    /// Fault injection (tests, `--fault`): none, heartbeat (the arm's link
    /// goes silent mid-pull), camera-drop (a second of frames lost
    /// mid-pull), occlusion (no detections for a second mid-pull, as under
    /// the tool), needle-slip (the needle leaves the jaws mid-pull),
    /// perception-stall (the perception task stops running mid-pull).
    std::string fault = "none";
    /// Real time (--realtime): the loop's rate groups on their own threads
    /// on a wall clock, the simulated rig stepped by wall time on a world
    /// thread (WallTimeRig); the operator, the progress lines and the end
    /// on the calling thread. No run log, no recording, no fault injection.
    bool realtime = false;
};

/// The simulated world's part of a real-time run.
struct WorldFigures {
    std::uint64_t frames_exposed = 0;  ///< by the free-running camera
    double frame_period_ms = 0.0;
    std::int64_t max_lag_ns = 0;       ///< the world behind the clock, at its worst wake-up
    std::uint64_t late_wakeups = 0;    ///< more than 5 ms behind
    std::uint64_t wakeups = 0;
    std::vector<std::string> warnings; ///< the world thread's and the process's (mlockall)
};

struct TrialOutcome {
    std::uint64_t seed = 0;
    bool ran = false;            ///< the trial ran (false: set-up failed; `cause` says why)
    bool success = false;        ///< the machine finished and the true tail is within 1 cm of 3 cm
    bool over_pulled = false;    ///< the true tail went below 2 cm at some point
    bool held = false;           ///< the run was held (TrialSetup::held): no start was taken
    std::string final_state;
    std::string cause;           ///< failures: why (the machine's abort reason, or the miss)
    double true_tail_start_mm = 0.0;
    double true_tail_final_mm = 0.0;
    double true_tail_min_mm = 0.0;
    double estimated_tail_mm = 0.0; ///< the machine's confirmed (or last) estimate
    double time_s = 0.0;         ///< simulated, from the operator's start to done/aborted (or the limit)
    bool started = false;        ///< the operator's start was given
    std::string ended_because;   ///< what ended the run (done, the limit, the operator's quit, ...)
    double wall_s = 0.0;
    bool camera_moved = false;
    int re_pulls = 0;
    double true_needle_side_mm = 0.0; ///< at the start: the thread's length less the tail
    std::string safety_fault;    ///< the supervisor's latched fault ("none")
    std::string arm_state;       ///< the arm controller's own state at the end (DISABLED, ENABLED, ...)
    std::string safety_reaction; ///< the stop's reaction at the end ("none", "hold streamed", "controller hold", "disable")
    std::uint64_t holds_streamed = 0, hold_requests = 0, disable_requests = 0, heartbeats_withheld = 0;
    std::uint64_t frames = 0, models = 0, lost = 0, reinit = 0;
    std::uint64_t commands_sent = 0, commands_refused = 0, overruns = 0;
    std::vector<std::string> transitions; ///< "t_s from -> to: reason"
    // --record (not in the JSON: a trial's report is the same with or without it)
    std::uint64_t recorded_frames = 0;
    std::uint64_t recorded_dropped = 0; ///< good frames the ring had no room for
    std::uint64_t frames_grabbed_ok = 0; ///< the perception task's good grabs
    std::string record_error;           ///< "": the recording was written
    /// Heap allocations inside the loop's ticks (not in the JSON: they
    /// depend on the build; a sanitizer's has no allocation pool).
    std::uint64_t cycle_heap_allocations = 0;
    double first_allocating_tick_s = -1.0;
    /// Real time only (not in the JSON): what the loop and the world measured.
    std::optional<RealtimeFigures> realtime;
    std::optional<WorldFigures> world;
};

/// Runs one trial. Never throws; a set-up failure is reported in the outcome.
TrialOutcome run_trial(const TrialSetup& setup);

/// The outcome as one JSON object (one line).
std::string trial_json(const TrialOutcome& o);

} // namespace sb::app
