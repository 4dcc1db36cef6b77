#pragma once
// The suturebox binary's subcommands. Each is a function that takes the
// arguments after its name and returns the process exit code. The table in
// main.cpp is the one place that lists them (and `suturebox --help` prints it).
#include <string>
#include <vector>

namespace sb::app {

using Args = std::vector<std::string>;

/// Exit codes: 0 success, 1 the job ran and failed its checks, 2 bad usage or
/// bad input (file, config), 3 internal error, 4 `run` held: its run marker
/// was in place (the last run did not end cleanly), so nothing was started.
enum ExitCode : int { kExitOk = 0, kExitFailed = 1, kExitBadInput = 2, kExitInternal = 3, kExitHeld = 4 };

/// The default configuration files, relative to the repository root (the
/// commands are run from there); every command's --config, --tracer,
/// --tracking and --detector default to these.
inline constexpr const char* kDefaultRigConfig = "firmware_like/config/rig.yml";
inline constexpr const char* kDefaultTracerConfig = "firmware_like/config/tracer.yml";
inline constexpr const char* kDefaultTrackingConfig = "firmware_like/config/tracking.yml";
inline constexpr const char* kDefaultDetectorConfig = "firmware_like/config/detector.yml";

int run_version(const Args& args);
int run_calib(const Args& args);
int run_check_seq(const Args& args);
int run_demo(const Args& args);
int run_bench(const Args& args);
int run_sim(const Args& args);
int run_label(const Args& args);
int run_detect(const Args& args);
int run_reconstruct(const Args& args);
int run_track(const Args& args);
int run_jitter(const Args& args);
int run_run(const Args& args);
int run_eval(const Args& args);
/// `eval reconstruction` (cmd_eval_reconstruction.cpp); run_eval dispatches to it.
int run_eval_reconstruction(const Args& args);
/// `eval tracking`: eval reconstruction's figures plus the tracker's states (same file).
int run_eval_tracking(const Args& args);

} // namespace sb::app
