#include "bench_report.hpp"

#include <cstring>

namespace sb::bench {

const std::vector<Target>& foundation_targets() {
    static const std::vector<Target> targets = {
        {"nurbs_fit_3d_32cp_500pts", 200.0, 1000.0},
        {"nurbs_eval_200pts", 20.0, -1.0},
        {"nurbs_closest_point_200pts", -1.0, -1.0},
        {"triangulate_200_correspondences", -1.0, -1.0},
        // Issue 3: both visible renders of a simulated stereo pair <= 30 ms.
        {"sim_render_visible_pair_1280x720", 30000.0, -1.0},
        // Issue 3: the thread physics at least 20x faster than real time
        // (one simulated second in at most 50 ms), at rest and pulled.
        {"sim_thread_40cm_rest_1s", 50000.0, -1.0},
        {"sim_thread_40cm_pull_1s", 50000.0, -1.0},
        // Issue 4: the U-Net on a whole 1280x720 frame (initialisation)
        // <= 250 ms, and the tracking mode's tile budget on a stereo pair <= 40 ms.
        {"detector_full_1280x720", 250000.0, -1.0},
        {"detector_along_stereo_1280x720", 40000.0, -1.0},
        // Issue 5: the tracer <= 5 ms per image in the worst case at
        // 1280x720, the whole 3D tracing of a stereo pair (excluding the
        // network) <= 10 ms: bounds on the max, not the median.
        {"tracer_worst_case_1280x720", -1.0, 5000.0},
        {"tracer_sim_frame_1280x720", -1.0, 5000.0},
        {"stereo_tracing_pair_1280x720", -1.0, 10000.0},
        // Issue 6: the tracker's update (correction vectors + least squares)
        // at most 1 ms in the worst case.
        {"tracking_update_200pts", -1.0, 1000.0},
        {"tracking_update_pair_1280x720", -1.0, 1000.0},
    };
    return targets;
}

namespace {
const Target* find_target(const std::vector<Target>& targets, const std::string& name) {
    for (const auto& t : targets)
        if (name == t.name) return &t;
    return nullptr;
}
} // namespace

ReportVerdict write_json_report(std::FILE* out, const std::vector<CaseResult>& results,
                                const std::vector<Target>& targets) {
    ReportVerdict verdict;
    std::fprintf(out, "{\n  \"cases\": [\n");
    for (std::size_t i = 0; i < results.size(); ++i) {
        const CaseResult& r = results[i];
        std::fprintf(out,
                     "    {\"name\": \"%s\", \"note\": \"%s\", \"runs\": %d, \"median_us\": %.3f, \"max_us\": %.3f, "
                     "\"min_us\": %.3f, \"heap_allocations\": %llu",
                     r.name.c_str(), r.note.c_str(), r.runs, r.median_us, r.max_us, r.min_us,
                     static_cast<unsigned long long>(r.allocations));
        if (r.opencv_dnn_allocations > 0)
            std::fprintf(out, ", \"opencv_dnn_allocations\": %llu", static_cast<unsigned long long>(r.opencv_dnn_allocations));
        // A case whose setup failed has no runs: that is a failure, not a pass.
        verdict.allocation_free = verdict.allocation_free && r.allocations == 0 && r.runs > 0;
        if (const Target* t = find_target(targets, r.name)) {
            bool met = r.runs > 0;
            if (t->median_us_max >= 0) {
                std::fprintf(out, ", \"target_median_us\": %.1f", t->median_us_max);
                met = met && r.median_us <= t->median_us_max;
            }
            if (t->max_us_max >= 0) {
                std::fprintf(out, ", \"target_max_us\": %.1f", t->max_us_max);
                met = met && r.max_us <= t->max_us_max;
            }
            std::fprintf(out, ", \"target_met\": %s", met ? "true" : "false");
            verdict.timing_targets_met = verdict.timing_targets_met && met;
        }
        std::fprintf(out, "}%s\n", i + 1 < results.size() ? "," : "");
    }
    std::fprintf(out, "  ],\n  \"timing_targets_met\": %s,\n  \"allocation_free\": %s\n}\n",
                 verdict.timing_targets_met ? "true" : "false", verdict.allocation_free ? "true" : "false");
    return verdict;
}

} // namespace sb::bench
