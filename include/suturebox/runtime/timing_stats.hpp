#pragma once
// Always-on timing statistics of the loop: count, min, mean, max and a
// histogram with power-of-two microsecond buckets. Fixed size, updated in
// constant time, no heap: kept for every task and group in every cycle.
#include <array>
#include <bit>
#include <cstdint>
#include <limits>

namespace sb::rt {

inline constexpr int kHistogramBuckets = 24;

struct TimingStats {
    std::uint64_t count = 0;
    std::int64_t min_ns = std::numeric_limits<std::int64_t>::max();
    std::int64_t max_ns = 0;
    std::int64_t sum_ns = 0;
    /// bucket 0: < 1 us; bucket b >= 1: [2^(b-1), 2^b) us; the last bucket
    /// holds everything above.
    std::array<std::uint64_t, kHistogramBuckets> histogram{};

    static int bucket_of(std::int64_t ns) noexcept {
        if (ns < 1000) return 0;
        const auto us = static_cast<std::uint64_t>(ns / 1000);
        const int b = std::bit_width(us); // us in [2^(b-1), 2^b)
        return b < kHistogramBuckets ? b : kHistogramBuckets - 1;
    }
    void add(std::int64_t ns) noexcept {
        if (ns < 0) ns = 0;
        ++count;
        if (ns < min_ns) min_ns = ns;
        if (ns > max_ns) max_ns = ns;
        sum_ns += ns;
        ++histogram[static_cast<std::size_t>(bucket_of(ns))];
    }
    double mean_ns() const noexcept { return count ? static_cast<double>(sum_ns) / static_cast<double>(count) : 0.0; }
    /// An upper bound of the `q`-quantile (0 < q <= 1) from the histogram:
    /// the upper edge of the bucket that holds it, at most max_ns (so a
    /// factor of two at worst; 0 when empty).
    std::int64_t quantile_upper_ns(double q) const noexcept {
        if (count == 0) return 0;
        const auto rank = static_cast<std::uint64_t>(q * static_cast<double>(count) + 0.999999);
        std::uint64_t seen = 0;
        for (int b = 0; b < kHistogramBuckets; ++b) {
            seen += histogram[static_cast<std::size_t>(b)];
            if (seen >= rank && b < kHistogramBuckets - 1) {
                const std::int64_t upper = (std::int64_t{1} << b) * 1000;
                return upper < max_ns ? upper : max_ns;
            }
        }
        return max_ns;
    }
};

} // namespace sb::rt
