#pragma once
// JSON report of benchmark results, with the targets the issues set so a
// reader sees at a glance whether each figure meets its target.
#include <cstdio>
#include <vector>

#include "bench_harness.hpp"

namespace sb::bench {

/// A figure we promise: `name` must reach median <= median_us_max and
/// max <= max_us_max (a negative bound means "not targeted") with zero
/// allocations.
struct Target {
    const char* name;
    double median_us_max;
    double max_us_max;
};

/// The targets of issue 2 on the project's 2-core reference machine.
const std::vector<Target>& foundation_targets();

/// Writes {"cases": [...], "all_targets_met": bool} to `out`. Returns
/// whether every targeted case met its target.
bool write_json_report(std::FILE* out, const std::vector<CaseResult>& results, const std::vector<Target>& targets);

} // namespace sb::bench
