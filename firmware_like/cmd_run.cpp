// `suturebox run`: the control box's main job, the tail-shortening task
// (module 5), in lockstep against the simulated rig:
//
//   run [--sim] [--start] [--realtime] [--seed S] [--trials N] [--jobs J] [--report FILE] [--log FILE]
//       [--record DIR] [--seconds N] [--period-ms MS] [--full-batches K] [--fault KIND]
//       [--run-marker PATH]
//       [--config RIG.yml] [--tracer TRACER.yml] [--tracking TRACKING.yml] [--detector DETECTOR.yml]
//   run --replay SEQ [--start] [--arm-start X,Y,Z] [--log FILE] [--commands FILE]
//       [--seconds N] [--period-ms MS] [--full-batches K] [--run-marker PATH] [--config ...] ...
//
// The arm never moves before the operator's start: --start gives it on
// the command line (scripts, batch trials); otherwise the operator gives
// it at the terminal (the key s; stdin a terminal) or on stdin (a line
// "start", possibly "@SECONDS start"; stdin a pipe or a file). Pause,
// resume, stop, reset and quit come the same way, with or without --start
// (operator_console.hpp).
//
// One trial (the default): a `trial` scene drawn from the seed, the loop
// (control_box.hpp, trial_run.hpp) until the machine is done or aborted or
// N simulated seconds have passed since the operator's start; a progress
// line per simulated second and at every state change, then the outcome
// with the true final tail and the time, and the machine's transitions.
// --log FILE writes the run log (CSV, a row per perception cycle); --record
// DIR the frames the perception task grabbed, as a recorded sequence.
// --realtime: the same trial with the loop's rate groups on their own
// threads on the wall clock and the simulated world stepped by wall time
// (control_box.hpp, trial_run.hpp), the real-time figures after the
// outcome; not with --trials, --log, --record, --fault or --replay.
//
// N trials (--trials N, seeds S .. S+N-1, with --start: nobody is at a
// terminal of a worker process): in J worker processes (default 2, the
// machine's cores; each runs OpenCV on one thread, whatever J), a progress
// line per finished trial, a table at the end, and with --report FILE the
// report as JSON: trials, successes, success_rate,
// mean_abs_tail_error_cm, mean_time_s, over_pulled, failures (seed and
// cause of each) and every trial's outcome. Lockstep: the same seed gives
// the same outcome, whatever J is.
//
// --replay SEQ (replay_run.hpp): the same loop over a recorded sequence,
// the arm a dry run: its commands are computed and logged, never sent. A
// progress line per simulated second, a summary at the end; --log FILE the
// run log, --commands FILE every command the dry-run arm was given.
//
// --run-marker PATH (the systemd unit's, firmware_like/systemd; one run, a
// trial or a replay): the run marker (run_marker.hpp) is written before
// the operator's start and removed when the run ends through its own code.
// A run that finds one in place is held: the loop runs with the arm
// disabled and the machine idle, no start is taken (neither --start's nor
// the console's), and the exit code is 4, so a restart after a crash never
// resumes a pull.
//
// Exit code 0 when every trial succeeded (a replay: started, and ran to its
// end or the operator's quit), 1 otherwise (never started among it), 2 for
// bad input (a missing or corrupt recording among it), 4 when held.
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_args.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/operator/operator_console.hpp"
#include "commands.hpp"
#include "detection_config.hpp"
#include "rig_config.hpp"
#include "run_marker.hpp"
#include "tracer_config.hpp"
#include "tracking_config.hpp"
#include "replay_run.hpp"
#include "trial_run.hpp"

