#pragma once
// The control box's loop, composed once for every board (`suturebox run`):
//
//   fast group (1 ms):        LinkTask -> CommandTask (ArmFollower) -> SuperviseTask
//   perception group (P ms):  PerceptionTask -> TailShorteningTask
//
// with the SafetySupervisor, the schedule table and the fixed-rate loop,
// run either in lockstep (tick(): one thread, the board's LockstepClock) or
// in real time (start()/stop(): a thread per rate group on a thread-safe
// clock). A board hands it what it has: a clock, a StereoCamera,
// a RobotLink, a SafetyWatchdog, the rectified stereo geometry of the
// camera and its pose in the arm's frame, the arm's reach. The simulated
// rig (trial_run.cpp) and a recorded sequence with the dry-run arm
// (replay_run.cpp) are such boards; nothing here knows which one runs, and
// nothing here includes the simulator.
//
// run_session() is the lockstep driver every board shares: one tick at a
// time, the operator's commands between ticks (never before an explicit
// start: a --start on the command line, or the operator's console; never at
// all in a held run), the recorded frames written between ticks, the
// progress lines and the run log. run_realtime_session() drives the same
// box in real time: the loop's threads run on their own and the calling
// thread handles the operator, the progress lines and the end, with the
// same code for each, reading the machine only through the status the
// perception group publishes (MachineStatus).
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "detection_config.hpp"
#include "detector_run.hpp"
#include "rig_config.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/robot_link.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/hal/watchdog.hpp"
#include "suturebox/perception/perception_task.hpp"
#include "suturebox/runtime/fast_group.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/runtime/realtime.hpp"
#include "suturebox/runtime/safety_supervisor.hpp"
#include "suturebox/tailshorten/tail_shortening_task.hpp"
#include "suturebox/tracing/thread_tracer.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::op {
class OperatorConsole;
}

