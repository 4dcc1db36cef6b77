// The dVRK link over CAN FD: the codec, the transport through its seam (a
// socketpair carrying real canfd_frame bytes; this machine's kernel has no
// SocketCAN), and the RobotLink on top, with a test playing the arm.
#include <catch2/catch.hpp>

#include <linux/can/error.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "can_socketpair.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/hal/can/dvrk_can_link.hpp"

using namespace sb::hal::can;
using sb::hal::OperatingState;
using sb::hal::Pose;
using sb::hal::Timestamp;

namespace {

Pose pose_at(double x, double y, double z) {
    Pose p;
    p.position = {x, y, z};
    p.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
    return p;
}

using Bus = sb::test::CanSocketPair;

} // namespace

TEST_CASE("CAN codec: every frame round-trips and the CRC covers payload and identifier") {
    const Pose goal = pose_at(1.5, -2.25, 120.0);
    const canfd_frame servo = encode_servo_cp(3, 41, 123456, goal, 0.4);
    CHECK(servo.can_id == kServoCp + 3);
    CHECK(servo.len == kServoLength);
    CHECK((servo.flags & CANFD_FDF) != 0);
    CHECK(classify(servo, 3) == FrameKind::servo_cp);
    CHECK(classify(servo, 4) == FrameKind::unknown);
    auto c = decode_servo_cp(servo);
    REQUIRE(c.has_value());
    CHECK(c->sequence == 41);
    CHECK(c->host_time_us == 123456);
    CHECK((c->goal.position - goal.position).norm() < 1e-5);
    CHECK(c->goal.orientation.angularDistance(goal.orientation) < 1e-6);
    CHECK(c->jaw_rad == Approx(0.4));

    ArmStatus s;
    s.sequence = 65535;
    s.state = OperatingState::enabled;
    s.homed = true;
    s.pose = goal;
    auto back = decode_status(encode_status(3, s));
    REQUIRE(back.has_value());
    CHECK(back->sequence == 65535);
    CHECK(back->state == OperatingState::enabled);
    CHECK(back->homed);
    CHECK_FALSE(back->busy);

    auto st = decode_state_command(encode_state_command(3, 9, StateRequest::hold));
    REQUIRE(st.has_value());
    CHECK(st->request == StateRequest::hold);
    CHECK(decode_heartbeat(encode_heartbeat(3, OperatingState::paused)).value() == OperatingState::paused);
    Emergency e{0x8130, 0x11, OperatingState::fault, 77};
    auto eb = decode_emergency(encode_emergency(3, e));
    REQUIRE(eb.has_value());
    CHECK(eb->code == 0x8130);
    CHECK(eb->detail == 77);

    SECTION("a flipped payload bit") {
        canfd_frame bad = servo;
        bad.data[13] ^= 0x04;
        CHECK(decode_servo_cp(bad).error().code == sb::Errc::format_error);
    }
    SECTION("a frame on the wrong identifier") {
        canfd_frame moved = encode_status(3, s);
        moved.can_id = kStatus + 4;
        CHECK(decode_status(moved).error().code == sb::Errc::format_error);
    }
    SECTION("a wrong length") {
        canfd_frame short_frame = servo;
        short_frame.len = 32;
        CHECK(decode_servo_cp(short_frame).error().code == sb::Errc::format_error);
    }
    SECTION("non-finite values are refused even with a good CRC") {
        ArmStatus nan_status = s;
        nan_status.pose.position.x() = std::nan("");
        CHECK(decode_status(encode_status(3, nan_status)).error().code == sb::Errc::format_error);
    }
    // CRC-16/CCITT-FALSE over the identifier's 4 bytes and the payload:
    // over 00 00 00 00 "123456789" it is 0x19CF (an independent Python
    // implementation of the same CRC; over "123456789" alone, the standard
    // check value, it is 0x29B1).
    const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    CHECK(frame_crc(0, check, 9) == 0x19CF);
    CHECK(frame_crc(1, check, 9) != 0x19CF);
}

