#pragma once
// The simulator's one random number generator. std::*_distribution are not
// specified bit for bit by the standard (libstdc++ and libc++ differ), so
// the simulator draws only through this: xoshiro256** seeded by splitmix64,
// and distributions written out here. Same seed -> same numbers, on every
// compiler and architecture.
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace sb::sim {

/// splitmix64 step: also the hash the renderer uses for per-pixel noise.
constexpr std::uint64_t splitmix64(std::uint64_t& state) noexcept {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/// Stateless 64-bit hash of a key (splitmix64 finaliser).
constexpr std::uint64_t hash64(std::uint64_t key) noexcept {
    std::uint64_t s = key;
    return splitmix64(s);
}

/// FNV-1a: the simulator's one digest of bytes (the physics state hash,
/// image and sequence digests). Fold `n` bytes into `h`, starting from
/// kFnvOffset.
inline constexpr std::uint64_t kFnvOffset = 0xCBF29CE484222325ull;
inline std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) noexcept {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001B3ull;
    return h;
}

class Rng {
public:
    explicit constexpr Rng(std::uint64_t seed) noexcept {
        std::uint64_t sm = seed;
        for (auto& w : s_) w = splitmix64(sm);
    }

    constexpr std::uint64_t next_u64() noexcept {
        const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
        const std::uint64_t t = s_[1] << 17;
        s_[2] ^= s_[0];
        s_[3] ^= s_[1];
        s_[1] ^= s_[2];
        s_[0] ^= s_[3];
        s_[2] ^= t;
        s_[3] = rotl(s_[3], 45);
        return result;
    }

    /// Uniform in [0, 1), 53 bits.
    double uniform() noexcept { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
    /// Uniform in [lo, hi).
    double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
    /// Uniform integer in [lo, hi] (inclusive); lo <= hi.
    int uniform_int(int lo, int hi) noexcept {
        const auto span = static_cast<std::uint64_t>(static_cast<std::int64_t>(hi) - lo + 1);
        return lo + static_cast<int>(next_u64() % span);
    }
    /// Standard normal (Box-Muller; the second value is discarded so the
    /// stream position does not depend on call history).
    double normal() noexcept {
        double u1 = uniform();
        if (u1 < 1e-300) u1 = 1e-300;
        const double u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }
    double normal(double mean, double sigma) noexcept { return mean + sigma * normal(); }
    bool chance(double p) noexcept { return uniform() < p; }

    /// An independent generator for a sub-task (e.g. one per frame), so
    /// adding draws in one place does not shift every later number.
    Rng fork(std::uint64_t salt) noexcept { return Rng(next_u64() ^ hash64(salt)); }

private:
    static constexpr std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
    std::uint64_t s_[4] = {};
};

} // namespace sb::sim
