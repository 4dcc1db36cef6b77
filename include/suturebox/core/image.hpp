#pragma once
// Image buffers of the product. OpenCV-free, so the HAL and its drivers build
// for any rig computer; cv::Mat can wrap one without copying
// (cv::Mat(h, w, CV_8UC(c), data(), stride())).
//
// An ImageBuffer is allocated once, at start-up, with its final size; the
// camera and the readers then fill it in place. Filling a buffer of a
// different geometry is an error, never a reallocation.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace sb {

enum class PixelFormat : std::uint8_t {
    gray8, ///< 1 channel, 8 bit
    rgb8,  ///< 3 channels, 8 bit, R G B byte order (as in PNM P6)
};

constexpr int channels_of(PixelFormat f) noexcept { return f == PixelFormat::gray8 ? 1 : 3; }

/// Non-owning view of an 8-bit image with a row stride in bytes.
/// A half-open pixel rectangle [x0, x1) x [y0, y1).
struct PixelRect {
    int x0 = 0;
    int y0 = 0;
    int x1 = 0;
    int y1 = 0;
    bool contains(int x, int y) const noexcept { return x >= x0 && x < x1 && y >= y0 && y < y1; }
    bool empty() const noexcept { return x1 <= x0 || y1 <= y0; }
};

struct ImageView {
    std::uint8_t* data = nullptr;
    int width = 0;
    int height = 0;
    PixelFormat format = PixelFormat::gray8;
    std::size_t stride = 0;

    int channels() const noexcept { return channels_of(format); }
    std::uint8_t* row(int y) const noexcept { return data + static_cast<std::size_t>(y) * stride; }
    bool empty() const noexcept { return data == nullptr || width <= 0 || height <= 0; }
};

/// Owning, fixed-geometry image. Allocation happens in the constructor only.
class ImageBuffer {
public:
    ImageBuffer() = default;
    ImageBuffer(int width, int height, PixelFormat format)
        : width_(width), height_(height), format_(format),
          pixels_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                  static_cast<std::size_t>(channels_of(format))) {}

    int width() const noexcept { return width_; }
    int height() const noexcept { return height_; }
    PixelFormat format() const noexcept { return format_; }
    int channels() const noexcept { return channels_of(format_); }
    std::size_t stride() const noexcept { return static_cast<std::size_t>(width_) * static_cast<std::size_t>(channels()); }
    std::size_t size_bytes() const noexcept { return pixels_.size(); }
    std::uint8_t* data() noexcept { return pixels_.data(); }
    const std::uint8_t* data() const noexcept { return pixels_.data(); }
    bool empty() const noexcept { return pixels_.empty(); }
    bool same_geometry(int w, int h, PixelFormat f) const noexcept { return w == width_ && h == height_ && f == format_; }

    ImageView view() noexcept { return ImageView{pixels_.data(), width_, height_, format_, stride()}; }

private:
    int width_ = 0;
    int height_ = 0;
    PixelFormat format_ = PixelFormat::gray8;
    std::vector<std::uint8_t> pixels_;
};

} // namespace sb
