#pragma once
// The simulated PSM's link: the messages both ways and the fixed-capacity
// FIFO that carries each direction with its delay. No heap: capacities are
// part of the types.
#include <array>
#include <cstddef>
#include <cstdint>

#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/robot_link.hpp"

namespace sb::sim {

enum class CommandKind : std::uint8_t { enable, disable, hold, servo_cp, servo_jaw, heartbeat };

/// Host -> controller.
struct CommandMessage {
    CommandKind kind = CommandKind::heartbeat;
    std::uint32_t sequence = 0;
    hal::Pose goal{};     ///< servo_cp
    double jaw_rad = 0.0; ///< servo_jaw
};

/// Controller -> host: the controller's state and measured pose.
struct StatusMessage {
    std::uint32_t sequence = 0;
    hal::OperatingState operating_state = hal::OperatingState::disabled;
    bool is_homed = false;
    bool is_busy = false;
    hal::Pose measured{};
    hal::Timestamp measured_at{};
    double jaw_rad = 0.0;
    std::uint32_t command_gaps = 0; ///< command sequence gaps the controller has seen so far
};

/// A FIFO of messages with their arrival times. Arrival times are kept
/// non-decreasing (a late message holds back the ones behind it, as on an
/// in-order stream), so only the head can be due.
template <class T, std::size_t N>
class DelayQueue {
public:
    static constexpr std::size_t capacity() noexcept { return N; }
    std::size_t size() const noexcept { return size_; }
    bool empty() const noexcept { return size_ == 0; }
    bool full() const noexcept { return size_ == N; }

    /// Appends; false (and nothing changes) when full.
    bool push(const T& message, hal::Timestamp arrival) noexcept {
        if (size_ == N) return false;
        if (size_ > 0 && arrival < last_arrival_) arrival = last_arrival_;
        slots_[(head_ + size_) % N] = Slot{message, arrival};
        last_arrival_ = arrival;
        ++size_;
        return true;
    }
    /// True when the head has arrived by `now`.
    bool due(hal::Timestamp now) const noexcept { return size_ > 0 && slots_[head_].arrival <= now; }
    const T& head() const noexcept { return slots_[head_].message; }
    hal::Timestamp head_arrival() const noexcept { return slots_[head_].arrival; }
    void pop() noexcept {
        if (size_ == 0) return;
        head_ = (head_ + 1) % N;
        --size_;
    }
    void clear() noexcept { head_ = size_ = 0; }

private:
    struct Slot {
        T message{};
        hal::Timestamp arrival{};
    };
    std::array<Slot, N> slots_{};
    std::size_t head_ = 0;
    std::size_t size_ = 0;
    hal::Timestamp last_arrival_{};
};

} // namespace sb::sim