namespace sb::app {

namespace {

constexpr const char* kWho = "suturebox run";

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox run [--sim] [--start] [--realtime] [--seed S] [--trials N] [--jobs J] [--report FILE]\n"
                 "                     [--log FILE]\n"
                 "                     [--record DIR] [--seconds N] [--period-ms MS] [--full-batches K] [--fault KIND]\n"
                 "                     [--run-marker PATH] [--config RIG.yml] [--tracer TRACER.yml] [--tracking TRACKING.yml]\n"
                 "                     [--detector DETECTOR.yml]\n"
                 "  The tail-shortening task against the simulated rig, in lockstep: the arm lifts the needle,\n"
                 "  finds the wound, measures the tail and pulls until 3 cm remain. One trial (seed S, default 1)\n"
                 "  with its progress and outcome, or N trials (seeds S..S+N-1) on J processes (default 2) with a\n"
                 "  report (--report FILE: JSON). --seconds: the limit of simulated time from the operator's start\n"
                 "  (default 90); --period-ms: the perception period (default 100); --log FILE: the run log (CSV,\n"
                 "  one trial); --record DIR: the frames the perception task grabbed, as a recorded sequence (one\n"
                 "  trial); --fault heartbeat|camera-drop|occlusion|needle-slip|perception-stall: injected mid-pull.\n"
                 "  The operator: the arm never moves before the operator's start. --start gives it on the command\n"
                 "  line (needed with --trials). Otherwise, at a terminal: keys s start, p pause, r resume, x stop,\n"
                 "  R reset, q quit (the run keeps to the wall clock); stdin a pipe or a file: one command a line\n"
                 "  (start, pause, resume, stop, reset, quit or s p r x R q), '@SECONDS command' at that simulated\n"
                 "  time from the loop's start. The same commands work with --start.\n"
                 "  --run-marker PATH (one run): written before the start, removed at a clean end; a run that finds\n"
                 "  it in place (the last one did not end cleanly) is held: it takes no start (neither --start's\n"
                 "  nor the terminal's or stdin's), keeps the arm disabled and the task idle, and exits 4.\n"
                 "  --realtime (one trial): the same control box in real time instead of lockstep: each rate group\n"
                 "  on its own thread (the fast group SCHED_FIFO where permitted) on the wall clock, the simulated\n"
                 "  world stepped by wall time on a thread of its own, the camera free-running at 30 FPS; the\n"
                 "  outcome adds the loop's real-time figures (perception rate and slips, the fast group's wake-up\n"
                 "  latency, overruns, what the OS refused). --seconds is then wall time. Not with --trials,\n"
                 "  --log, --record, --fault or --replay (they act between lockstep ticks).\n"
                 "       suturebox run --replay SEQ [--start] [--arm-start X,Y,Z] [--log FILE] [--commands FILE]\n"
                 "                     [--seconds N] [--period-ms MS] [--full-batches K] [--run-marker PATH]\n"
                 "                     [--config ...] ...\n"
                 "  Perception and the tail-shortening machine over a recorded sequence (docs/recording-format.md;\n"
                 "  it must have T_world_camera, in mm); the arm is a dry run that sends nothing anywhere: it\n"
                 "  reports the pose it was last commanded, from --arm-start (world frame, mm; default 0,40,100).\n"
                 "  The perception period is the recording's frame period unless --period-ms; --seconds from the\n"
                 "  operator's start (default: the recording's end). --log FILE: the run log; --commands FILE: every\n"
                 "  command the dry-run arm was given (CSV). The operator as above.\n"
                 "  Defaults: %s, %s, %s, %s.\n",
                 kDefaultRigConfig, kDefaultTracerConfig, kDefaultTrackingConfig, kDefaultDetectorConfig);
    return kExitBadInput;
}

template <class Loaded>
bool loaded(const Loaded& file) {
    if (file) return true;
    std::fprintf(stderr, "%s: %s\n", kWho, file.error().message().c_str());
    return false;
}

/// A number out of one trial's JSON line (written by trial_json).
double number_of(const std::string& json, const char* key) {
    const std::string k = std::string("\"") + key + "\": ";
    const auto at = json.find(k);
    return at == std::string::npos ? std::nan("") : std::strtod(json.c_str() + at + k.size(), nullptr);
}
bool flag_of(const std::string& json, const char* key) {
    return json.find(std::string("\"") + key + "\": true") != std::string::npos;
}
std::string string_of(const std::string& json, const char* key) {
    const std::string k = std::string("\"") + key + "\": \"";
    const auto at = json.find(k);
    if (at == std::string::npos) return "";
    std::string out;
    for (std::size_t i = at + k.size(); i < json.size() && json[i] != '"'; ++i) {
        if (json[i] == '\\' && i + 1 < json.size()) ++i;
        out += json[i];
    }
    return out;
}

void print_cycle_heap(std::uint64_t allocations, double first_s) {
    if (allocations == 0)
        std::printf("  heap allocations in the loop's cycles: 0\n");
    else
        std::printf("  heap allocations in the loop's cycles: %llu (the first at %.3f s)\n",
                    static_cast<unsigned long long>(allocations), first_s);
}

