#pragma once
// CAN FD transport: `canfd_frame`s in and out of a raw SocketCAN socket,
// non-blocking, with receive filters, error frames (bus-off, restart,
// controller overflow), the kernel's receive-overflow drop counter
// (SO_RXQ_OVFL), receive timestamps and a full transmit queue (ENOBUFS)
// reported as such. The codec (dvrk_protocol.hpp) is separate.
//
// open() first takes the interface's LinkLock (link_lock.hpp) and keeps it
// until the transport is destroyed, after its socket is closed: a second
// opener of the same interface, in this process or another, is refused
// before it creates a socket, so two instances never drive one arm.
//
// SocketCanTransport::from_fd() is the seam: any socket that carries whole
// `canfd_frame`s as datagrams (a socketpair in the tests; this machine's
// kernel has no SocketCAN) runs the same receive and send paths; it names
// no interface and takes no lock.
#include <linux/can.h>
#include <sys/socket.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/link_lock.hpp"

namespace sb::hal::can {

enum class BusState : std::uint8_t { active, bus_off };

struct ReceivedFrame {
    canfd_frame frame{};
    bool has_timestamp = false;
    std::int64_t timestamp_ns = 0; ///< the kernel's receive time (CLOCK_REALTIME), when has_timestamp
};

struct TransportStats {
    std::uint64_t sent = 0;
    std::uint64_t tx_queue_full = 0;   ///< sends refused with ENOBUFS / EAGAIN
    std::uint64_t tx_errors = 0;       ///< other send failures
    std::uint64_t received = 0;        ///< data frames handed out
    std::uint64_t malformed = 0;       ///< datagrams of neither CAN_MTU nor CANFD_MTU bytes
    std::uint64_t error_frames = 0;
    std::uint64_t bus_off_events = 0;
    std::uint64_t restarts = 0;
    std::uint64_t controller_overflows = 0; ///< error frames reporting a controller RX overflow
    /// The kernel's SO_RXQ_OVFL counter (cumulative). The kernel attaches it
    /// to each frame it queues, so drops show here with the first frame
    /// received after them (checked on a real kernel: tests/kernel).
    std::uint32_t rx_queue_drops = 0;
};

class CanTransport {
public:
    virtual ~CanTransport() = default;
    /// Non-blocking. capacity_exceeded: the transmit queue is full (the frame
    /// is not sent; the caller's next cycle sends fresh data).
    virtual Status send(const canfd_frame& frame) noexcept = 0;
    /// Non-blocking: true with a data frame in `out`, false when nothing is
    /// waiting. Error frames update bus_state() and stats() and are not
    /// handed out.
    virtual Result<bool> receive(ReceivedFrame& out) noexcept = 0;
    virtual BusState bus_state() const noexcept = 0;
    virtual const TransportStats& stats() const noexcept = 0;
};

class SocketCanTransport final : public CanTransport {
public:
    /// Takes the link lock of `interface` (e.g. "can0") in `lock_dir`, then
    /// opens a raw CAN FD socket on it, receiving only `filters` (empty:
    /// everything) and the error frames. Start-up only. Errors name the
    /// interface and the call; a held lock (Errc::busy) also names the lock
    /// file and its holder's PID. A failed open holds no lock.
    static Result<std::unique_ptr<SocketCanTransport>> open(const std::string& interface, std::span<const can_filter> filters,
                                                            std::string& why,
                                                            std::string_view lock_dir = kDefaultLinkLockDir);
    /// The seam: takes over `fd`, a non-blocking datagram socket carrying
    /// whole frames.
    static std::unique_ptr<SocketCanTransport> from_fd(int fd);
    ~SocketCanTransport() override;

    Status send(const canfd_frame& frame) noexcept override;
    Result<bool> receive(ReceivedFrame& out) noexcept override;
    BusState bus_state() const noexcept override { return bus_; }
    const TransportStats& stats() const noexcept override { return stats_; }

    /// Reads the control messages of one received datagram (timestamp,
    /// SO_RXQ_OVFL); public for its unit test.
    void take_control_messages(msghdr& msg, ReceivedFrame& out) noexcept;

private:
    explicit SocketCanTransport(int fd) noexcept : fd_(fd) {}
    void on_error_frame(const canfd_frame& f) noexcept;
    LinkLock lock_; ///< released after the socket is closed (the destructor's body)
    int fd_ = -1;
    BusState bus_ = BusState::active;
    TransportStats stats_{};
};

} // namespace sb::hal::can