namespace sb::app {

inline constexpr std::int64_t kTickNs = 1'000'000;
/// How long real time measures the fast group's wake-up latency before the
/// loop starts (rt::measure_wakeup_latency; the arm is enabled only if it
/// fits the checkpoint window, which real time sizes from the arm's own
/// watchdog: rt::realtime_checkpoint_window_ns, docs/runtime.md).
inline constexpr std::int64_t kWakeupCalibrationNs = 1'000'000'000;
/// The perception timeout for real time on the 2-core development VM: a
/// full-frame pass with its 3D tracing (the first activation, and any
/// re-initialisation) takes 360-560 ms of wall time there (every real-time
/// trial's first activation), so the default 500 ms trips on the first
/// re-initialisation (seed 12002 stopped 1.1 s in: the pass right after the
/// first one took 550 ms). 1 s is the longest pass measured with a period and
/// some load to spare. The machine's own hold on a model older than 0.6 s
/// (TailShorteningConfig::max_model_age_s) still stops the pull before it.
inline constexpr std::int64_t kSlowComputerPerceptionTimeoutNs = 1'000'000'000;
/// The rate groups' SCHED_FIFO priorities in real time (the simulated
/// world's thread runs between them, at kFastGroupPriority - 10).
inline constexpr int kFastGroupPriority = 80;
inline constexpr int kPerceptionGroupPriority = 20;

/// What a board gives the control box. Everything must outlive it.
struct Board {
    /// The loop's time: the LockstepClock below, or in real time a
    /// thread-safe clock (OffsetMonotonicClock).
    hal::Clock* clock = nullptr;
    /// The same clock when the board runs in lockstep (tick()); null in real time.
    hal::LockstepClock* lockstep = nullptr;
    hal::StereoCamera* camera = nullptr;
    hal::RobotLink* link = nullptr;
    hal::SafetyWatchdog* watchdog = nullptr;
    std::optional<RectifiedStereo> stereo; ///< of the camera's rectified images
    int width = 0, height = 0;
    Eigen::Isometry3d T_world_left = Eigen::Isometry3d::Identity(); ///< the left rectified camera in the arm's frame
    Eigen::AlignedBox3d workspace;        ///< the arm's reach (world, mm): the supervisor's and the machine's
    /// Where the camera sees the needle well enough to keep the needle side
    /// in view (world, mm), for the pull's direction.
    Eigen::AlignedBox3d needle_region;
};

struct ControlBoxSettings {
    int period_ms = 100;       ///< perception period
    /// The supervisor's window for the fast cycle's checkpoints after the
    /// cycle's deadline (SafetyLimits::checkpoint_window_ns): the rig's
    /// PREEMPT_RT computer keeps the default; a computer whose measured
    /// worst wake-up latency is longer needs a longer one (real time: rt::realtime_checkpoint_window_ns).
    std::int64_t checkpoint_window_ns = rt::SafetyLimits{}.checkpoint_window_ns;
    /// The supervisor's perception timeout (SafetyLimits::perception_timeout_ns):
    /// longer than the longest activation that delivers a model on this
    /// computer (kSlowComputerPerceptionTimeoutNs).
    std::int64_t perception_timeout_ns = rt::SafetyLimits{}.perception_timeout_ns;
    /// Forwards of a full pass per activation; 0 (default): the whole pass
    /// in the activation that grabbed the frame (longer than the period
    /// here); -1: one image's, so it spreads over two activations.
    int full_batches = 0;
    const RigConfig* rig = nullptr;
    const trace::TracerParams* tracer = nullptr;
    const track::TrackingParams* tracking = nullptr;
    const DetectorSettings* detector = nullptr;
};

/// The region the rig's camera sees the needle well in (world frame, mm):
/// the camera over the pad, the robot on the +y side.
Eigen::AlignedBox3d default_needle_region();

/// The perception task's newest model, for the machine.
class PerceptionFeed final : public tail::ModelFeed {
public:
    explicit PerceptionFeed(const perception::PerceptionTask& p) noexcept : p_(p) {}
    const recon::ThreadCurve3d* latest(hal::Timestamp& capture, std::uint64_t& count) const noexcept override;
    bool blind_ = false; ///< fault injection: the model withheld (occluded)

private:
    const perception::PerceptionTask& p_;
};

/// A task that can be stalled (fault injection: a perception stall).
class StallableTask final : public rt::Task {
public:
    explicit StallableTask(rt::Task& inner) noexcept : inner_(inner) {}
    Status run(const rt::CycleContext& c) noexcept override { return stalled_ ? Status{} : inner_.run(c); }
    bool stalled_ = false;

private:
    rt::Task& inner_;
};

/// What the session drivers know of the machine: read directly between
/// lockstep ticks; in real time published by the perception group after
/// each step of the machine (a LatestValue), so the driver's thread never
/// reads the machine while the loop's threads run.
struct MachineStatus {
    tail::State state = tail::State::idle;
    bool estimate_valid = false;
    double tail_mm = 0.0;
    double pulled_mm = 0.0;
    std::int64_t finished_at_ns = 0;       ///< the machine's finished_at()
    std::uint64_t activations = 0;         ///< of the perception task
    std::uint64_t models_delivered = 0;
    std::uint64_t perception_slips = 0;    ///< of the perception group
    std::uint64_t published = 0;           ///< machine steps published so far (0: none yet)
};

/// The tail-shortening task, then the machine's status published: the
/// table's "tailshorten" slot (the same in lockstep and in real time).
class ControlBox;
class StatusPublishingTask final : public rt::Task {
public:
    StatusPublishingTask(rt::Task& inner, const ControlBox& box) noexcept : inner_(inner), box_(box) {}
    Status run(const rt::CycleContext& c) noexcept override;
    /// The newest published status; false: none yet.
    bool latest(MachineStatus& out) const noexcept { return status_.read(out); }

private:
    rt::Task& inner_;
    const ControlBox& box_;
    std::uint64_t published_ = 0;
    rt::LatestValue<MachineStatus> status_;
};

/// The loop and its tasks, composed at start-up (allocates); tick() does not touch the heap.
class ControlBox {
public:
    /// Errors in `why`.
    static std::unique_ptr<ControlBox> create(const Board& board, const ControlBoxSettings& settings, std::string& why);