void print_outcome(const TrialOutcome& o) {
    std::printf("trial seed %llu: %s. final state %s; true tail %.1f mm at the end (%.1f at the start, lowest %.1f); "
                "estimated %.1f mm; %.1f s simulated (%.1f s wall)%s%s\n",
                static_cast<unsigned long long>(o.seed), o.held ? "HELD" : o.success ? "SUCCESS" : "FAILURE",
                o.final_state.c_str(),
                o.true_tail_final_mm, o.true_tail_start_mm, o.true_tail_min_mm, o.estimated_tail_mm, o.time_s, o.wall_s,
                o.camera_moved ? "; camera moved from its calibration" : "", o.over_pulled ? "; OVER-PULLED" : "");
    if (!o.success) std::printf("  cause: %s\n", o.cause.c_str());
    std::printf("  safety: %s; commands sent %llu, refused %llu; frames %llu, models %llu, lost %llu; overruns %llu\n",
                o.safety_fault.c_str(), static_cast<unsigned long long>(o.commands_sent),
                static_cast<unsigned long long>(o.commands_refused), static_cast<unsigned long long>(o.frames),
                static_cast<unsigned long long>(o.models), static_cast<unsigned long long>(o.lost),
                static_cast<unsigned long long>(o.overruns));
    if (o.safety_fault != "none")
        std::printf("  the stop's reaction: %s (holds streamed %llu, hold requests %llu, disable requests %llu, heartbeats "
                    "withheld %llu); the arm ended %s\n",
                    o.safety_reaction.c_str(), static_cast<unsigned long long>(o.holds_streamed),
                    static_cast<unsigned long long>(o.hold_requests), static_cast<unsigned long long>(o.disable_requests),
                    static_cast<unsigned long long>(o.heartbeats_withheld), o.arm_state.c_str());
    print_cycle_heap(o.cycle_heap_allocations, o.first_allocating_tick_s);
    for (const std::string& t : o.transitions) std::printf("  %s\n", t.c_str());
}

std::string ms(std::int64_t ns) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3f ms", static_cast<double>(ns) * 1e-6);
    return b;
}

/// A real-time trial's own figures, after its outcome.
void print_realtime(const TrialOutcome& o) {
    if (!o.realtime) return;
    const RealtimeFigures& f = *o.realtime;
    std::printf("  real time: the loop's threads ran %.1f s of wall time\n", f.wall_s);
    std::printf("  start-up calibration: the fast group woke up to %s late (p99 %s, %lld wake-ups, SCHED_FIFO %s); checkpoint "
                "window %s (half the arm's watchdog of %s, less a tick)\n",
                ms(f.calibration.max_ns).c_str(), ms(f.calibration.p99_ns).c_str(),
                static_cast<long long>(f.calibration.samples), f.calibration.fifo_granted ? "granted" : "refused",
                ms(f.checkpoint_window_ns).c_str(), ms(f.arm_watchdog_ns).c_str());
    std::printf("  perception: %llu activations, %llu slips; duration median <= %s, p99 <= %s, max %s; %llu models, "
                "%.2f models/s sustained while tracking\n",
                static_cast<unsigned long long>(f.perception_activations),
                static_cast<unsigned long long>(f.perception_slips), ms(f.perception_duration.quantile_upper_ns(0.5)).c_str(),
                ms(f.perception_duration.quantile_upper_ns(0.99)).c_str(), ms(f.perception_duration.max_ns).c_str(),
                static_cast<unsigned long long>(f.models_delivered), f.models_per_s_tracking);
    std::printf("  fast group: %llu activations, %llu slips; wake-up latency median <= %s, p99 <= %s, max %s; "
                "duration max %s\n",
                static_cast<unsigned long long>(f.fast_activations), static_cast<unsigned long long>(f.fast_slips),
                ms(f.fast_wake_latency.quantile_upper_ns(0.5)).c_str(),
                ms(f.fast_wake_latency.quantile_upper_ns(0.99)).c_str(), ms(f.fast_wake_latency.max_ns).c_str(),
                ms(f.fast_duration.max_ns).c_str());
    for (const RealtimeFigures::TaskFigures& t : f.tasks)
        std::printf("    task %-12s %8llu runs, %llu overruns (budget %s, longest %s)\n", t.name.c_str(),
                    static_cast<unsigned long long>(t.runs), static_cast<unsigned long long>(t.overruns),
                    ms(t.budget_ns).c_str(), ms(t.max_ns).c_str());
    if (o.world)
        std::printf("  simulated world: %llu frames exposed at %.1f ms; %llu wake-ups, %llu more than 5 ms behind the "
                    "clock, the worst %s behind\n",
                    static_cast<unsigned long long>(o.world->frames_exposed), o.world->frame_period_ms,
                    static_cast<unsigned long long>(o.world->wakeups), static_cast<unsigned long long>(o.world->late_wakeups),
                    ms(o.world->max_lag_ns).c_str());
    std::vector<std::string> warnings = f.warnings;
    if (o.world) warnings.insert(warnings.end(), o.world->warnings.begin(), o.world->warnings.end());
    if (warnings.empty()) std::printf("  real-time warnings: none (SCHED_FIFO and the memory lock granted)\n");
    for (const std::string& w : warnings) std::printf("  real-time warning: %s\n", w.c_str());
}

