#pragma once
// ReplayStereoCamera: a recorded sequence (docs/recording-format.md) behind
// StereoCamera, in real time or in lockstep.
//
// Real time: frame i is due at start + (t_ns[i] - t_ns[0]) on the given
// clock; grab() waits for it, but never past its deadline (then timeout,
// and the frame stays due for the next grab). Lockstep: frames come as fast
// as they are asked for, with their recorded times as capture times, so a
// LockstepClock run replays bit for bit. Raw recordings are rectified by
// the sequence reader. A frame whose files cannot be read is reported as
// corrupt and the replay goes on with the next; recorded index gaps are
// reported as dropped frames; the end is end_of_stream.
#include <memory>
#include <string>

#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::camera {

class ReplayStereoCamera final : public hal::StereoCamera {
public:
    /// Start-up: opens the sequence (errors in `why`, naming the file).
    static Result<std::unique_ptr<ReplayStereoCamera>> open(const std::string& sequence_dir, hal::Clock& clock, bool real_time,
                                                            std::string& why);

    hal::CameraInfo info() const noexcept override { return info_; }
    Status start() override;
    void stop() noexcept override {}
    hal::FrameMeta grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept override;

    std::size_t frames_delivered() const noexcept { return next_; }
    std::uint64_t corrupt_frames() const noexcept { return corrupt_frames_; }
    /// Why the last corrupt frame was corrupt, naming its file: reads it
    /// again, so call it outside the cycle (a report, the shutdown).
    std::string describe_corrupt_frame();

private:
    ReplayStereoCamera(SequenceReader reader, hal::Clock& clock, bool real_time);
    SequenceReader reader_;
    hal::Clock& clock_;
    bool real_time_;
    hal::CameraInfo info_{};
    SequenceFrameBuffers buffers_;
    std::size_t next_ = 0;
    hal::Timestamp start_{};
    std::int64_t first_t_ns_ = 0;
    int last_index_ = 0;
    std::uint64_t corrupt_frames_ = 0;
    std::size_t last_corrupt_ = 0;
};

} // namespace sb::camera
