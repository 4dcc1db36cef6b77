// The drivers against a real Linux kernel: SocketCAN on a vcan interface,
// /dev/watchdog from softdog, and V4L2 capture from vivid (the kernel's
// virtual video driver). The development machines' kernel has none of
// these, so this binary runs inside a qemu VM that tools/vm/kernel-tests.sh
// boots with Debian's kernel; the unit tests cover the same drivers through
// their seams. It expects what the VM's init sets up: vcan0 (CAN FD MTU,
// up), softdog loaded with soft_noboot=1 (an expiry is logged, not a
// reboot), vivid's capture device at /dev/video0, /dev/kmsg, and /run/lock
// for the link locks.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <string>
#include <thread>

#include "suturebox/camera/v4l2_source.hpp"
#include "suturebox/camera/yuyv.hpp"
#include "suturebox/hal/can/can_transport.hpp"
#include "suturebox/hal/can/dvrk_can_link.hpp"
#include "suturebox/hal/can/dvrk_protocol.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/linux_watchdog.hpp"

namespace {

using sb::hal::Timestamp;
using sb::hal::can::ReceivedFrame;
using sb::hal::can::SocketCanTransport;

constexpr const char* kCan = "vcan0";
constexpr const char* kWatchdog = "/dev/watchdog";
constexpr const char* kVideo = "/dev/video0";

Timestamp now() { return sb::hal::MonotonicClock{}.now(); }

std::unique_ptr<SocketCanTransport> open_can(std::span<const can_filter> filters,
                                             const char* lock_dir = sb::hal::kDefaultLinkLockDir) {
    std::string why;
    auto t = SocketCanTransport::open(kCan, filters, why, lock_dir);
    INFO(why);
    REQUIRE(t.has_value());
    return std::move(*t);
}

/// The other end of the bus (another node, the simulated arm) stands for
/// another machine: its link lock lives apart from this host's, or this
/// host's lock would refuse it.
std::unique_ptr<SocketCanTransport> open_other_node(std::span<const can_filter> filters) {
    constexpr const char* kOtherNodeLockDir = "/tmp/other-node-lock";
    ::mkdir(kOtherNodeLockDir, 0755);
    return open_can(filters, kOtherNodeLockDir);
}

canfd_frame fd_frame(canid_t id, std::uint8_t len, std::uint8_t seed) {
    canfd_frame f{};
    f.can_id = id;
    f.len = len;
    f.flags = CANFD_BRS;
    for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + i);
    return f;
}

/// Reads everything waiting on `t`; returns the number of data frames.
int drain(SocketCanTransport& t) {
    int n = 0;
    ReceivedFrame rx;
    for (;;) {
        auto r = t.receive(rx);
        REQUIRE(r.has_value());
        if (!*r) return n;
        ++n;
    }
}

/// Everything the kernel logged since `fd` was opened (non-blocking /dev/kmsg).
std::string read_kmsg(int fd) {
    std::string all;
    char buf[2048];
    for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n > 0) {
            all.append(buf, static_cast<std::size_t>(n));
            continue;
        }
        if (n < 0 && errno == EPIPE) continue; // records overwritten: read on
        return all;
    }
}

int open_kmsg_at_end() {
    const int fd = ::open("/dev/kmsg", O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    REQUIRE(fd >= 0);
    REQUIRE(::lseek(fd, 0, SEEK_END) >= 0);
    return fd;
}

void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

} // namespace

TEST_CASE("kernel CAN: FD frames go out on vcan and come back through the receive filter, with timestamps") {
    const can_filter only_0x123[] = {{0x123, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG}};
    auto sender = open_other_node({});
    auto receiver = open_can(only_0x123);

    REQUIRE(sender->send(fd_frame(0x124, 64, 7))); // filtered out at the receiver
    REQUIRE(sender->send(fd_frame(0x123, 64, 1)));
    REQUIRE(sender->send(fd_frame(0x123, 12, 50))); // CAN FD length 12

    ReceivedFrame rx;
    auto r = receiver->receive(rx);
    REQUIRE(r.has_value());
    REQUIRE(*r);
    CHECK(rx.frame.can_id == 0x123u);
    CHECK(rx.frame.len == 64);
    CHECK(rx.frame.data[0] == 1);
    CHECK(rx.frame.data[63] == 64);
    CHECK(rx.has_timestamp);
    CHECK(rx.timestamp_ns > 0);
    r = receiver->receive(rx);
    REQUIRE(r.has_value());
    REQUIRE(*r);
    CHECK(rx.frame.len == 12);
    CHECK(rx.frame.data[11] == 61);
    r = receiver->receive(rx);
    REQUIRE(r.has_value());
    CHECK_FALSE(*r); // 0x124 never arrived; the socket is non-blocking
    CHECK(receiver->stats().received == 2);
    CHECK(sender->stats().sent == 3);
    CHECK(receiver->stats().malformed == 0);
}

