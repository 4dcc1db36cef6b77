#include "suturebox/hal/can/can_transport.hpp"

#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace sb::hal::can {

namespace {
#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif
} // namespace

Result<std::unique_ptr<SocketCanTransport>> SocketCanTransport::open(const std::string& interface,
                                                                      std::span<const can_filter> filters, std::string& why,
                                                                      std::string_view lock_dir) {
    auto lock = LinkLock::acquire(interface, lock_dir, why);
    if (!lock) return Unexpected<Error>{lock.error()};
    const auto failed = [&](const char* call) {
        why = interface + ": " + call + ": " + std::strerror(errno);
        return fail(Errc::io_error, "the CAN interface cannot be opened");
    };
    const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) return failed("socket(PF_CAN, SOCK_RAW, CAN_RAW)");
    std::unique_ptr<SocketCanTransport> t(new SocketCanTransport(fd));
    t->lock_ = std::move(*lock);
    const int on = 1;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) return failed("CAN_RAW_FD_FRAMES");
    if (!filters.empty() &&
        ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(), static_cast<socklen_t>(filters.size_bytes())) != 0)
        return failed("CAN_RAW_FILTER");
    const can_err_mask_t errors = CAN_ERR_BUSOFF | CAN_ERR_RESTARTED | CAN_ERR_CRTL;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors) != 0) return failed("CAN_RAW_ERR_FILTER");
    if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) return failed("SO_RXQ_OVFL");
    if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on) != 0) return failed("SO_TIMESTAMP");
    ifreq ifr{};
    if (interface.size() >= sizeof ifr.ifr_name) {
        errno = ENAMETOOLONG;
        return failed("interface name");
    }
    std::strncpy(ifr.ifr_name, interface.c_str(), sizeof ifr.ifr_name - 1);
    if (::ioctl(fd, SIOCGIFINDEX, &ifr) != 0) return failed("SIOCGIFINDEX");
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return failed("bind");
    return t;
}

std::unique_ptr<SocketCanTransport> SocketCanTransport::from_fd(int fd) {
    return std::unique_ptr<SocketCanTransport>(new SocketCanTransport(fd));
}

SocketCanTransport::~SocketCanTransport() {
    if (fd_ >= 0) ::close(fd_);
}

Status SocketCanTransport::send(const canfd_frame& frame) noexcept {
    const bool fd_frame = (frame.flags & CANFD_FDF) != 0 || frame.len > CAN_MAX_DLEN;
    const std::size_t size = fd_frame ? CANFD_MTU : CAN_MTU;
    const ssize_t n = ::send(fd_, &frame, size, MSG_DONTWAIT);
    if (n == static_cast<ssize_t>(size)) {
        ++stats_.sent;
        return {};
    }
    if (n < 0 && (errno == ENOBUFS || errno == EAGAIN)) {
        ++stats_.tx_queue_full;
        return fail(Errc::capacity_exceeded, "CAN transmit queue full");
    }
    ++stats_.tx_errors;
    if (bus_ == BusState::bus_off) return fail(Errc::device_fault, "CAN bus off");
    return fail(Errc::io_error, "CAN send failed");
}

void SocketCanTransport::take_control_messages(msghdr& msg, ReceivedFrame& out) noexcept {
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level != SOL_SOCKET) continue;
        if (c->cmsg_type == SO_TIMESTAMP && c->cmsg_len >= CMSG_LEN(sizeof(timeval))) {
            timeval tv;
            std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
            out.has_timestamp = true;
            out.timestamp_ns = static_cast<std::int64_t>(tv.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(tv.tv_usec) * 1000;
        } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
            std::uint32_t drops;
            std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
            stats_.rx_queue_drops = drops;
        }
    }
}

void SocketCanTransport::on_error_frame(const canfd_frame& f) noexcept {
    ++stats_.error_frames;
    if (f.can_id & CAN_ERR_BUSOFF) {
        if (bus_ != BusState::bus_off) ++stats_.bus_off_events;
        bus_ = BusState::bus_off;
    }
    if (f.can_id & CAN_ERR_RESTARTED) {
        ++stats_.restarts;
        bus_ = BusState::active;
    }
    if ((f.can_id & CAN_ERR_CRTL) && (f.data[1] & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)))
        ++stats_.controller_overflows;
}

Result<bool> SocketCanTransport::receive(ReceivedFrame& out) noexcept {
    // Bounded: error frames and malformed datagrams are consumed, at most a
    // fixed number per call, before a data frame or "nothing".
    for (int attempt = 0; attempt < 16; ++attempt) {
        out = ReceivedFrame{};
        iovec iov{&out.frame, sizeof out.frame};
        alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(std::uint32_t))];
        msghdr msg{};
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control;
        msg.msg_controllen = sizeof control;
        const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) return false;
            return fail(Errc::io_error, "CAN receive failed");
        }
        take_control_messages(msg, out);
        if (n != static_cast<ssize_t>(CANFD_MTU) && n != static_cast<ssize_t>(CAN_MTU)) {
            ++stats_.malformed;
            continue;
        }
        if (n == static_cast<ssize_t>(CAN_MTU)) out.frame.flags = 0; // a classic frame: no FD flags, len <= 8
        if (out.frame.can_id & CAN_ERR_FLAG) {
            on_error_frame(out.frame);
            continue;
        }
        if (out.frame.len > CANFD_MAX_DLEN) {
            ++stats_.malformed;
            continue;
        }
        ++stats_.received;
        return true;
    }
    return false; // more is waiting: the next call goes on
}

} // namespace sb::hal::can
