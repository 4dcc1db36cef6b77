#pragma once
// The frame codec of our dVRK link over CAN FD (docs/can-protocol.md, and
// hal/can/suturebox-dvrk.dbc for standard CAN tools). Separate from the
// transport: it turns messages into `canfd_frame`s and back, and checks
// what it decodes (identifier, length, CRC, finite values).
//
// Borrowed from CANopen: per-node identifiers (function code + node id),
// heartbeat frames carrying the sender's state, emergency (EMCY) frames.
// Ours: a 16-bit sequence counter and a CRC-16 on every command and status
// frame (the CRC covers the identifier too, so a frame that lands on the
// wrong identifier is refused).
#include <linux/can.h>

#include <cstdint>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/robot_link.hpp"

namespace sb::hal::can {

// Function codes (11-bit identifiers: code + node id, node id 1..31).
inline constexpr canid_t kEmergency = 0x080;   ///< arm -> host, 8 bytes
inline constexpr canid_t kStatus = 0x180;      ///< arm -> host, FD 48 bytes: measured_cp, state
inline constexpr canid_t kServoCp = 0x200;     ///< host -> arm, FD 48 bytes: servo_cp
inline constexpr canid_t kStateCommand = 0x280; ///< host -> arm, 8 bytes: enable / disable / hold
inline constexpr canid_t kHeartbeat = 0x700;   ///< arm -> host, 1 byte: the arm's state
inline constexpr canid_t kHostHeartbeat = 0x77F; ///< host -> arm, 1 byte: the host's counter
inline constexpr std::uint8_t kStatusLength = 48;
inline constexpr std::uint8_t kServoLength = 48;

enum class StateRequest : std::uint8_t { enable = 1, disable = 2, hold = 3 };

struct ArmStatus {
    std::uint16_t sequence = 0;
    OperatingState state = OperatingState::disabled;
    bool homed = false;
    bool busy = false;
    std::uint32_t arm_time_us = 0;
    Pose pose;
    double jaw_rad = 0.0;
};

struct Emergency {
    std::uint16_t code = 0;     ///< CANopen-style error code
    std::uint8_t reg = 0;       ///< error register
    OperatingState state = OperatingState::fault;
    std::uint32_t detail = 0;
};

/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF) of the
/// identifier (4 bytes, little endian) followed by `len` payload bytes.
std::uint16_t frame_crc(canid_t id, const std::uint8_t* data, std::size_t len) noexcept;

canfd_frame encode_servo_cp(int node, std::uint16_t sequence, std::uint32_t host_time_us, const Pose& goal, double jaw_rad) noexcept;
canfd_frame encode_state_command(int node, std::uint16_t sequence, StateRequest request) noexcept;
canfd_frame encode_host_heartbeat(std::uint8_t counter) noexcept;
canfd_frame encode_status(int node, const ArmStatus& status) noexcept; ///< the arm's side (simulated arms, tests)
canfd_frame encode_heartbeat(int node, OperatingState state) noexcept;
canfd_frame encode_emergency(int node, const Emergency& e) noexcept;

/// What a received frame was, for the link's dispatch.
enum class FrameKind : std::uint8_t { unknown, status, heartbeat, emergency, servo_cp, state_command, host_heartbeat };
/// The kind of `f` for arm `node` (unknown: another node's, or not ours).
FrameKind classify(const canfd_frame& f, int node) noexcept;

/// Decoders: format_error for a wrong length, a bad CRC or a non-finite value.
Result<ArmStatus> decode_status(const canfd_frame& f) noexcept;
Result<OperatingState> decode_heartbeat(const canfd_frame& f) noexcept;
Result<Emergency> decode_emergency(const canfd_frame& f) noexcept;
struct ServoCommand {
    std::uint16_t sequence = 0;
    std::uint32_t host_time_us = 0;
    Pose goal;
    double jaw_rad = 0.0;
};
Result<ServoCommand> decode_servo_cp(const canfd_frame& f) noexcept; ///< the arm's side
struct StateCommand {
    std::uint16_t sequence = 0;
    StateRequest request = StateRequest::hold;
};
Result<StateCommand> decode_state_command(const canfd_frame& f) noexcept; ///< the arm's side

} // namespace sb::hal::can