TEST_CASE("kernel CAN: a classic CAN frame from another node is received") {
    auto receiver = open_can({});
    const int peer = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
    REQUIRE(peer >= 0);
    ifreq ifr{};
    std::strncpy(ifr.ifr_name, kCan, sizeof ifr.ifr_name - 1);
    REQUIRE(::ioctl(peer, SIOCGIFINDEX, &ifr) == 0);
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    REQUIRE(::bind(peer, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
    can_frame classic{};
    classic.can_id = 0x201;
    classic.len = 8;
    for (int i = 0; i < 8; ++i) classic.data[i] = static_cast<__u8>(0xA0 + i);
    REQUIRE(::write(peer, &classic, sizeof classic) == static_cast<ssize_t>(sizeof classic));
    ::close(peer);

    ReceivedFrame rx;
    auto r = receiver->receive(rx);
    REQUIRE(r.has_value());
    REQUIRE(*r);
    CHECK(rx.frame.can_id == 0x201u);
    CHECK(rx.frame.len == 8);
    CHECK(rx.frame.data[7] == 0xA7);
}

TEST_CASE("kernel CAN: a receiver that falls behind loses frames to the kernel's queue, and SO_RXQ_OVFL counts every one") {
    auto sender = open_other_node({});
    auto receiver = open_can({});
    // Far more than a default receive buffer holds; nobody reads meanwhile.
    constexpr int kBurst = 4000;
    for (int i = 0; i < kBurst; ++i) {
        const auto s = sender->send(fd_frame(0x300, 64, static_cast<std::uint8_t>(i)));
        // The sender's own queue may fill (ENOBUFS): counted, not an error.
        if (!s) REQUIRE(s.error().code == sb::Errc::capacity_exceeded);
        if (!s) sleep_ms(1);
    }
    const auto sent = sender->stats().sent;
    REQUIRE(sent > 0);
    const int received = drain(*receiver);
    CHECK(received > 0);
    CHECK(static_cast<std::uint64_t>(received) < sent);
    // The kernel reports its drop counter with each frame it queues (the
    // SO_RXQ_OVFL control message), so the frames queued before the
    // overflow say 0 and the count arrives with the next frame: one more
    // frame once the receiver has caught up.
    CHECK(receiver->stats().rx_queue_drops == 0);
    REQUIRE(sender->send(fd_frame(0x301, 8, 0)));
    CHECK(drain(*receiver) == 1);
    INFO("sent " << sent << ", received " << received << ", kernel drops " << receiver->stats().rx_queue_drops
                 << ", tx queue full " << sender->stats().tx_queue_full);
    // Nothing is lost silently: every frame sent was received or counted.
    CHECK(receiver->stats().rx_queue_drops > 0);
    CHECK(static_cast<std::uint64_t>(received) + receiver->stats().rx_queue_drops == sent);
}

TEST_CASE("kernel CAN: the dVRK link and a simulated arm node talk over vcan, through the kernel's filters") {
    using namespace sb::hal::can;
    using sb::hal::OperatingState;
    constexpr int kNode = 3;
    constexpr canid_t kExact = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    const can_filter host_filters[] = {{kStatus + kNode, kExact}, {kHeartbeat + kNode, kExact}, {kEmergency + kNode, kExact}};
    const can_filter arm_filters[] = {{kServoCp + kNode, kExact}, {kStateCommand + kNode, kExact}, {kHostHeartbeat, kExact}};
    auto host = open_can(host_filters);
    auto arm = open_other_node(arm_filters);
    DvrkCanLink link(*host, kNode, sb::LengthUnit::mm);
    REQUIRE(link.open());

    // The arm: heartbeat, then status frames 1, 2 and 4 (3 lost), and a
    // status of another node that the host's filters keep out.
    REQUIRE(arm->send(encode_heartbeat(kNode, OperatingState::enabled)));
    ArmStatus status;
    status.state = OperatingState::enabled;
    status.homed = true;
    status.pose.position = Eigen::Vector3d(10.0, -5.0, 120.0);
    for (std::uint16_t seq : {1, 2, 4}) {
        status.sequence = seq;
        REQUIRE(arm->send(encode_status(kNode, status)));
    }
    REQUIRE(arm->send(encode_status(kNode + 1, status)));
    auto state = link.poll(now());
    CHECK(state.operating_state == OperatingState::enabled);
    CHECK(state.is_homed);
    CHECK(state.messages_dropped == 1);
    CHECK(link.counters().status_frames == 3);
    CHECK(link.counters().heartbeat_frames == 1);
    CHECK(link.counters().foreign_frames == 0); // filtered by the kernel
    const auto measured = link.measured_cp();
    CHECK(measured.is_fresh);
    CHECK((measured.pose.position - Eigen::Vector3d(10.0, -5.0, 120.0)).norm() < 1e-4);

    // The host: a set-point, a hold and a heartbeat reach the arm intact.
    sb::hal::Pose goal;
    goal.position = Eigen::Vector3d(10.0, -5.0, 121.0);
    REQUIRE(link.servo_cp(goal));
    REQUIRE(link.hold());
    REQUIRE(link.heartbeat(now()));
    ReceivedFrame rx;
    auto r = arm->receive(rx);
    REQUIRE((r.has_value() && *r));
    const auto servo = decode_servo_cp(rx.frame); // the CRC is checked here
    REQUIRE(servo.has_value());
    CHECK(servo->sequence == 0);
    CHECK(std::abs(servo->goal.position.z() - 121.0) < 1e-4);
    r = arm->receive(rx);
    REQUIRE((r.has_value() && *r));
    const auto hold = decode_state_command(rx.frame);
    REQUIRE(hold.has_value());
    CHECK(hold->request == StateRequest::hold);
    CHECK(hold->sequence == 1);
    r = arm->receive(rx);
    REQUIRE((r.has_value() && *r));
    CHECK(classify(rx.frame, kNode) == FrameKind::host_heartbeat);

    // An emergency from the arm puts the link in FAULT.
    REQUIRE(arm->send(encode_emergency(kNode, {0x5000, 0x01, OperatingState::fault, 7})));
    state = link.poll(now());
    CHECK(state.operating_state == OperatingState::fault);
    CHECK(link.counters().last_emergency.detail == 7u);
}

TEST_CASE("kernel CAN: an interface that does not exist is refused by name") {
    std::string why;
    auto t = SocketCanTransport::open("nocan0", {}, why);
    CHECK_FALSE(t.has_value());
    CHECK(why.find("nocan0") != std::string::npos);
    CHECK(why.find("SIOCGIFINDEX") != std::string::npos);
}

TEST_CASE("kernel CAN: a second opener of vcan0 is refused by the link lock until the first closes") {
    std::string why;
    {
        auto first = open_can({});
        auto second = SocketCanTransport::open(kCan, {}, why);
        REQUIRE_FALSE(second.has_value());
        CHECK(second.error().code == sb::Errc::busy);
        CHECK(why.find("vcan0: the link is already held (pid ") == 0);
        CHECK(why.find("/run/lock/suturebox-vcan0.lock") != std::string::npos);
    }
    auto again = SocketCanTransport::open(kCan, {}, why);
    INFO(why);
    CHECK(again.has_value());
}

TEST_CASE("kernel watchdog: softdog takes the timeout, is kept alive by kicks, and a magic close stops it") {
    const int kmsg = open_kmsg_at_end();
    {
        sb::hal::LinuxWatchdog wd(kWatchdog);
        const auto armed = wd.arm(1'500'000'000); // 1.5 s: whole seconds, rounded up
        INFO(wd.last_error());
        REQUIRE(armed);
        CHECK(wd.granted_timeout_s() == 2);
        for (int i = 0; i < 8; ++i) { // 4 s of kicks, twice the timeout
            sleep_ms(500);
            REQUIRE(wd.kick(now()));
        }
        REQUIRE(wd.disarm());
    }
    sleep_ms(3000); // past the timeout: a running watchdog would have fired
    const std::string log = read_kmsg(kmsg);
    INFO(log);
    CHECK(log.find("softdog") == std::string::npos);
    ::close(kmsg);
}

TEST_CASE("kernel watchdog: a program that ends without the magic close leaves the watchdog running, and it fires") {
    const int kmsg = open_kmsg_at_end();
    {
        sb::hal::LinuxWatchdog wd(kWatchdog);
        REQUIRE(wd.arm(1'000'000'000));
        CHECK(wd.granted_timeout_s() == 1);
    } // destroyed without disarm(): as if the control program crashed
    std::string log;
    for (int i = 0; i < 40 && log.find("softdog") == std::string::npos; ++i) {
        sleep_ms(100);
        log += read_kmsg(kmsg);
    }
    INFO(log);
    CHECK(log.find("softdog") != std::string::npos); // "Triggered - Reboot ignored" (soft_noboot)
    ::close(kmsg);
}

TEST_CASE("kernel watchdog: a device that does not exist is refused by name") {
    sb::hal::LinuxWatchdog wd("/dev/nowatchdog");
    CHECK_FALSE(wd.arm(1'000'000'000));
    CHECK(wd.last_error().find("/dev/nowatchdog") != std::string::npos);
}

TEST_CASE("kernel V4L2: vivid streams YUYV 1280x720 through mmap buffers, frame by frame, within the deadline") {
    sb::camera::V4l2FrameSource source(kVideo, 1280, 720, 30);
    const auto started = source.start();
    INFO(source.last_error());
    REQUIRE(started);
    sb::ImageBuffer left(640, 720, sb::PixelFormat::rgb8), right(640, 720, sb::PixelFormat::rgb8);
    std::uint32_t last_sequence = 0;
    std::int64_t last_time = 0;
    for (int i = 0; i < 6; ++i) {
        sb::camera::RawFrame raw;
        REQUIRE(source.next(now() + 2'000'000'000, raw) == sb::camera::SourceStatus::frame);
        CHECK(raw.bytes == 1280u * 720u * 2u);
        if (i > 0) {
            CHECK(raw.sequence > last_sequence);
            CHECK(raw.capture_time.ns > last_time);
        }
        last_sequence = raw.sequence;
        last_time = raw.capture_time.ns;
        // The driver's own conversion path on the device's bytes.
        REQUIRE(sb::camera::split_yuyv_side_by_side(raw.data, raw.bytes, 1280, 720, left.view(), right.view()));
        source.release();
    }
    // The deadline bounds the wait: just after a frame, a 5 ms deadline
    // (a 30 fps device has none ready) returns a timeout, not a late frame.
    sb::camera::RawFrame raw;
    REQUIRE(source.next(now() + 2'000'000'000, raw) == sb::camera::SourceStatus::frame);
    source.release();
    const Timestamp t0 = now();
    const auto status = source.next(t0 + 5'000'000, raw);
    const std::int64_t waited = now() - t0;
    if (status == sb::camera::SourceStatus::frame) source.release();
    CHECK(status == sb::camera::SourceStatus::timeout);
    CHECK(waited < 200'000'000); // generous: the VM is emulated
    source.stop();
}

TEST_CASE("kernel V4L2: a consumer slower than the camera gets the newest frame, the older ones skipped and shown as a sequence gap") {
    // Before, next() took the oldest queued buffer: a slower consumer then
    // saw frames ever older, each behind a gap, until the queue was full.
    sb::camera::V4l2FrameSource source(kVideo, 1280, 720, 30, 4);
    const auto started = source.start();
    INFO(source.last_error());
    REQUIRE(started);
    // The device's own period, as this (emulated) machine runs it.
    sb::camera::RawFrame raw;
    REQUIRE(source.next(now() + 2'000'000'000, raw) == sb::camera::SourceStatus::frame);
    const std::int64_t t0 = raw.capture_time.ns;
    source.release();
    REQUIRE(source.next(now() + 2'000'000'000, raw) == sb::camera::SourceStatus::frame);
    const std::int64_t period = std::max<std::int64_t>(raw.capture_time.ns - t0, 1'000'000);
    const std::uint32_t last = raw.sequence;
    source.release();
    // Six periods away: every buffer fills with a newer frame.
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<std::int64_t>(6 * period, 3'000'000'000)));
    const Timestamp asked = now();
    REQUIRE(source.next(now() + 2'000'000'000, raw) == sb::camera::SourceStatus::frame);
    INFO("period " << period << " ns, sequence " << last << " -> " << raw.sequence);
    CHECK(raw.sequence >= last + 3);
    CHECK(source.frames_skipped() >= 2);
    // The newest queued frame, not the oldest (about 5 periods old).
    CHECK(asked.ns - raw.capture_time.ns < 3 * period);
    source.release();
    source.stop();
}

TEST_CASE("kernel V4L2: a format the device does not offer and a missing device are refused by name") {
    sb::camera::V4l2FrameSource zed_size(kVideo, 2560, 720, 60); // vivid's webcam has no 2560x720
    CHECK_FALSE(zed_size.start());
    INFO(zed_size.last_error());
    CHECK(zed_size.last_error().find(kVideo) != std::string::npos);
    CHECK(zed_size.last_error().find("2560x720") != std::string::npos);

    sb::camera::V4l2FrameSource missing("/dev/video9", 1280, 720, 30);
    CHECK_FALSE(missing.start());
    CHECK(missing.last_error().find("/dev/video9") != std::string::npos);
}