    /// One 1 ms tick of the loop in lockstep (the board's LockstepClock).
    Status tick() noexcept { return loop_->run_lockstep(*board_.lockstep, 1); }
    /// Real time: a thread per rate group on the board's clock (start-up
    /// code); stop() joins them. Read machine(), the loop's and the
    /// perception task's statistics only after stop().
    Status start() { return loop_->start(*board_.clock); }
    void stop() { loop_->stop(); }

    /// The machine's status now (the loop's thread, or between lockstep ticks).
    MachineStatus status_now() const noexcept;
    /// The newest status the perception group published (any thread); false: none yet.
    bool published_status(MachineStatus& out) const noexcept { return status_task_->latest(out); }

    const Board& board() const noexcept { return board_; }
    rt::SafetySupervisor& supervisor() noexcept { return *supervisor_; }
    const rt::FastGroupContext& fast() const noexcept { return fast_; }
    const tail::ArmFollower& follower() const noexcept { return *follower_; }
    perception::PerceptionTask& perception() noexcept { return *perception_; }
    PerceptionFeed& feed() noexcept { return *feed_; }
    StallableTask& perception_slot() noexcept { return *perception_slot_; }
    tail::TailShorteningMachine& machine() noexcept { return *machine_; }
    tail::TailShorteningTask& task() noexcept { return *task_; }
    rt::FixedRateLoop& loop() noexcept { return *loop_; }
    int period_ms() const noexcept { return period_ms_; }

private:
    ControlBox() = default;
    Board board_;
    int period_ms_ = 100;
    DetectorRun detector_;
    std::unique_ptr<track::ThreadTracker> tracker_;
    std::unique_ptr<rt::SafetySupervisor> supervisor_;
    rt::FastGroupContext fast_{};
    tail::TaskSlots slots_;
    std::unique_ptr<tail::ArmFollower> follower_;
    std::unique_ptr<rt::LinkTask> link_task_;
    std::unique_ptr<rt::CommandTask> command_task_;
    std::unique_ptr<rt::SuperviseTask> supervise_task_;
    std::unique_ptr<perception::PerceptionTask> perception_;
    std::unique_ptr<StallableTask> perception_slot_;
    std::unique_ptr<PerceptionFeed> feed_;
    std::unique_ptr<tail::TailShorteningMachine> machine_;
    std::unique_ptr<tail::TailShorteningTask> task_;
    std::unique_ptr<StatusPublishingTask> status_task_;
    rt::RateGroupSpec groups_[2]{};
    rt::TaskSpec tasks_[5]{};
    std::unique_ptr<rt::FixedRateLoop> loop_;
};

/// What only a board knows, for the run log (the simulator's truth; NaN
/// where a board has none).
struct BoardTruth {
    double true_tail_mm = std::nan("");
    double true_length_mm = std::nan("");
    double model_err_mean_mm = std::nan("");
    double model_err_max_mm = std::nan("");
    double truth_covered = std::nan("");
    double fix_to_true_wound_mm = std::nan("");
    double true_needle_side_taut = std::nan("");
};

/// A board's part of the session: called by run_session between ticks; by
/// run_realtime_session once per poll of its thread, with the loop and the
/// world running on theirs (so a real-time board's hooks take its locks).
class SessionHooks {
public:
    virtual ~SessionHooks() = default;
    /// Before tick `k` at `t` (the simulated world advanced to it, faults
    /// injected). False: the session stops, `why` says why.
    virtual bool before_tick(std::uint64_t k, hal::Timestamp t, std::string& why) = 0;
    /// After the tick (the outcome's bookkeeping).
    virtual void after_tick(hal::Timestamp t) = 0;
    /// Whether the arm is enabled as far as the link last saw (before the
    /// operator's start enables it). nullopt: the fast group's own view,
    /// read between lockstep ticks.
    virtual std::optional<bool> arm_enabled() { return std::nullopt; }
    /// The board's truth for a run log row (`model`: the newest model's
    /// samples, null when there is none).
    virtual BoardTruth truth(const tail::ModelSamples* model) = 0;
    /// The board has nothing more to give (the recording ended): `why` says so.
    virtual bool exhausted(std::string& why) = 0;
};

/// Frames to write between ticks (--record): what the recording camera's
/// ring holds goes to a recorded sequence.
class SessionRecording {
public:
    virtual ~SessionRecording() = default;
    /// Writes every frame waiting; false: a write failed (`why`), and nothing more is written.
    virtual bool drain(std::string& why) = 0;
};

/// How a session is driven.
struct SessionSetup {
    double max_seconds = 90.0;  ///< simulated time from the operator's start
    bool start_at_once = false; ///< --start: the operator started the task on the command line
    /// The run is held (its run marker was in place: the last run did not
    /// end cleanly, run_marker.hpp): no start reaches the machine, whatever
    /// `start_at_once` or the console says, so the arm is never enabled and
    /// no servo command is sent. The console's other commands are refused
    /// too, but a quit; the session ends at the limit, the quit, or the end
    /// of the operator's input.
    bool held = false;
    op::OperatorConsole* console = nullptr; ///< the operator's terminal (null: none)
    SessionRecording* recording = nullptr;  ///< null: none
    std::FILE* progress = nullptr; ///< a line per simulated second and at every state change (null: none)
    std::FILE* run_log = nullptr;  ///< CSV, a row per perception cycle (null: none)
};

/// How a session ended.
struct SessionEnd {
    std::string failure;       ///< a board, loop or recording failure that ended it ("": none)
    std::string ended_because; ///< what ended it, for the summary
    bool started = false;      ///< the operator's start was given
    bool operator_quit = false;
    hal::Timestamp loop_start{};
    /// Heap allocations inside the loop's ticks, any thread (the process's
    /// counter, sb::alloc_counter; OpenCV's forwards are served by the pool
    /// and not counted), and the first tick that made one (-1: none).
    std::uint64_t cycle_heap_allocations = 0;
    std::int64_t first_allocating_tick_ns = -1;
    std::string record_error;  ///< the recording's first write error ("": none); the run went on
};

/// Runs the loop until the machine is done or aborted (and 0.5 s more, so
/// the arm stands on its last command), the limit, the board's end, or the
/// operator's quit. See docs/runtime.md for the operator's commands.
SessionEnd run_session(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup);

/// How a real-time session is driven, beyond SessionSetup.
struct RealtimeSetup {
    std::int64_t poll_ns = 20'000'000; ///< the driver's period: operator, progress, end
};

/// What a real-time session measured (read after the loop's threads stopped).
struct RealtimeFigures {
    double wall_s = 0.0;                     ///< the loop's threads ran this long
    std::uint64_t perception_activations = 0, perception_slips = 0;
    rt::TimingStats perception_duration;     ///< the perception group's activations
    std::uint64_t models_delivered = 0;
    /// Models delivered per second between the first model and the end of
    /// the task (done/aborted, or the end of the run); NaN without two models.
    double models_per_s_tracking = std::nan("");
    std::uint64_t fast_activations = 0, fast_slips = 0;
    rt::TimingStats fast_wake_latency;
    rt::TimingStats fast_duration;
    struct TaskFigures {
        std::string name;
        std::uint64_t runs = 0, overruns = 0;
        std::int64_t budget_ns = 0, max_ns = 0;
    };
    std::vector<TaskFigures> tasks;
    std::vector<std::string> warnings;       ///< the loop's (SCHED_FIFO, affinity)
    rt::WakeupCalibration calibration;       ///< the start-up measurement
    std::int64_t checkpoint_window_ns = 0;   ///< the window it ran with
    std::int64_t arm_watchdog_ns = 0;        ///< the arm side's heartbeat timeout it was sized from
};

/// The same control box in real time: starts the loop's threads, then
/// every `realtime.poll_ns` takes the operator's commands, prints the
/// progress lines and decides the end as run_session() does (the machine
/// read through its published status only), then stops the threads.
/// `setup.run_log` and `setup.recording` must be null (lockstep only).
SessionEnd run_realtime_session(ControlBox& box, SessionHooks& hooks, const SessionSetup& setup,
                                const RealtimeSetup& realtime, RealtimeFigures& figures);

/// The run log's header (one line, no newline).
const char* run_log_header();

} // namespace sb::app
