#pragma once
// A CAN bus for tests on a machine without SocketCAN: a socketpair that
// carries whole canfd_frame bytes, the SocketCanTransport on one end (its
// seam, SocketCanTransport::from_fd) and the test, playing the arm or the
// bus, on the other.
#include <catch2/catch.hpp>

#include <sys/socket.h>
#include <unistd.h>

#include <memory>

#include "suturebox/hal/can/can_transport.hpp"

namespace sb::test {

struct CanSocketPair {
    int peer = -1;
    std::unique_ptr<hal::can::SocketCanTransport> transport;
    CanSocketPair() {
        int fds[2];
        REQUIRE(::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK, 0, fds) == 0);
        transport = hal::can::SocketCanTransport::from_fd(fds[0]);
        peer = fds[1];
    }
    ~CanSocketPair() { ::close(peer); }
    CanSocketPair(const CanSocketPair&) = delete;
    CanSocketPair& operator=(const CanSocketPair&) = delete;
    /// Puts a frame on the bus from the peer's side (CANFD_MTU or CAN_MTU bytes).
    void put(const canfd_frame& f, std::size_t size = CANFD_MTU) { REQUIRE(::send(peer, &f, size, 0) == static_cast<ssize_t>(size)); }
    /// Takes what the transport sent, without waiting; false when nothing is there.
    bool take(canfd_frame& f, ssize_t* size = nullptr) {
        const ssize_t n = ::recv(peer, &f, sizeof f, MSG_DONTWAIT);
        if (size) *size = n;
        return n > 0;
    }
};

} // namespace sb::test
