#pragma once
// Mask counts per group of the paper's tables: [0] overall, [1..4] tiers.
// `suturebox label` (label quality) and `suturebox eval detection` (Table I)
// both sum their counts here and write a group as the same JSON object.
#include <array>
#include <cstdio>
#include <string>

#include "suturebox/detection/mask_metrics.hpp"

namespace sb::app {

struct TierScores {
    static constexpr const char* kGroups[] = {"overall", "tier1", "tier2", "tier3", "tier4"};

    std::array<detect::MaskCounts, 5> counts{};
    std::array<int, 5> images{};

    /// Adds one image's counts to the overall group and to its tier's (tier 0: none).
    void add(int tier, const detect::MaskCounts& c) {
        counts[0] += c;
        ++images[0];
        if (tier >= 1 && tier <= 4) {
            counts[static_cast<std::size_t>(tier)] += c;
            ++images[static_cast<std::size_t>(tier)];
        }
    }

    /// Group k as `"name": {"images": ..., "iou": ..., ..., "false_negative": ...}`.
    std::string json_group(std::size_t k) const {
        char buf[320];
        const detect::MaskCounts& c = counts[k];
        std::snprintf(buf, sizeof buf,
                      "\"%s\": {\"images\": %d, \"iou\": %.6f, \"precision\": %.6f, \"recall\": %.6f, "
                      "\"true_positive\": %lld, \"false_positive\": %lld, \"false_negative\": %lld}",
                      kGroups[k], images[k], c.iou(), c.precision(), c.recall(), static_cast<long long>(c.true_positive),
                      static_cast<long long>(c.false_positive), static_cast<long long>(c.false_negative));
        return buf;
    }
};

} // namespace sb::app
