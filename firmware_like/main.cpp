// suturebox: the rig application's entry point.
//
// One binary, several subcommands (the table below): calibration and
// recording checks, the simulator (`sim`), the perception modules over
// recordings, the evaluations, the benchmarks, and the control loop in
// lockstep against the simulated rig (`run`).
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "commands.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

namespace {

struct CommandEntry {
    const char* name;
    const char* usage;
    const char* summary;
    int (*run)(const sb::app::Args&);
};

constexpr CommandEntry kCommands[] = {
    {"calib", "calib CALIB.yml [--units m|cm|mm]",
     "load a stereo calibration, check it and print its rectification", sb::app::run_calib},
    {"check-seq", "check-seq SEQ_DIR",
     "validate a recorded sequence (recording-format v1) and read every frame", sb::app::run_check_seq},
    {"demo", "demo [--out DIR] [--seed N]",
     "synthetic end-to-end path: stereo projection -> 2D NURBS -> matching -> triangulation -> 3D NURBS -> result.yml",
     sb::app::run_demo},
    {"sim", "sim generate|hardness ...",
     "the simulated rig: record a scenario as a sequence (generate), check the scenes' hardness (hardness)",
     sb::app::run_sim},
    {"label", "label SEQ --out DIR [--config F] [--json F]",
     "LUV training labels from a sequence's UV images, with their quality against gt masks", sb::app::run_label},
    {"detect", "detect SEQ --out DIR [--detector network|threshold]",
     "run a thread detector over a sequence; writes a copy with det_left/det_right maps", sb::app::run_detect},
    {"reconstruct", "reconstruct SEQ --out RESULT.yml [--detections recorded|network|threshold]",
     "trace the thread in 2D and reconstruct it in 3D, every frame on its own (modules 2-3)", sb::app::run_reconstruct},
    {"track", "track SEQ --out RESULT.yml [--mode full|mask|trace|none] [--detections recorded|network]",
     "keep the thread's 3D model from frame to frame with 200 correction vectors (module 4)", sb::app::run_track},
    {"eval", "eval detection|reconstruction|tracking ...",
     "score against the ground truth per tier: the detectors (detection, the paper's Table I), 3D thread models "
     "of result.yml (reconstruction, Table II; tracking: the same and the tracker's states)",
     sb::app::run_eval},
    {"bench", "bench [--ci]", "time the numerical kernels of the cycle and print JSON", sb::app::run_bench},
    {"run", "run [--sim] [--seed S] [--trials N] [--report F]",
     "the main job: tail-shortening trials on the simulated rig in lockstep (the loop, U-Net, tracker, state machine)",
     sb::app::run_run},
    {"jitter", "jitter [--seconds N] [--no-cyclictest]", "the loop's wake-up latency beside cyclictest's, as JSON", sb::app::run_jitter},
    {"version", "version", "print the version", sb::app::run_version},
};

void print_help(std::FILE* out) {
    std::fprintf(out,
                 "suturebox: suture thread tracking and autonomous tail-shortening for dVRK rigs\n\n"
                 "usage: suturebox <command> [args]\n\ncommands:\n");
    for (const auto& c : kCommands) std::fprintf(out, "  %-40s %s\n", c.usage, c.summary);
    std::fprintf(out, "\n  suturebox <command> --help   shows the command's own options\n");
}

} // namespace

/// The process's allocation pool (diagnostics/alloc_counter.hpp): third-party
/// code that allocates inside the cycle (OpenCV dnn's forward) is served from
/// it, never from the heap. Reserved once, before any detector exists;
/// sanitizer builds have no pool and run on the heap as before.
constexpr std::size_t kAllocationPoolBytes = std::size_t{16} << 20;

int main(int argc, char** argv) {
    if (sb::diag::pool_supported()) {
        if (const auto r = sb::diag::reserve_pool(kAllocationPoolBytes); r != sb::diag::PoolReserveResult::ok) {
            std::fprintf(stderr, "suturebox: cannot reserve the allocation pool: %s\n", sb::diag::to_string(r));
            return sb::app::kExitInternal;
        }
    }
    if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
        std::strcmp(argv[1], "help") == 0) {
        print_help(stdout);
        return argc < 2 ? sb::app::kExitBadInput : sb::app::kExitOk;
    }
    const std::string name = argv[1];
    for (const auto& c : kCommands) {
        if (name != c.name) continue;
        sb::app::Args args(argv + 2, argv + argc);
        try {
            return c.run(args);
        } catch (const std::exception& e) {
            // Start-up and offline tools report and stop; the control cycle
            // itself never throws (its errors are values).
            std::fprintf(stderr, "suturebox %s: internal error: %s\n", c.name, e.what());
            return sb::app::kExitInternal;
        }
    }
    std::fprintf(stderr, "suturebox: unknown command '%s'\n\n", name.c_str());
    print_help(stderr);
    return sb::app::kExitBadInput;
}
