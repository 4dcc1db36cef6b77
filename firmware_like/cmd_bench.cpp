// `suturebox bench [--ci]`: times the numerical kernels of the control
// cycle (NURBS fit/evaluation/projection, triangulation) and prints JSON with
// median and max times and heap allocations, beside the targets. Speed is
// reported here, never asserted in unit tests.
#include <cstdio>

#include "bench_report.hpp"
#include "cli_args.hpp"
#include "commands.hpp"
#include "geometry_bench.hpp"
#include "nurbs_bench.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

namespace sb::app {

int run_bench(const Args& in) {
    Args args = in;
    if (take_flag(args, "--help")) {
        std::printf("usage: suturebox bench [--ci]\n"
                    "  Prints JSON timings of the cycle's numerical kernels; exit 1 when a\n"
                    "  target is missed. --ci fails only on heap allocations (shared CI machines time noisily).\n");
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
    auto results = bench::run_nurbs_benchmarks();
    auto geometry = bench::run_geometry_benchmarks();
    results.insert(results.end(), geometry.begin(), geometry.end());
    const bool met = bench::write_json_report(stdout, results, bench::foundation_targets());
    // Timing on a shared CI machine is noisy: --ci reports but only fails
    // on allocations, which are deterministic.
    if (ci) {
        for (const auto& r : results)
            if (r.allocations != 0) return kExitFailed;
        return kExitOk;
    }
    return met ? kExitOk : kExitFailed;
}

} // namespace sb::app
