// `suturebox bench [--ci]`: times the kernels of the control cycle (NURBS
// fit/evaluation/projection, triangulation, frame reading and rectification
// at 1280x720, the thread tracer's worst case and a simulated frame, the 3D
// tracing of a stereo pair) and of the simulated rig (stereo render, physics
// real-time factor), and prints JSON with
// median and max times and heap allocations, beside the targets. Speed is
// reported here, never asserted in unit tests.
#include <cstdio>
#include <filesystem>

#include "bench_report.hpp"
#include "cli_args.hpp"
#include "commands.hpp"
#include "detection_config.hpp"
#include "detector_bench.hpp"
#include "geometry_bench.hpp"
#include "io_bench.hpp"
#include "nurbs_bench.hpp"
#include "sim_physics_bench.hpp"
#include "sim_render_bench.hpp"
#include "tracing_bench.hpp"
#include "tailshorten_bench.hpp"
#include "tracking_bench.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

namespace sb::app {

int run_bench(const Args& in) {
    Args args = in;
    if (take_flag(args, "--help")) {
        std::printf("usage: suturebox bench [--ci]\n"
                    "  Prints JSON timings of the cycle's kernels (NURBS, triangulation, frame\n"
                    "  I/O and rectification, the thread tracer and the 3D tracing of a pair);\n"
                    "  exit 1 when a case allocates on the heap or a timing target is missed.\n"
                    "  --ci fails only on allocations (shared CI machines time noisily).\n");
        return kExitOk;
    }
    const bool ci = take_flag(args, "--ci");
    if (!args.empty()) {
        std::fprintf(stderr, "usage: suturebox bench [--ci]\n");
        return kExitBadInput;
    }
    if (!diag::alloc_hook_active()) {
        std::fprintf(stderr, "suturebox bench: the allocation counter is not active; figures would be incomplete\n");
        return kExitInternal;
    }
    // The detector as the product runs it: the source tree's detector.yml.
    const std::string detector_config = std::string(SB_SOURCE_DIR) + "/" + kDefaultDetectorConfig;
    auto detector = load_detector_settings(detector_config);
    if (!detector) {
        std::fprintf(stderr, "suturebox bench: %s\n", detector.error().message().c_str());
        return kExitBadInput;
    }
    const bench::DetectorBenchSettings detector_bench{kDefaultDetectorConfig, detector->model_path, detector->threads,
                                                      detector->tracking_tiles, detector->full_pass_rows};
    auto results = bench::run_nurbs_benchmarks();
    for (auto&& more : {bench::run_geometry_benchmarks(),
                        bench::run_io_benchmarks(std::filesystem::temp_directory_path().string()),
                        bench::run_sim_render_benchmarks(), bench::run_sim_physics_benchmarks(),
                        bench::run_detector_benchmarks(detector_bench), bench::run_tracing_benchmarks(),
                        bench::run_tracking_benchmarks(), bench::run_tailshorten_benchmarks()})
        results.insert(results.end(), more.begin(), more.end());
    const auto verdict = bench::write_json_report(stdout, results, bench::foundation_targets());
    // Allocations are deterministic and fail both modes; timing on a shared
    // CI machine is noisy, so --ci reports it without failing on it.
    if (!verdict.allocation_free) return kExitFailed;
    return ci || verdict.timing_targets_met ? kExitOk : kExitFailed;
}

} // namespace sb::app