TEST_CASE("CAN transport: real canfd_frame bytes through the seam, non-blocking both ways") {
    Bus bus;
    ReceivedFrame rx;
    CHECK(bus.transport->receive(rx).value() == false); // nothing waiting: does not block
    REQUIRE(bus.transport->send(encode_servo_cp(3, 1, 0, pose_at(0, 0, 100), 0.0)));
    canfd_frame f;
    ssize_t n = 0;
    REQUIRE(bus.take(f, &n));
    CHECK(n == static_cast<ssize_t>(CANFD_MTU));
    CHECK(decode_servo_cp(f).has_value());
    REQUIRE(bus.transport->send(encode_host_heartbeat(5)));
    REQUIRE(bus.take(f, &n));
    CHECK(n == static_cast<ssize_t>(CAN_MTU)); // classic frames go out as can_frame
    CHECK(f.data[0] == 5);

    bus.put(encode_heartbeat(3, OperatingState::enabled), CAN_MTU);
    REQUIRE(bus.transport->receive(rx).value());
    CHECK(rx.frame.len == 1);
    CHECK(bus.transport->stats().received == 1);
}

TEST_CASE("CAN transport: error frames report bus-off and restart, and malformed datagrams are dropped") {
    Bus bus;
    canfd_frame err{};
    err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
    err.len = CAN_ERR_DLC;
    bus.put(err, CAN_MTU);
    std::uint8_t junk[5] = {1, 2, 3, 4, 5};
    REQUIRE(::send(bus.peer, junk, sizeof junk, 0) == 5);
    ReceivedFrame rx;
    CHECK(bus.transport->receive(rx).value() == false);
    CHECK(bus.transport->bus_state() == BusState::bus_off);
    CHECK(bus.transport->stats().bus_off_events == 1);
    CHECK(bus.transport->stats().malformed == 1);
    err.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
    bus.put(err, CAN_MTU);
    err.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
    err.data[1] = CAN_ERR_CRTL_RX_OVERFLOW;
    bus.put(err, CAN_MTU);
    CHECK(bus.transport->receive(rx).value() == false);
    CHECK(bus.transport->bus_state() == BusState::active);
    CHECK(bus.transport->stats().restarts == 1);
    CHECK(bus.transport->stats().controller_overflows == 1);
    CHECK(bus.transport->stats().error_frames == 3);
}

TEST_CASE("CAN transport: a full transmit queue is reported, not waited on") {
    Bus bus;
    // Nobody reads the peer: the queue fills and sends are refused at once.
    int refused = 0;
    for (int i = 0; i < 100000 && refused == 0; ++i)
        if (!bus.transport->send(encode_servo_cp(3, static_cast<std::uint16_t>(i), 0, pose_at(0, 0, 100), 0.0)))
            ++refused;
    CHECK(refused == 1);
    CHECK(bus.transport->stats().tx_queue_full == 1);
    CHECK(bus.transport->send(encode_host_heartbeat(0)).error().code == sb::Errc::capacity_exceeded);
}

TEST_CASE("CAN transport: the kernel's receive-overflow counter and timestamps are read from the control messages") {
    Bus bus;
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t)) + CMSG_SPACE(sizeof(timeval))] = {};
    msghdr msg{};
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    cmsghdr* c = CMSG_FIRSTHDR(&msg);
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = 40; // SO_RXQ_OVFL
    c->cmsg_len = CMSG_LEN(sizeof(std::uint32_t));
    const std::uint32_t drops = 7;
    std::memcpy(CMSG_DATA(c), &drops, sizeof drops);
    c = CMSG_NXTHDR(&msg, c);
    c->cmsg_level = SOL_SOCKET;
    c->cmsg_type = SO_TIMESTAMP;
    c->cmsg_len = CMSG_LEN(sizeof(timeval));
    const timeval tv{12, 345};
    std::memcpy(CMSG_DATA(c), &tv, sizeof tv);
    ReceivedFrame rx;
    bus.transport->take_control_messages(msg, rx);
    CHECK(bus.transport->stats().rx_queue_drops == 7);
    CHECK(rx.has_timestamp);
    CHECK(rx.timestamp_ns == 12'000'345'000);
}

