#pragma once
// A tiny benchmark harness: runs a case many times, records per-run wall
// time (steady_clock) and the heap allocations of every timed run, and
// reports median/max. Results are printed as JSON by `suturebox bench`.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "suturebox/diagnostics/alloc_counter.hpp"

namespace sb::bench {

struct CaseResult {
    std::string name;
    int runs = 0;
    double median_us = 0.0;
    double max_us = 0.0;
    double min_us = 0.0;
    std::uint64_t allocations = 0; ///< heap allocations summed over all timed runs
    /// Of the timed runs' allocations, those proven to happen inside OpenCV
    /// dnn's forward (a fixed count per forward, see network_detector.hpp),
    /// reported apart from `allocations`; 0 for every other case.
    std::uint64_t opencv_dnn_allocations = 0;
    std::string note;              ///< e.g. problem size
};

/// Times `fn()` `runs` times after `warmup` untimed calls; before each call
/// `prepare()` runs, untimed (what the measured stage needs that is not
/// part of it). Allocations are counted over both: the cycle runs both.
template <class Prepare, class Fn>
CaseResult time_case(std::string name, std::string note, int warmup, int runs, Prepare&& prepare, Fn&& fn) {
    for (int i = 0; i < warmup; ++i) {
        prepare();
        fn();
    }
    std::vector<double> times(static_cast<std::size_t>(runs));
    std::uint64_t allocations = 0;
    for (int i = 0; i < runs; ++i) {
        diag::AllocCounterScope scope;
        prepare();
        const auto t0 = std::chrono::steady_clock::now();
        fn();
        const auto t1 = std::chrono::steady_clock::now();
        allocations += scope.thread_allocations();
        times[static_cast<std::size_t>(i)] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    }
    CaseResult r;
    r.name = std::move(name);
    r.note = std::move(note);
    r.runs = runs;
    r.allocations = allocations;
    std::sort(times.begin(), times.end());
    r.min_us = times.front();
    r.max_us = times.back();
    r.median_us = times[times.size() / 2];
    return r;
}

/// Times `fn()` `runs` times after `warmup` untimed calls. `fn` must do the
/// whole measured operation; keep setup outside it.
template <class Fn>
CaseResult time_case(std::string name, std::string note, int warmup, int runs, Fn&& fn) {
    return time_case(std::move(name), std::move(note), warmup, runs, [] {}, std::forward<Fn>(fn));
}

} // namespace sb::bench
