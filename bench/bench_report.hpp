#pragma once
// JSON report of benchmark results, with the targets the issues set so a
// reader sees at a glance whether each figure meets its target.
#include <cstdio>
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// A figure we promise: `name` must reach median <= median_us_max and
/// max <= max_us_max (a negative bound means "not targeted"). Every case,
/// targeted or not, must make zero heap allocations: all of them measure
/// code the control cycle runs.
struct Target {
    const char* name;
    double median_us_max;
    double max_us_max;
};

/// The targets of issues 2 and 3 on the project's 2-core reference machine.
const std::vector<Target>& foundation_targets();

struct ReportVerdict {
    bool timing_targets_met = true; ///< every targeted median/max reached
    bool allocation_free = true;    ///< no case allocated
};

/// Writes {"cases": [...], "timing_targets_met": bool, "allocation_free":
/// bool} to `out` and returns the two verdicts.
ReportVerdict write_json_report(std::FILE* out, const std::vector<CaseResult>& results,
                                const std::vector<Target>& targets);

} // namespace sb::bench
