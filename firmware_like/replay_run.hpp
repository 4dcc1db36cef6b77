#pragma once
// `suturebox run --replay SEQ`: the control box's loop (control_box.hpp)
// over a recorded sequence, the board composed here: the recording behind
// StereoCamera (ReplayStereoCamera, its frames due at their recorded times
// on the lockstep clock), the dry-run arm behind RobotLink
// (DryRunRobotLink: it reports the pose it was last commanded and sends
// nothing anywhere). Perception and the tail-shortening machine run as on
// the rig; the arm's commands are computed, checked by the supervisor and
// logged, never sent. The recording holds no arm poses, so the machine's
// checks of the arm against the thread see an ideal follower: what a
// replay shows is what the box would have commanded, not what an arm did.
// Nothing of the simulator is linked into this path.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "detection_config.hpp"
#include "rig_config.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"
#include "suturebox/tracing/thread_tracer.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::op {
class OperatorConsole;
}

namespace sb::app {

/// The dry-run arm's reach (world frame, mm): a PSM's over the pad, as the
/// simulated trials have it. The supervisor refuses goals outside it.
Eigen::AlignedBox3d dry_run_reach();

/// The dry-run arm's start when --arm-start is not given (world, mm): over
/// the pad, on the robot's side, high enough to lift from.
Eigen::Vector3d default_dry_run_start();

struct ReplaySetup {
    std::string sequence;
    int period_ms = 0;         ///< perception period; 0: the recording's frame period
    int full_batches = 0; ///< as ControlBoxSettings::full_batches
    double max_seconds = 3600.0; ///< simulated time from the operator's start
    const RigConfig* rig = nullptr;
    const trace::TracerParams* tracer = nullptr;
    const track::TrackingParams* tracking = nullptr;
    const DetectorSettings* detector = nullptr;
    hal::Pose arm_start;       ///< the dry-run arm's pose before any command
    bool start_at_once = false;
    /// --run-marker found its marker in place: no start is taken (SessionSetup::held).
    bool held = false;
    op::OperatorConsole* console = nullptr;
    std::FILE* progress = nullptr;
    std::FILE* run_log = nullptr;      ///< CSV, a row per perception cycle
    std::FILE* commands_log = nullptr; ///< CSV, a row per command the dry-run arm was given
};

struct ReplayOutcome {
    bool ran = false;
    std::string error;           ///< set-up: why it did not run (names the file)
    std::string failure;         ///< the loop or a write failed mid-run
    std::string ended_because;
    bool started = false;
    bool held = false;           ///< no start was taken: the run marker was in place
    std::string arm_state;       ///< the dry-run arm's operating state at the end, as the loop last read it
    int period_ms = 0;
    std::size_t frames_in_recording = 0;
    std::size_t frames_replayed = 0;
    std::uint64_t corrupt_frames = 0;
    std::string corrupt_frame_why; ///< the last corrupt frame, naming its file
    std::uint64_t models = 0, lost = 0;
    std::string final_state;
    std::string safety_fault;
    std::uint64_t goals_sent = 0, holds_sent = 0, refused = 0;
    std::uint64_t servo_commands = 0;  ///< the dry-run arm's count of every servo_cp it took
    std::uint64_t servo_refused = 0;
    std::uint64_t heartbeats = 0;
    std::uint64_t transport_sends = 0; ///< messages that left the process for an arm: 0
    std::uint64_t commands_logged = 0;
    std::uint64_t journal_lost = 0;
    std::uint64_t cycle_heap_allocations = 0; ///< inside the loop's ticks
    double first_allocating_tick_s = -1.0;
    std::vector<std::string> transitions;
};

/// Runs the replay. Never throws; a set-up failure is in `error`.
ReplayOutcome run_replay(const ReplaySetup& setup);

} // namespace sb::app
