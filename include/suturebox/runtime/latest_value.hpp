#pragma once
// LatestValue<T>: one writer publishes, any reader takes the newest whole
// value, never a torn one, without locks or waiting (a sequence lock).
//
// It carries values between rate groups that may run on different threads
// in real-time mode (the arm's measured pose from the fast group to the
// tail-shortening task, the task's arm target back to the fast group). The
// writer never waits; a reader retries a bounded number of times when a
// write overlapped its copy and reports failure after that, so neither side
// can be held up by the other. T's bytes are stored as relaxed atomic
// words, so the copy itself is free of data races.
#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace sb::rt {

template <class T>
class LatestValue {
    static_assert(std::is_trivially_copyable_v<T>, "LatestValue carries plain values");

public:
    static constexpr int kReadAttempts = 8;

    /// Single writer.
    void publish(const T& value) noexcept {
        const std::uint64_t s = seq_.load(std::memory_order_relaxed);
        seq_.store(s + 1, std::memory_order_relaxed); // odd: a write is under way
        std::atomic_thread_fence(std::memory_order_release);
        std::array<std::uint64_t, kWords> w{};
        std::memcpy(w.data(), &value, sizeof(T));
        for (std::size_t i = 0; i < kWords; ++i) words_[i].store(w[i], std::memory_order_relaxed);
        seq_.store(s + 2, std::memory_order_release);
    }

    /// The newest value; false when nothing was published yet or every
    /// attempt overlapped a write (then `out` is unchanged).
    bool read(T& out) const noexcept {
        for (int attempt = 0; attempt < kReadAttempts; ++attempt) {
            const std::uint64_t s0 = seq_.load(std::memory_order_acquire);
            if (s0 == 0) return false;
            if (s0 & 1u) continue;
            std::array<std::uint64_t, kWords> w{};
            for (std::size_t i = 0; i < kWords; ++i) w[i] = words_[i].load(std::memory_order_relaxed);
            std::atomic_thread_fence(std::memory_order_acquire);
            if (seq_.load(std::memory_order_relaxed) != s0) continue;
            std::memcpy(static_cast<void*>(&out), w.data(), sizeof(T));
            return true;
        }
        return false;
    }

    /// Values published so far.
    std::uint64_t published() const noexcept { return seq_.load(std::memory_order_acquire) / 2; }

private:
    static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;
    std::atomic<std::uint64_t> seq_{0};
    std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

} // namespace sb::rt