/// "X,Y,Z" (finite numbers).
std::optional<Eigen::Vector3d> parse_point(const std::string& text) {
    Eigen::Vector3d p;
    const char* at = text.c_str();
    for (int i = 0; i < 3; ++i) {
        char* end = nullptr;
        p[i] = std::strtod(at, &end);
        if (end == at || !std::isfinite(p[i])) return std::nullopt;
        at = end;
        if (i < 2) {
            if (*at != ',') return std::nullopt;
            ++at;
        }
    }
    if (*at != '\0') return std::nullopt;
    return p;
}

/// A file that must not exist yet (the run log, the command log).
std::FILE* create_new(const std::optional<std::string>& path, bool& failed) {
    if (!path) return nullptr;
    std::FILE* f = std::fopen(path->c_str(), "wx"); // never over an existing file
    if (!f) {
        std::fprintf(stderr, "%s: cannot create %s (it must not exist): %s\n", kWho, path->c_str(), std::strerror(errno));
        failed = true;
    }
    return f;
}

/// Closes `f`; false (said) when a write failed on the way.
bool close_written(std::FILE* f, const std::optional<std::string>& path) {
    if (!f) return true;
    // ferror: a write that failed mid-run (a full disk) is not always
    // reported again by the final flush.
    const bool failed = std::ferror(f) != 0;
    if (std::fclose(f) != 0 || failed) {
        std::fprintf(stderr, "%s: cannot write %s\n", kWho, path->c_str());
        return false;
    }
    return true;
}

int run_replay_command(const std::string& sequence, const std::optional<std::string>& arm_start_text,
                       const std::optional<std::string>& log_path, const std::optional<std::string>& commands_path,
                       bool start_flag, bool held, int period_ms, int full_batches, double seconds, const RigConfig& rig,
                       const trace::TracerParams& tracer, const track::TrackingParams& tracking,
                       const DetectorSettings& detector) {
    ReplaySetup setup;
    setup.sequence = sequence;
    setup.period_ms = period_ms;
    setup.full_batches = full_batches;
    setup.max_seconds = seconds;
    setup.rig = &rig;
    setup.tracer = &tracer;
    setup.tracking = &tracking;
    setup.detector = &detector;
    setup.start_at_once = start_flag;
    setup.held = held;
    setup.arm_start.position = default_dry_run_start();
    if (arm_start_text) {
        const auto p = parse_point(*arm_start_text);
        if (!p) {
            std::fprintf(stderr, "%s: --arm-start must be X,Y,Z in mm (three numbers, commas, no spaces)\n", kWho);
            return kExitBadInput;
        }
        setup.arm_start.position = *p;
    }
    bool failed = false;
    setup.run_log = create_new(log_path, failed);
    setup.commands_log = failed ? nullptr : create_new(commands_path, failed);
    if (failed) {
        if (setup.run_log) std::fclose(setup.run_log);
        return kExitBadInput;
    }
    setup.progress = stdout;
    std::unique_ptr<op::OperatorConsole> console = op::OperatorConsole::open(STDIN_FILENO, stderr);
    setup.console = console.get();
    const ReplayOutcome o = run_replay(setup);
    console.reset();
    const bool logs_ok = close_written(setup.run_log, log_path) & close_written(setup.commands_log, commands_path);
    if (!o.ran) {
        std::fprintf(stderr, "%s: --replay: %s\n", kWho, o.error.c_str());
        return kExitBadInput;
    }
    std::printf("replay: %s after %zu of %zu frames at %d ms; final state %s%s\n",
                o.failure.empty() ? o.ended_because.c_str() : "FAILED", o.frames_replayed, o.frames_in_recording,
                o.period_ms, o.final_state.c_str(), o.held ? " (HELD: no start taken)" : o.started ? "" : " (never started)");
    if (!o.failure.empty()) std::printf("  failure: %s\n", o.failure.c_str());
    std::printf("  arm (dry run): %llu servo commands computed (%llu goals, %llu holds; the supervisor refused %llu), "
                "%llu heartbeats; sent to an arm: %llu\n",
                static_cast<unsigned long long>(o.servo_commands), static_cast<unsigned long long>(o.goals_sent),
                static_cast<unsigned long long>(o.holds_sent), static_cast<unsigned long long>(o.refused),
                static_cast<unsigned long long>(o.heartbeats), static_cast<unsigned long long>(o.transport_sends));
    if (commands_path)
        std::printf("  commands logged: %llu -> %s%s\n", static_cast<unsigned long long>(o.commands_logged),
                    commands_path->c_str(),
                    o.journal_lost ? (" (" + std::to_string(o.journal_lost) + " not: the journal was full)").c_str() : "");
    std::printf("  perception: %llu models, %llu frames without one; corrupt frames %llu; safety: %s\n",
                static_cast<unsigned long long>(o.models), static_cast<unsigned long long>(o.lost),
                static_cast<unsigned long long>(o.corrupt_frames), o.safety_fault.c_str());
    if (!o.corrupt_frame_why.empty()) std::printf("  the last corrupt frame: %s\n", o.corrupt_frame_why.c_str());
    print_cycle_heap(o.cycle_heap_allocations, o.first_allocating_tick_s);
    for (const std::string& t : o.transitions) std::printf("  %s\n", t.c_str());
    if (held) std::printf("  held: the arm %s, the task %s\n", o.arm_state.c_str(), o.final_state.c_str());
    if (!logs_ok) return kExitFailed;
    return o.failure.empty() && o.started ? kExitOk : kExitFailed;
}

