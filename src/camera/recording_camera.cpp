#include "suturebox/camera/recording_camera.hpp"

#include <cstring>

namespace sb::camera {

namespace {

void copy_rows(const ImageView& from, ImageBuffer& to) noexcept {
    const auto n = static_cast<std::size_t>(from.width) * static_cast<std::size_t>(from.channels());
    for (int y = 0; y < from.height; ++y) std::memcpy(to.data() + static_cast<std::size_t>(y) * to.stride(), from.row(y), n);
}

} // namespace

Result<std::unique_ptr<RecordingStereoCamera>> RecordingStereoCamera::create(hal::StereoCamera& inner,
                                                                             std::size_t capacity) {
    const hal::CameraInfo ci = inner.info();
    if (ci.width <= 0 || ci.height <= 0) return fail(Errc::invalid_argument, "recording: the camera has no image size");
    if (capacity == 0 || capacity > 1024) return fail(Errc::invalid_argument, "recording: the ring holds 1 to 1024 frames");
    std::unique_ptr<RecordingStereoCamera> r(new RecordingStereoCamera(inner));
    r->slots_.resize(capacity);
    for (Slot& s : r->slots_) {
        s.left = ImageBuffer(ci.width, ci.height, ci.format);
        s.right = ImageBuffer(ci.width, ci.height, ci.format);
    }
    return r;
}

hal::FrameMeta RecordingStereoCamera::grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept {
    const hal::FrameMeta meta = inner_.grab(left, right, deadline);
    if (meta.status != hal::FrameStatus::ok) return meta;
    const Slot& first = slots_.front();
    // The camera's own check passed, so the views have its geometry; a
    // view of another size is not ours to copy.
    if (left.width != first.left.width() || left.height != first.left.height() || left.format != first.left.format() ||
        right.width != left.width || right.height != left.height || right.format != left.format)
        return meta;
    const std::size_t w = written_.load(std::memory_order_relaxed);
    if (w - read_.load(std::memory_order_acquire) >= slots_.size()) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return meta;
    }
    Slot& s = slots_[w % slots_.size()];
    copy_rows(left, s.left);
    copy_rows(right, s.right);
    s.frame_number = meta.frame_number;
    s.capture_time = meta.capture_time;
    written_.store(w + 1, std::memory_order_release);
    recorded_.fetch_add(1, std::memory_order_relaxed);
    return meta;
}

bool RecordingStereoCamera::take(Frame& out) noexcept {
    const std::size_t r = read_.load(std::memory_order_relaxed);
    if (r == written_.load(std::memory_order_acquire)) return false;
    Slot& s = slots_[r % slots_.size()];
    out.left = s.left.view();
    out.right = s.right.view();
    out.frame_number = s.frame_number;
    out.capture_time = s.capture_time;
    return true;
}

void RecordingStereoCamera::release() noexcept {
    const std::size_t r = read_.load(std::memory_order_relaxed);
    if (r != written_.load(std::memory_order_acquire)) read_.store(r + 1, std::memory_order_release);
}

} // namespace sb::camera
