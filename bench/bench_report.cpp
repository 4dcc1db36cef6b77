#include "bench_report.hpp"

#include <cstring>

namespace sb::bench {

const std::vector<Target>& foundation_targets() {
    static const std::vector<Target> targets = {
        {"nurbs_fit_3d_32cp_500pts", 200.0, 1000.0},
        {"nurbs_eval_200pts", 20.0, -1.0},
        {"nurbs_closest_point_200pts", -1.0, -1.0},
        {"triangulate_200_correspondences", -1.0, -1.0},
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

bool write_json_report(std::FILE* out, const std::vector<CaseResult>& results, const std::vector<Target>& targets) {
    bool all_met = true;
    std::fprintf(out, "{\n  \"cases\": [\n");
    for (std::size_t i = 0; i < results.size(); ++i) {
        const CaseResult& r = results[i];
        std::fprintf(out,
                     "    {\"name\": \"%s\", \"note\": \"%s\", \"runs\": %d, \"median_us\": %.3f, \"max_us\": %.3f, "
                     "\"min_us\": %.3f, \"heap_allocations\": %llu",
                     r.name.c_str(), r.note.c_str(), r.runs, r.median_us, r.max_us, r.min_us,
                     static_cast<unsigned long long>(r.allocations));
        if (const Target* t = find_target(targets, r.name)) {
            bool met = r.allocations == 0;
            if (t->median_us_max >= 0) {
                std::fprintf(out, ", \"target_median_us\": %.1f", t->median_us_max);
                met = met && r.median_us <= t->median_us_max;
            }
            if (t->max_us_max >= 0) {
                std::fprintf(out, ", \"target_max_us\": %.1f", t->max_us_max);
                met = met && r.max_us <= t->max_us_max;
            }
            std::fprintf(out, ", \"target_heap_allocations\": 0, \"target_met\": %s", met ? "true" : "false");
            all_met = all_met && met;
        }
        std::fprintf(out, "}%s\n", i + 1 < results.size() ? "," : "");
    }
    std::fprintf(out, "  ],\n  \"all_targets_met\": %s\n}\n", all_met ? "true" : "false");
    return all_met;
}

} // namespace sb::bench
