#include "suturebox/hal/can/dvrk_protocol.hpp"

#include <cmath>
#include <cstring>

namespace sb::hal::can {

namespace {

// Little-endian field access into a frame's payload.
void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
    p[0] = static_cast<std::uint8_t>(v);
    p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put_f32(std::uint8_t* p, double v) noexcept {
    const float f = static_cast<float>(v);
    std::uint32_t bits;
    std::memcpy(&bits, &f, 4);
    put_u32(p, bits);
}
std::uint16_t get_u16(const std::uint8_t* p) noexcept { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
std::uint32_t get_u32(const std::uint8_t* p) noexcept {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
    return v;
}
double get_f32(const std::uint8_t* p) noexcept {
    const std::uint32_t bits = get_u32(p);
    float f;
    std::memcpy(&f, &bits, 4);
    return static_cast<double>(f);
}

canfd_frame blank(canid_t id, std::uint8_t len, bool fd) noexcept {
    canfd_frame f{};
    f.can_id = id;
    f.len = len;
    f.flags = fd ? static_cast<std::uint8_t>(CANFD_BRS | CANFD_FDF) : 0;
    return f;
}

void seal(canfd_frame& f) noexcept { put_u16(f.data + f.len - 2, frame_crc(f.can_id, f.data, f.len - 2u)); }
bool sealed(const canfd_frame& f) noexcept { return get_u16(f.data + f.len - 2) == frame_crc(f.can_id, f.data, f.len - 2u); }

// Pose block: position 3 x f32, quaternion x, y, z, w, jaw: 32 bytes at `p`.
void put_pose(std::uint8_t* p, const Pose& pose, double jaw) noexcept {
    for (int i = 0; i < 3; ++i) put_f32(p + 4 * i, pose.position[i]);
    const auto& q = pose.orientation.coeffs(); // x, y, z, w
    for (int i = 0; i < 4; ++i) put_f32(p + 12 + 4 * i, q[i]);
    put_f32(p + 28, jaw);
}
bool get_pose(const std::uint8_t* p, Pose& pose, double& jaw) noexcept {
    for (int i = 0; i < 3; ++i) pose.position[i] = get_f32(p + 4 * i);
    Eigen::Vector4d q;
    for (int i = 0; i < 4; ++i) q[i] = get_f32(p + 12 + 4 * i);
    jaw = get_f32(p + 28);
    if (!pose.position.allFinite() || !q.allFinite() || !std::isfinite(jaw) || !(q.norm() > 0.5)) return false;
    pose.orientation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized();
    return true;
}

std::uint8_t state_byte(OperatingState s) noexcept { return static_cast<std::uint8_t>(s); }
bool state_from(std::uint8_t b, OperatingState& s) noexcept {
    if (b > static_cast<std::uint8_t>(OperatingState::fault)) return false;
    s = static_cast<OperatingState>(b);
    return true;
}
canid_t base_id(const canfd_frame& f) noexcept { return f.can_id & CAN_SFF_MASK; }

} // namespace

std::uint16_t frame_crc(canid_t id, const std::uint8_t* data, std::size_t len) noexcept {
    std::uint16_t crc = 0xFFFF;
    const auto step = [&crc](std::uint8_t byte) {
        crc ^= static_cast<std::uint16_t>(byte << 8);
        for (int b = 0; b < 8; ++b) crc = static_cast<std::uint16_t>((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
    };
    for (int i = 0; i < 4; ++i) step(static_cast<std::uint8_t>(id >> (8 * i)));
    for (std::size_t i = 0; i < len; ++i) step(data[i]);
    return crc;
}

canfd_frame encode_servo_cp(int node, std::uint16_t sequence, std::uint32_t host_time_us, const Pose& goal, double jaw_rad) noexcept {
    canfd_frame f = blank(kServoCp + static_cast<canid_t>(node), kServoLength, true);
    put_u16(f.data, sequence);
    put_u32(f.data + 4, host_time_us);
    put_pose(f.data + 8, goal, jaw_rad);
    seal(f);
    return f;
}

canfd_frame encode_state_command(int node, std::uint16_t sequence, StateRequest request) noexcept {
    canfd_frame f = blank(kStateCommand + static_cast<canid_t>(node), 8, false);
    put_u16(f.data, sequence);
    f.data[2] = static_cast<std::uint8_t>(request);
    seal(f);
    return f;
}

canfd_frame encode_host_heartbeat(std::uint8_t counter) noexcept {
    canfd_frame f = blank(kHostHeartbeat, 1, false);
    f.data[0] = counter;
    return f;
}

canfd_frame encode_status(int node, const ArmStatus& s) noexcept {
    canfd_frame f = blank(kStatus + static_cast<canid_t>(node), kStatusLength, true);
    put_u16(f.data, s.sequence);
    f.data[2] = state_byte(s.state);
    f.data[3] = static_cast<std::uint8_t>((s.homed ? 1 : 0) | (s.busy ? 2 : 0));
    put_u32(f.data + 4, s.arm_time_us);
    put_pose(f.data + 8, s.pose, s.jaw_rad);
    seal(f);
    return f;
}

canfd_frame encode_heartbeat(int node, OperatingState state) noexcept {
    canfd_frame f = blank(kHeartbeat + static_cast<canid_t>(node), 1, false);
    f.data[0] = state_byte(state);
    return f;
}

canfd_frame encode_emergency(int node, const Emergency& e) noexcept {
    canfd_frame f = blank(kEmergency + static_cast<canid_t>(node), 8, false);
    put_u16(f.data, e.code);
    f.data[2] = e.reg;
    f.data[3] = state_byte(e.state);
    put_u32(f.data + 4, e.detail);
    return f;
}

FrameKind classify(const canfd_frame& f, int node) noexcept {
    if ((f.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)) != 0) return FrameKind::unknown;
    const canid_t id = base_id(f);
    if (id == kHostHeartbeat) return FrameKind::host_heartbeat;
    const canid_t n = static_cast<canid_t>(node);
    if (id == kStatus + n) return FrameKind::status;
    if (id == kHeartbeat + n) return FrameKind::heartbeat;
    if (id == kEmergency + n) return FrameKind::emergency;
    if (id == kServoCp + n) return FrameKind::servo_cp;
    if (id == kStateCommand + n) return FrameKind::state_command;
    return FrameKind::unknown;
}

Result<ArmStatus> decode_status(const canfd_frame& f) noexcept {
    if (f.len != kStatusLength) return fail(Errc::format_error, "status frame: wrong length");
    if (!sealed(f)) return fail(Errc::format_error, "status frame: bad CRC");
    ArmStatus s;
    s.sequence = get_u16(f.data);
    if (!state_from(f.data[2], s.state)) return fail(Errc::format_error, "status frame: unknown operating state");
    s.homed = (f.data[3] & 1) != 0;
    s.busy = (f.data[3] & 2) != 0;
    s.arm_time_us = get_u32(f.data + 4);
    if (!get_pose(f.data + 8, s.pose, s.jaw_rad)) return fail(Errc::format_error, "status frame: pose not finite");
    return s;
}

Result<OperatingState> decode_heartbeat(const canfd_frame& f) noexcept {
    OperatingState s;
    if (f.len != 1 || !state_from(f.data[0], s)) return fail(Errc::format_error, "heartbeat frame: bad content");
    return s;
}

Result<Emergency> decode_emergency(const canfd_frame& f) noexcept {
    if (f.len != 8) return fail(Errc::format_error, "emergency frame: wrong length");
    Emergency e;
    e.code = get_u16(f.data);
    e.reg = f.data[2];
    if (!state_from(f.data[3], e.state)) return fail(Errc::format_error, "emergency frame: unknown operating state");
    e.detail = get_u32(f.data + 4);
    return e;
}

Result<ServoCommand> decode_servo_cp(const canfd_frame& f) noexcept {
    if (f.len != kServoLength) return fail(Errc::format_error, "servo_cp frame: wrong length");
    if (!sealed(f)) return fail(Errc::format_error, "servo_cp frame: bad CRC");
    ServoCommand c;
    c.sequence = get_u16(f.data);
    c.host_time_us = get_u32(f.data + 4);
    if (!get_pose(f.data + 8, c.goal, c.jaw_rad)) return fail(Errc::format_error, "servo_cp frame: pose not finite");
    return c;
}

Result<StateCommand> decode_state_command(const canfd_frame& f) noexcept {
    if (f.len != 8) return fail(Errc::format_error, "state command frame: wrong length");
    if (!sealed(f)) return fail(Errc::format_error, "state command frame: bad CRC");
    StateCommand c;
    c.sequence = get_u16(f.data);
    if (f.data[2] < 1 || f.data[2] > 3) return fail(Errc::format_error, "state command frame: unknown request");
    c.request = static_cast<StateRequest>(f.data[2]);
    return c;
}

} // namespace sb::hal::can
