#pragma once
// Where the stereo camera driver's raw frames come from: the V4L2 device
// (v4l2_source.hpp) on the rig, recorded bytes in the tests. The seam sits
// below the conversion, so the tests run the driver's whole conversion,
// checking and rectification path on real frame bytes.
#include <cstddef>
#include <cstdint>

#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"

namespace sb::camera {

/// One raw frame, valid until release() (it may be a device buffer).
struct RawFrame {
    const std::uint8_t* data = nullptr;
    std::size_t bytes = 0;
    std::uint32_t sequence = 0;     ///< the device's frame counter; gaps are drops
    hal::Timestamp capture_time{};  ///< on CLOCK_MONOTONIC
};

enum class SourceStatus : std::uint8_t { frame, timeout, device_fault };

class FrameSource {
public:
    virtual ~FrameSource() = default;
    virtual Status start() = 0;
    virtual void stop() noexcept = 0;
    /// Waits at most until `deadline` for the next frame (bounded).
    virtual SourceStatus next(hal::Timestamp deadline, RawFrame& out) noexcept = 0;
    /// Gives the frame of the last next() back to the device.
    virtual void release() noexcept = 0;
};

} // namespace sb::camera
