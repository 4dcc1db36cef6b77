#pragma once
// The rig's camera device: a V4L2 capture device (the ZED Mini is a UVC
// camera) streaming YUYV frames through mmap buffers. start() negotiates
// the format and the frame rate and says what the device refused; next()
// waits with select() until the deadline (never longer), dequeues a buffer,
// drains to the newest one queued (older ones go straight back to the
// device: a consumer slower than the camera gets the latest frame, not the
// oldest; the sequence gap says how many were skipped) and hands it out
// until release() queues it back.
#include <array>
#include <string>

#include "suturebox/camera/frame_source.hpp"

namespace sb::camera {

class V4l2FrameSource final : public FrameSource {
public:
    static constexpr int kMaxBuffers = 8;

    V4l2FrameSource(std::string device, int width, int height, int fps, int buffers = 4);
    ~V4l2FrameSource() override;
    V4l2FrameSource(const V4l2FrameSource&) = delete;
    V4l2FrameSource& operator=(const V4l2FrameSource&) = delete;

    /// Start-up: errors name the device and the call (last_error()).
    Status start() override;
    void stop() noexcept override;
    SourceStatus next(hal::Timestamp deadline, RawFrame& out) noexcept override;
    void release() noexcept override;
    const std::string& last_error() const noexcept { return error_; }
    /// Frames skipped by next() for a newer one, since start().
    std::uint64_t frames_skipped() const noexcept { return skipped_; }

private:
    Status failed(const char* call, const char* reason);
    std::string device_;
    int width_, height_, fps_, buffer_count_;
    int fd_ = -1;
    struct Mapped {
        void* start = nullptr;
        std::size_t length = 0;
    };
    std::array<Mapped, kMaxBuffers> buffers_{};
    int mapped_ = 0;
    int dequeued_ = -1; ///< index of the buffer handed out, -1 for none
    bool streaming_ = false;
    std::uint64_t skipped_ = 0;
    std::string error_;
};

} // namespace sb::camera