TEST_CASE("the dVRK CAN link: status, heartbeat and emergency frames drive the state, and commands carry sequence and CRC") {
    Bus bus;
    DvrkCanLink link(*bus.transport, 3, sb::LengthUnit::mm);
    REQUIRE(link.open());
    ArmStatus s;
    s.state = OperatingState::enabled;
    s.homed = true;
    s.pose = pose_at(1, 2, 110);
    for (std::uint16_t seq : {10, 11, 14}) { // 12 and 13 lost on the bus
        s.sequence = seq;
        bus.put(encode_status(3, s));
    }
    bus.put(encode_status(4, s));           // another arm's
    canfd_frame corrupt = encode_status(3, s);
    corrupt.data[20] ^= 1;
    bus.put(corrupt);
    auto state = link.poll(Timestamp{5'000'000});
    CHECK(state.operating_state == OperatingState::enabled);
    CHECK(state.is_homed);
    CHECK(state.last_message_at == Timestamp{5'000'000});
    CHECK(state.messages_dropped == 2);
    CHECK(link.counters().status_frames == 3);
    CHECK(link.counters().foreign_frames == 1);
    CHECK(link.counters().corrupt_frames == 1);
    auto m = link.measured_cp();
    CHECK(m.is_fresh);
    CHECK((m.pose.position - Eigen::Vector3d(1, 2, 110)).norm() < 1e-5);
    CHECK_FALSE(link.measured_cp().is_fresh); // nothing new since

    // Commands: servo_cp, hold, heartbeat, in order, sequence counting up.
    sb::diag::AllocCounterScope scope;
    REQUIRE(link.servo_cp(pose_at(1, 2, 111)));
    REQUIRE(link.hold());
    REQUIRE(link.heartbeat(Timestamp{6'000'000}));
    (void)link.poll(Timestamp{6'000'000});
    CHECK(scope.thread_allocations() == 0);
    canfd_frame f;
    REQUIRE(bus.take(f));
    auto servo = decode_servo_cp(f);
    REQUIRE(servo.has_value());
    CHECK(servo->sequence == 0);
    CHECK(std::abs(servo->goal.position.z() - 111.0) < 1e-4);
    REQUIRE(bus.take(f));
    auto hold = decode_state_command(f);
    REQUIRE(hold.has_value());
    CHECK(hold->sequence == 1);
    CHECK(hold->request == StateRequest::hold);
    REQUIRE(bus.take(f));
    CHECK(classify(f, 3) == FrameKind::host_heartbeat);

    // An emergency puts the arm in FAULT.
    bus.put(encode_emergency(3, {0x5000, 0x01, OperatingState::fault, 3}), CAN_MTU);
    state = link.poll(Timestamp{7'000'000});
    CHECK(state.operating_state == OperatingState::fault);
    CHECK(link.counters().last_emergency.code == 0x5000);
    CHECK_FALSE(state.bus_off);
    // A silent arm: last_message_at stops moving, for the supervisor's consumer timeout.
    state = link.poll(Timestamp{50'000'000});
    CHECK(state.last_message_at == Timestamp{7'000'000});
    CHECK(link.servo_cp(pose_at(std::nan(""), 0, 0)).error().code == sb::Errc::invalid_argument);
}

TEST_CASE("the dVRK CAN link reports a bus-off transport in its state") {
    Bus bus;
    DvrkCanLink link(*bus.transport, 3, sb::LengthUnit::mm);
    canfd_frame err{};
    err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
    err.len = CAN_ERR_DLC;
    bus.put(err, CAN_MTU);
    CHECK(link.poll(Timestamp{1}).bus_off);
    err.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
    bus.put(err, CAN_MTU);
    CHECK_FALSE(link.poll(Timestamp{2}).bus_off);
}
