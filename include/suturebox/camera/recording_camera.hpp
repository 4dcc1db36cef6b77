#pragma once
// RecordingStereoCamera: any StereoCamera, with a copy of every good frame
// it delivers kept for a recording (`suturebox run --record`).
//
// grab() passes the grab through and, for a frame whose status is ok (the
// only frames the perception task uses), copies both images into the next
// free pair of a ring allocated at create(): a memcpy, no heap, no file.
// The PNMs are written elsewhere, between cycles in lockstep or by a writer
// thread: the ring is single-producer (grab, in the cycle) and
// single-consumer (take/release). When the ring is full the frame is not
// recorded and counted as dropped; the grab never waits for the writer.
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "suturebox/core/image.hpp"
#include "suturebox/hal/stereo_camera.hpp"

namespace sb::camera {

class RecordingStereoCamera final : public hal::StereoCamera {
public:
    /// A recorded frame, valid until release().
    struct Frame {
        ImageView left, right;
        std::uint64_t frame_number = 0;
        hal::Timestamp capture_time{};
    };

    /// Start-up: a ring of `capacity` (>= 1) pairs of `inner`'s geometry.
    static Result<std::unique_ptr<RecordingStereoCamera>> create(hal::StereoCamera& inner, std::size_t capacity);

    hal::CameraInfo info() const noexcept override { return inner_.info(); }
    Status start() override { return inner_.start(); }
    void stop() noexcept override { inner_.stop(); }
    hal::FrameMeta grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept override;

    // -- the writer's side ---------------------------------------------
    /// The oldest frame not yet released; false: none waiting.
    bool take(Frame& out) noexcept;
    /// Frees the frame take() gave.
    void release() noexcept;

    std::uint64_t recorded() const noexcept { return recorded_.load(std::memory_order_relaxed); }
    /// Good frames the ring had no room for.
    std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
    std::size_t capacity() const noexcept { return slots_.size(); }

private:
    struct Slot {
        ImageBuffer left, right;
        std::uint64_t frame_number = 0;
        hal::Timestamp capture_time{};
    };
    explicit RecordingStereoCamera(hal::StereoCamera& inner) noexcept : inner_(inner) {}

    hal::StereoCamera& inner_;
    std::vector<Slot> slots_;
    std::atomic<std::size_t> written_{0}, read_{0};
    std::atomic<std::uint64_t> recorded_{0}, dropped_{0};
};

} // namespace sb::camera