/// One trial on the simulated board: its progress and outcome, its run log, recording and report.
int run_one_trial(TrialSetup setup, const std::optional<std::string>& log_path,
                  const std::optional<std::string>& report_path, const std::optional<std::string>& record_dir) {
    std::FILE* log = nullptr;
    if (log_path) {
        log = std::fopen(log_path->c_str(), "wx"); // never over an existing file
        if (!log) {
            std::fprintf(stderr, "%s: cannot create %s (it must not exist): %s\n", kWho, log_path->c_str(),
                         std::strerror(errno));
            return kExitBadInput;
        }
    }
    setup.run_log = log;
    setup.progress = stdout;
    if (record_dir) setup.record_dir = *record_dir;
    // The operator's terminal: keys at a terminal, lines from a pipe or a file.
    std::unique_ptr<op::OperatorConsole> console = op::OperatorConsole::open(STDIN_FILENO, stderr);
    setup.console = console.get();
    std::printf("trial seed %llu: the simulated rig, the U-Net and the tracker; %s\n",
                static_cast<unsigned long long>(setup.seed),
                setup.held                 ? "held: the arm disabled, no operator start is taken"
                : setup.start_at_once      ? "the operator's start at 0 s (--start)"
                : console->interactive()   ? "the operator's start from the terminal"
                                           : "the operator's start from stdin");
    std::fflush(stdout);
    const TrialOutcome o = run_trial(setup);
    console.reset(); // the terminal as it was, before the outcome is printed
    // ferror: a write that failed mid-run (a full disk) is not always
    // reported again by the final flush.
    const bool log_failed = log && std::ferror(log) != 0;
    if (log && (std::fclose(log) != 0 || log_failed)) {
        std::fprintf(stderr, "%s: cannot write %s\n", kWho, log_path->c_str());
        return kExitFailed;
    }
    print_outcome(o);
    print_realtime(o);
    if (setup.held) std::printf("  held: the arm %s, the task %s\n", o.arm_state.c_str(), o.final_state.c_str());
    bool record_failed = false;
    if (record_dir && o.ran) {
        if (!o.record_error.empty()) {
            std::fprintf(stderr, "%s: --record: %s\n", kWho, o.record_error.c_str());
            record_failed = true;
        } else {
            std::printf("recorded %llu frames -> %s (the perception task grabbed %llu good frames)\n",
                        static_cast<unsigned long long>(o.recorded_frames), record_dir->c_str(),
                        static_cast<unsigned long long>(o.frames_grabbed_ok));
        }
        // The recording stays valid: the missing frames are index gaps,
        // which a replay reports as dropped frames.
        if (o.recorded_dropped > 0)
            std::printf("recording: %llu grabbed frames NOT recorded: the recording ring was full\n",
                        static_cast<unsigned long long>(o.recorded_dropped));
    }
    if (report_path) {
        if (auto w = write_output_file(*report_path, trial_json(o) + "\n", "{"); !w) {
            std::fprintf(stderr, "%s: %s\n", kWho, w.error().message().c_str());
            return kExitFailed;
        }
    }
    if (!o.ran) return kExitBadInput;
    return o.success && !record_failed ? kExitOk : kExitFailed;
}

} // namespace

