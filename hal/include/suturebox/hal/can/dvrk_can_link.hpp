#pragma once
// DvrkCanLink: RobotLink over CAN FD (docs/can-protocol.md), the codec of
// dvrk_protocol.hpp on a CanTransport.
//
// CRTK semantics: servo_cp streams a set-point every fast cycle (no queue:
// a frame the transmit queue refuses is dropped, the next cycle sends a
// fresher one); measured_cp is the arm's latest status frame; the operating
// state comes from the arm's status, heartbeat and emergency frames. poll()
// handles at most kMaxFramesPerPoll frames. Frames that fail their checks
// (length, CRC, values) are counted and dropped, never applied; gaps in the
// arm's sequence counter are counted as dropped messages.
#include <cstdint>

#include "suturebox/hal/can/can_transport.hpp"
#include "suturebox/hal/can/dvrk_protocol.hpp"
#include "suturebox/hal/robot_link.hpp"

namespace sb::hal::can {

inline constexpr int kMaxFramesPerPoll = 64;

struct LinkCounters {
    std::uint64_t status_frames = 0;
    std::uint64_t heartbeat_frames = 0;
    std::uint64_t emergencies = 0;
    std::uint64_t corrupt_frames = 0; ///< refused by the codec (CRC, length, values)
    std::uint64_t foreign_frames = 0; ///< other nodes' or unknown identifiers
    Emergency last_emergency{};
};

class DvrkCanLink final : public RobotLink {
public:
    DvrkCanLink(CanTransport& transport, int node, LengthUnit units) noexcept
        : transport_(transport), node_(node), units_(units) {}

    LengthUnit units() const noexcept override { return units_; }
    Status open() override;
    void close() noexcept override {}
    LinkState poll(Timestamp now) noexcept override;
    Status enable() noexcept override { return send_state(StateRequest::enable); }
    Status disable() noexcept override { return send_state(StateRequest::disable); }
    Status hold() noexcept override { return send_state(StateRequest::hold); }
    Status servo_cp(const Pose& goal) noexcept override;
    Status servo_jaw(double angle_rad) noexcept override;
    MeasuredPose measured_cp() const noexcept override;
    Status heartbeat(Timestamp now) noexcept override;

    const LinkCounters& counters() const noexcept { return counters_; }
    BusState bus_state() const noexcept { return transport_.bus_state(); }

private:
    Status send_state(StateRequest r) noexcept;
    void apply_status(const ArmStatus& s, Timestamp now) noexcept;
    CanTransport& transport_;
    int node_;
    LengthUnit units_;
    LinkState state_{};
    LinkCounters counters_{};
    Pose measured_{};
    Timestamp measured_at_{};
    mutable bool fresh_ = false;
    bool have_status_ = false;
    std::uint16_t next_status_sequence_ = 0;
    std::uint16_t command_sequence_ = 0;
    std::uint8_t heartbeat_counter_ = 0;
    double jaw_goal_ = 0.0;
    Timestamp last_poll_{};
};

} // namespace sb::hal::can
