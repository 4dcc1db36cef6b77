#pragma once
// Stereo camera HAL: delivers rectified image pairs into buffers the caller
// allocated at start-up.
//
// Backends: the simulated rig's renderer, the replay driver (recorded
// sequences, see docs/recording-format.md), the rig's camera driver, and test
// fakes. A backend rectifies raw images itself, so everything above the HAL
// sees rows that align (epipolar lines horizontal).
#include <cstdint>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/hal/clock.hpp"

namespace sb::hal {

/// What the camera delivers; fixed for the camera's lifetime. The caller
/// allocates its buffers from this once.
struct CameraInfo {
    int width = 0;
    int height = 0;
    PixelFormat format = PixelFormat::rgb8;
    std::int64_t nominal_period_ns = 0; ///< frame period the device runs at, 0 if unknown
};

/// Outcome of one grab. Anything but `ok` means the buffers' content must not
/// be used; the loop counts and handles each kind.
enum class FrameStatus : std::uint8_t {
    ok,
    timeout,       ///< no frame within the allowed wait
    dropped,       ///< frames were lost and none is delivered now (the buffers are not filled)
    corrupt,       ///< a frame arrived but failed its checks (size, CRC, decode)
    end_of_stream, ///< a recording or simulation has no more frames
    device_fault,  ///< the device is gone or in error; reopen needed
};

constexpr const char* to_string(FrameStatus s) noexcept {
    switch (s) {
        case FrameStatus::ok: return "ok";
        case FrameStatus::timeout: return "timeout";
        case FrameStatus::dropped: return "dropped";
        case FrameStatus::corrupt: return "corrupt";
        case FrameStatus::end_of_stream: return "end_of_stream";
        case FrameStatus::device_fault: return "device_fault";
    }
    return "unknown";
}

/// Metadata of the pair that was (or was not) delivered.
struct FrameMeta {
    Timestamp capture_time{};         ///< when the exposure happened, on the HAL clock's time line
    std::uint64_t frame_number = 0;   ///< device counter; gaps reveal drops
    /// Frames lost since the previous grab. Information: a pair delivered
    /// after a gap (a device's drop, or older frames skipped for the
    /// newest) is `ok` and its pixels are good.
    std::uint32_t frames_dropped = 0;
    FrameStatus status = FrameStatus::ok;
};

class StereoCamera {
public:
    virtual ~StereoCamera() = default;

    virtual CameraInfo info() const noexcept = 0;

    /// Opens and starts the device. Start-up only: may allocate, may block.
    virtual Status start() = 0;
    virtual void stop() noexcept = 0;

    /// Fills `left` and `right` (preallocated, geometry must equal info(),
    /// else FrameStatus::corrupt without touching them) with the next
    /// rectified pair, waiting at most until `deadline`. Cycle code: no heap
    /// allocation, no unbounded wait.
    virtual FrameMeta grab(ImageView left, ImageView right, Timestamp deadline) noexcept = 0;
};

} // namespace sb::hal