int run_run(const Args& args_in) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    take_flag(args, "--sim"); // the default backend
    const bool start_flag = take_flag(args, "--start");
    const bool realtime = take_flag(args, "--realtime");
    const auto seed_opt = take_option(args, "--seed", bad);
    const auto trials_opt = take_option(args, "--trials", bad);
    const auto jobs_opt = take_option(args, "--jobs", bad);
    const auto report_path = take_option(args, "--report", bad);
    const auto log_path = take_option(args, "--log", bad);
    const auto record_dir = take_option(args, "--record", bad);
    const auto replay_seq = take_option(args, "--replay", bad);
    const auto arm_start_opt = take_option(args, "--arm-start", bad);
    const auto commands_path = take_option(args, "--commands", bad);
    const auto seconds_opt = take_option(args, "--seconds", bad);
    const auto period_opt = take_option(args, "--period-ms", bad);
    const auto batches_opt = take_option(args, "--full-batches", bad);
    const std::string fault = take_option(args, "--fault", bad).value_or("none");
    const auto marker_path = take_option(args, "--run-marker", bad);
    const std::string rig_path = take_option(args, "--config", bad).value_or(kDefaultRigConfig);
    const std::string tracer_path = take_option(args, "--tracer", bad).value_or(kDefaultTracerConfig);
    const std::string tracking_path = take_option(args, "--tracking", bad).value_or(kDefaultTrackingConfig);
    const std::string detector_path = take_option(args, "--detector", bad).value_or(kDefaultDetectorConfig);
    if (bad || !args.empty()) return usage();

    const auto number = [&](const std::optional<std::string>& v, long long fallback, long long lo, long long hi,
                            const char* what) -> std::optional<long long> {
        const auto n = v ? parse_integer(*v) : std::optional<long long>(fallback);
        if (!n || *n < lo || *n > hi) {
            std::fprintf(stderr, "%s: %s must be a whole number in [%lld, %lld]\n", kWho, what, lo, hi);
            return std::nullopt;
        }
        return n;
    };
    const auto seed = number(seed_opt, 1, 0, 1LL << 40, "--seed");
    const auto trials = number(trials_opt, 1, 1, 10000, "--trials");
    const auto jobs = number(jobs_opt, 2, 1, 64, "--jobs");
    const auto seconds = number(seconds_opt, 90, 1, 3600, "--seconds");
    const auto period_ms = number(period_opt, 100, 10, 1000, "--period-ms");
    const auto full_batches = number(batches_opt, 0, -1, 10000, "--full-batches");
    if (!seed || !trials || !jobs || !seconds || !period_ms || !full_batches) return kExitBadInput;
    static const char* const kFaults[] = {"none", "heartbeat", "camera-drop", "occlusion", "needle-slip", "perception-stall"};
    if (std::none_of(std::begin(kFaults), std::end(kFaults), [&](const char* f) { return fault == f; })) {
        std::fprintf(stderr, "%s: --fault must be heartbeat, camera-drop, occlusion, needle-slip or perception-stall\n", kWho);
        return kExitBadInput;
    }
    if (log_path && *trials != 1) {
        std::fprintf(stderr, "%s: --log writes one trial's run log: use it without --trials\n", kWho);
        return kExitBadInput;
    }
    if (replay_seq) {
        const char* not_with = trials_opt ? "--trials" : seed_opt ? "--seed" : fault != "none" ? "--fault"
                               : record_dir ? "--record" : report_path ? "--report" : jobs_opt ? "--jobs" : nullptr;
        if (not_with) {
            std::fprintf(stderr, "%s: --replay runs one recording: %s is for the simulated rig\n", kWho, not_with);
            return kExitBadInput;
        }
    } else if (arm_start_opt || commands_path) {
        std::fprintf(stderr, "%s: %s is for the dry-run arm of --replay\n", kWho, arm_start_opt ? "--arm-start" : "--commands");
        return kExitBadInput;
    }
    if (realtime) {
        const char* not_with = replay_seq ? "--replay" : trials_opt ? "--trials" : log_path ? "--log" : record_dir ? "--record"
                               : fault != "none" ? "--fault" : nullptr;
        if (not_with) {
            std::fprintf(stderr,
                         "%s: --realtime runs one trial on the simulated rig in real time; %s is lockstep only (the run "
                         "log, the recording and the faults act between lockstep ticks, and worker processes would "
                         "share this computer's cores)\n",
                         kWho, not_with);
            return kExitBadInput;
        }
    }
    if (marker_path && *trials != 1) {
        std::fprintf(stderr, "%s: --run-marker guards one run on the rig: use it without --trials\n", kWho);
        return kExitBadInput;
    }
    if (record_dir && *trials != 1) {
        std::fprintf(stderr, "%s: --record records one trial: use it without --trials\n", kWho);
        return kExitBadInput;
    }
    if (*trials != 1 && !start_flag) {
        std::fprintf(stderr,
                     "%s: --trials runs on worker processes, where no operator is at a terminal: add --start "
                     "(the operator's start for every trial, given here)\n",
                     kWho);
        return kExitBadInput;
    }

    // Before the trials, not after half an hour of them.
    if (report_path) {
        if (auto ok = check_output_file(*report_path, "{", {rig_path, tracer_path, tracking_path, detector_path}); !ok) {
            std::fprintf(stderr, "%s: --report: %s\n", kWho, ok.error().message().c_str());
            return kExitBadInput;
        }
    }

    auto rig_config = load_rig_config(rig_path);
    auto tracer = load_tracer_params(tracer_path);
    auto tracking = load_tracking_params(tracking_path);
    auto detector_settings = load_detector_settings(detector_path);
    const bool files_ok = loaded(rig_config) & loaded(tracer) & loaded(tracking) & loaded(detector_settings);
    if (!files_ok) return kExitBadInput;

    TrialSetup setup;
    setup.period_ms = static_cast<int>(*period_ms);
    setup.full_batches = static_cast<int>(*full_batches);
    setup.max_seconds = static_cast<double>(*seconds);
    setup.rig = &*rig_config;
    setup.tracer = &*tracer;
    setup.tracking = &*tracking;
    setup.detector = &*detector_settings;
    setup.fault = fault;
    setup.start_at_once = start_flag;
    setup.realtime = realtime;

    // One run: a trial, or a replay (which refuses --trials).
    if (*trials == 1) {
        setup.seed = static_cast<std::uint64_t>(*seed);
        // Line by line: under systemd stdout is the journal, and a crash must
        // not take the last progress lines with it in a buffer.
        std::setvbuf(stdout, nullptr, _IOLBF, 0);
        // After the files, before the start: a run refused for a bad file
        // neither writes a marker nor finds one.
        std::optional<RunMarker> marker;
        if (marker_path) {
            std::string why;
            marker = RunMarker::begin(*marker_path, why);
            if (!marker) {
                std::fprintf(stderr, "%s: %s\n", kWho, why.c_str());
                return kExitBadInput;
            }
            if (marker->stale()) {
                std::fprintf(stderr,
                             "%s: held: a run marker is in place at %s (%s): another run is under way, or the last one "
                             "did not end cleanly (a crash, a kill, a watchdog reset or a power loss)\n"
                             "%s: the arm stays disabled and the task idle, and no operator start is taken (neither "
                             "--start's nor the operator console's); after checking the arm and the suture, remove %s to "
                             "allow a start\n",
                             kWho, marker->path().c_str(), marker->previous().c_str(), kWho, marker->path().c_str());
                setup.held = true;
            }
        }
        const int rc = replay_seq ? run_replay_command(*replay_seq, arm_start_opt, log_path, commands_path, start_flag,
                                                       setup.held, period_opt ? static_cast<int>(*period_ms) : 0,
                                                       static_cast<int>(*full_batches),
                                                       seconds_opt ? static_cast<double>(*seconds) : 3600.0, *rig_config,
                                                       *tracer, *tracking, *detector_settings)
                                  : run_one_trial(setup, log_path, report_path, record_dir);
        if (marker) {
            std::string why;
            if (!marker->end_cleanly(why)) std::fprintf(stderr, "%s: %s\n", kWho, why.c_str());
            if (marker->stale()) return kExitHeld;
        }
        return rc;
    }

    // ---- N trials on J worker processes ----
    const int workers = static_cast<int>(std::min(*jobs, *trials));
    DetectorSettings one_thread = *detector_settings;
    one_thread.threads = 1; // a core per worker, and the same arithmetic whatever the number of workers
    setup.detector = &one_thread;
    std::fflush(stdout);
    std::vector<int> fds;
    std::vector<pid_t> pids;
    for (int w = 0; w < workers; ++w) {
        int p[2];
        if (::pipe(p) != 0) {
            std::fprintf(stderr, "%s: pipe: %s\n", kWho, std::strerror(errno));
            return kExitInternal;
        }
        const pid_t pid = ::fork();
        if (pid < 0) {
            std::fprintf(stderr, "%s: fork: %s\n", kWho, std::strerror(errno));
            return kExitInternal;
        }
        if (pid == 0) {
            ::close(p[0]);
            for (long long i = w; i < *trials; i += workers) {
                TrialSetup s = setup;
                s.seed = static_cast<std::uint64_t>(*seed + i);
                const std::string line = trial_json(run_trial(s)) + "\n";
                if (!write_all(p[1], line)) ::_exit(3);
            }
            ::close(p[1]);
            ::_exit(0);
        }
        ::close(p[1]);
        fds.push_back(p[0]);
        pids.push_back(pid);
    }
    std::map<std::uint64_t, std::string> results;
    std::vector<std::string> partial(fds.size());
    std::vector<bool> open(fds.size(), true);
    const auto t_wall0 = std::chrono::steady_clock::now();
    while (std::any_of(open.begin(), open.end(), [](bool b) { return b; })) {
        std::vector<pollfd> pf;
        std::vector<std::size_t> which;
        for (std::size_t i = 0; i < fds.size(); ++i)
            if (open[i]) {
                pf.push_back(pollfd{fds[i], POLLIN, 0});
                which.push_back(i);
            }
        if (::poll(pf.data(), pf.size(), -1) < 0) {
            if (errno == EINTR) continue;
            break;
        }
        for (std::size_t j = 0; j < pf.size(); ++j) {
            if (!(pf[j].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            const std::size_t i = which[j];
            char buf[4096];
            const ssize_t n = ::read(fds[i], buf, sizeof buf);
            if (n <= 0) {
                if (n < 0 && errno == EINTR) continue;
                open[i] = false;
                ::close(fds[i]);
                continue;
            }
            partial[i].append(buf, static_cast<std::size_t>(n));
            for (std::size_t nl; (nl = partial[i].find('\n')) != std::string::npos;) {
                const std::string line = partial[i].substr(0, nl);
                partial[i].erase(0, nl + 1);
                const auto s = static_cast<std::uint64_t>(number_of(line, "seed"));
                results[s] = line;
                const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_wall0).count();
                std::printf("[%3zu/%lld %6.0f s] seed %llu: %s, true tail %.1f mm, %.1f s%s%s\n", results.size(), *trials,
                            wall, static_cast<unsigned long long>(s), flag_of(line, "success") ? "success" : "FAILURE",
                            number_of(line, "true_tail_final_mm"), number_of(line, "time_s"),
                            flag_of(line, "success") ? "" : ": ", flag_of(line, "success") ? "" : string_of(line, "cause").c_str());
                std::fflush(stdout);
            }
        }
    }
    bool workers_ok = true;
    for (pid_t pid : pids) {
        int st = 0;
        ::waitpid(pid, &st, 0);
        workers_ok = workers_ok && WIFEXITED(st) && WEXITSTATUS(st) == 0;
    }
    if (!workers_ok || results.size() != static_cast<std::size_t>(*trials)) {
        std::fprintf(stderr, "%s: %zu of %lld trials reported (a worker failed)\n", kWho, results.size(), *trials);
        return kExitInternal;
    }
    int successes = 0, over = 0, ran = 0;
    double err_sum = 0.0, time_sum = 0.0;
    std::string failures;
    for (const auto& [s, line] : results) {
        if (!flag_of(line, "ran")) {
            failures += (failures.empty() ? "" : ", ") + std::string("{\"seed\": ") + std::to_string(s) + ", \"cause\": \"" +
                        string_of(line, "cause") + "\"}";
            continue;
        }
        ++ran;
        const bool ok = flag_of(line, "success");
        successes += ok ? 1 : 0;
        over += flag_of(line, "over_pulled") ? 1 : 0;
        err_sum += std::abs(number_of(line, "true_tail_final_mm") - 30.0);
        time_sum += number_of(line, "time_s");
        if (!ok) {
            std::string cause;
            for (char c : string_of(line, "cause")) cause += (c == '"' || c == '\\') ? '\'' : c;
            failures += (failures.empty() ? "" : ", ") + std::string("{\"seed\": ") + std::to_string(s) + ", \"cause\": \"" +
                        cause + "\"}";
        }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_wall0).count();
    const double n = static_cast<double>(*trials);
    const double mae_cm = ran ? err_sum / ran / 10.0 : std::nan("");
    const double mean_t = ran ? time_sum / ran : std::nan("");
    std::printf("\n  trials  successes  success rate  mean |tail - 3 cm|  mean time  over-pulled  wall\n");
    std::printf("  %6lld  %9d  %11.1f%%  %15.3f cm  %7.1f s  %11d  %4.0f s\n", *trials, successes,
                100.0 * successes / n, mae_cm, mean_t, over, wall);
    if (report_path) {
        std::string j = "{\n  \"command\": \"run\",\n  \"seed\": " + std::to_string(*seed) +
                        ",\n  \"trials\": " + std::to_string(*trials) + ",\n  \"successes\": " + std::to_string(successes);
        char b[256];
        std::snprintf(b, sizeof b, ",\n  \"success_rate\": %.4f,\n  \"mean_abs_tail_error_cm\": %.4f,\n  \"mean_time_s\": %.3f",
                      successes / n, mae_cm, mean_t);
        j += b;
        j += ",\n  \"over_pulled\": " + std::to_string(over) + ",\n  \"fault\": \"" + fault + "\"";
        std::snprintf(b, sizeof b, ",\n  \"wall_s\": %.1f,\n  \"jobs\": %d", wall, workers);
        j += b;
        j += ",\n  \"failures\": [" + failures + "],\n  \"outcomes\": [\n";
        std::size_t i = 0;
        for (const auto& [s, line] : results) j += "    " + line + (++i < results.size() ? ",\n" : "\n");
        j += "  ]\n}\n";
        if (auto w = write_output_file(*report_path, j, "{"); !w) {
            std::fprintf(stderr, "%s: %s\n", kWho, w.error().message().c_str());
            return kExitFailed;
        }
        std::printf("report -> %s\n", report_path->c_str());
    }
    return successes == static_cast<int>(*trials) ? kExitOk : kExitFailed;
}

} // namespace sb::app
