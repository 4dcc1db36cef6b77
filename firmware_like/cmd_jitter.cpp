// `suturebox jitter`: the loop's wake-up latency next to cyclictest's, on
// the same machine in the same run (issue 7):
//
//   jitter [--seconds N] [--interval-us US] [--priority P] [--no-cyclictest] [--json FILE]
//
// Ours: sb::rt::FixedRateLoop in real-time mode, one rate group at the given
// interval and SCHED_FIFO priority (where permitted) whose one task records
// each activation's wake-up latency (woke - the deadline slept for), memory
// locked and /dev/cpu_dma_latency held as the rig's boot does. Then
// cyclictest (Debian's rt-tests) with one thread, the same interval,
// priority and loop count, memory locked, its histogram parsed. Both give
// p50, p99, p99.9 and max (1 us bins up to 100 ms; beyond, "overflow").
// Target: our p99 within 1.5x of cyclictest's.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_args.hpp"
#include "suturebox/io/file_access.hpp"
#include "commands.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/runtime/realtime.hpp"

namespace sb::app {

namespace {

constexpr const char* kWho = "suturebox jitter";
constexpr int kBins = 100'000; ///< 1 us each: up to 100 ms

/// A latency histogram in 1 us bins, and its percentiles.
struct LatencyHistogram {
    std::vector<std::uint64_t> bins = std::vector<std::uint64_t>(kBins, 0);
    std::uint64_t overflow = 0;
    std::uint64_t samples = 0;
    std::int64_t max_us = 0;

    void add_us(std::int64_t us) noexcept {
        if (us < 0) us = 0;
        ++samples;
        max_us = std::max(max_us, us);
        if (us < kBins) ++bins[static_cast<std::size_t>(us)];
        else ++overflow;
    }
    /// The smallest latency (us) at or below which a fraction q of samples
    /// lie; -1 when it falls among the overflows.
    std::int64_t percentile(double q) const noexcept {
        if (samples == 0) return -1;
        const auto need = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(samples)));
        std::uint64_t seen = 0;
        for (int us = 0; us < kBins; ++us) {
            seen += bins[static_cast<std::size_t>(us)];
            if (seen >= need) return us;
        }
        return -1;
    }
    std::string json() const {
        const auto p = [&](double q) {
            const std::int64_t v = percentile(q);
            return v < 0 ? std::string("\"overflow\"") : std::to_string(v);
        };
        return "\"samples\": " + std::to_string(samples) + ", \"p50_us\": " + p(0.5) + ", \"p99_us\": " + p(0.99) +
               ", \"p999_us\": " + p(0.999) + ", \"max_us\": " + std::to_string(max_us) +
               ", \"overflows\": " + std::to_string(overflow);
    }
};

class LatencyProbe final : public rt::Task {
public:
    explicit LatencyProbe(LatencyHistogram& h) : h_(h) {}
    Status run(const rt::CycleContext& cycle) noexcept override {
        h_.add_us(cycle.wake_latency_ns / 1000);
        return {};
    }

private:
    LatencyHistogram& h_;
};

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        out += c == '\n' ? ' ' : c;
    }
    return out + "\"";
}

/// Runs cyclictest and parses its histogram; "" on success, else why not.
std::string run_cyclictest(int interval_us, int priority, long loops, LatencyHistogram& h, std::int64_t& reported_max) {
    std::ostringstream cmd;
    cmd << "cyclictest -m -q -t 1 -p " << priority << " -i " << interval_us << " -l " << loops << " -h " << kBins - 1
        << " 2>&1";
    std::FILE* pipe = popen(cmd.str().c_str(), "r");
    if (!pipe) return "cannot start cyclictest";
    char line[256];
    bool histogram = false;
    std::string other;
    while (std::fgets(line, sizeof line, pipe)) {
        long a = 0, b = 0;
        if (std::sscanf(line, "%ld %ld", &a, &b) == 2 && line[0] != '#') {
            histogram = true;
            for (long k = 0; k < b; ++k) h.add_us(a);
        } else if (std::sscanf(line, "# Histogram Overflows: %ld", &a) == 1) {
            for (long k = 0; k < a; ++k) h.add_us(kBins);
        } else if (std::sscanf(line, "# Max Latencies: %ld", &a) == 1) {
            reported_max = a;
        } else if (line[0] != '#') {
            other += line;
        }
    }
    const int rc = pclose(pipe);
    if (rc != 0 || !histogram) return "cyclictest failed (is rt-tests installed?): " + other.substr(0, 200);
    if (reported_max > h.max_us) h.max_us = reported_max; // overflowed samples' true maximum
    return "";
}

int usage() {
    std::fprintf(stderr, "usage: suturebox jitter [--seconds N] [--interval-us US] [--priority P] [--no-cyclictest] [--json FILE]\n"
                         "  The loop's wake-up latency (p50, p99, p99.9, max) at a fixed rate, next to cyclictest's\n"
                         "  on the same machine in the same run (default: 60 s at 1000 us, priority 80).\n");
    return kExitBadInput;
}

} // namespace

int run_jitter(const Args& in) {
    Args args = in;
    if (take_flag(args, "--help")) {
        usage();
        return kExitOk;
    }
    bool bad = false;
    const bool skip_cyclictest = take_flag(args, "--no-cyclictest");
    const auto seconds_opt = take_option(args, "--seconds", bad);
    const auto interval_opt = take_option(args, "--interval-us", bad);
    const auto priority_opt = take_option(args, "--priority", bad);
    const auto json_path = take_option(args, "--json", bad);
    if (bad || !args.empty()) return usage();
    double seconds = 60.0;
    int interval_us = 1000, priority = 80;
    try {
        if (seconds_opt) seconds = std::stod(*seconds_opt);
        if (interval_opt) interval_us = std::stoi(*interval_opt);
        if (priority_opt) priority = std::stoi(*priority_opt);
    } catch (...) {
        bad = true;
    }
    if (bad || !(seconds > 0.0 && seconds <= 3600.0) || interval_us < 100 || interval_us > 10'000 || priority < 0 || priority > 99) {
        std::fprintf(stderr, "%s: --seconds must be in (0, 3600], --interval-us in [100, 10000], --priority in [0, 99]\n", kWho);
        return kExitBadInput;
    }
    const long loops = static_cast<long>(seconds * 1e6 / interval_us);

    // ---- ours ----
    LatencyHistogram ours;
    LatencyProbe probe(ours);
    const rt::RateGroupSpec groups[] = {{"fast", 1, priority, -1}};
    const rt::TaskSpec tasks[] = {{"probe", 0, static_cast<std::int64_t>(interval_us) * 1000 / 2}};
    rt::ScheduleSpec spec;
    spec.tick_ns = static_cast<std::int64_t>(interval_us) * 1000;
    spec.groups = groups;
    spec.tasks = tasks;
    rt::ScheduleProblem problem;
    rt::Task* task_list[] = {&probe};
    auto loop = rt::FixedRateLoop::create(spec, task_list, nullptr, problem);
    if (!loop) {
        std::fprintf(stderr, "%s: schedule: %s %s\n", kWho, problem.reason, problem.name);
        return kExitInternal;
    }
    rt::ProcessRealtime realtime = rt::ProcessRealtime::acquire(true, 0);
    hal::MonotonicClock clock;
    std::fprintf(stderr, "%s: our loop, %.0f s at %d us ...\n", kWho, seconds, interval_us);
    if (auto s = (*loop)->start(clock); !s) {
        std::fprintf(stderr, "%s: %s\n", kWho, s.error().reason);
        return kExitInternal;
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    (*loop)->stop();
    std::vector<std::string> warnings = realtime.warnings();
    for (const std::string& w : (*loop)->warnings()) warnings.push_back(w);
    const std::uint64_t slips = (*loop)->group_stats(0).slips;

    // ---- cyclictest ----
    LatencyHistogram theirs;
    std::int64_t theirs_max = 0;
    std::string cyclictest_error = skip_cyclictest ? "not run (--no-cyclictest)" : "";
    if (!skip_cyclictest) {
        std::fprintf(stderr, "%s: cyclictest, %ld loops ...\n", kWho, loops);
        cyclictest_error = run_cyclictest(interval_us, priority, loops, theirs, theirs_max);
    }

    // ---- report ----
    std::ostringstream j;
    j << "{\n  \"seconds\": " << seconds << ", \"interval_us\": " << interval_us << ", \"priority\": " << priority << ",\n";
    j << "  \"ours\": {" << ours.json() << ", \"slips\": " << slips << ", \"warnings\": [";
    for (std::size_t i = 0; i < warnings.size(); ++i) j << (i ? ", " : "") << json_string(warnings[i]);
    j << "]},\n";
    bool target_met = false;
    if (cyclictest_error.empty()) {
        j << "  \"cyclictest\": {" << theirs.json() << "},\n";
        const std::int64_t a = ours.percentile(0.99), b = theirs.percentile(0.99);
        if (a >= 0 && b >= 0) {
            const double ratio = static_cast<double>(a) / static_cast<double>(std::max<std::int64_t>(b, 1));
            target_met = ratio <= 1.5;
            j << "  \"p99_ratio\": " << ratio << ",\n";
        }
    } else {
        j << "  \"cyclictest\": {\"error\": " << json_string(cyclictest_error) << "},\n";
    }
    j << "  \"target\": \"our p99 <= 1.5 x cyclictest's p99\", \"target_met\": " << (target_met ? "true" : "false") << "\n}\n";
    std::fputs(j.str().c_str(), stdout);
    for (const std::string& w : warnings) std::fprintf(stderr, "%s: warning: %s\n", kWho, w.c_str());
    if (json_path) {
        if (auto w = write_output_file(*json_path, j.str(), "{"); !w) {
            std::fprintf(stderr, "%s: %s\n", kWho, w.error().message().c_str());
            return kExitFailed;
        }
    }
    return kExitOk;
}

} // namespace sb::app
