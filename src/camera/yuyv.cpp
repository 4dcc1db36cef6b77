#include "suturebox/camera/yuyv.hpp"

#include <algorithm>

namespace sb::camera {

namespace {

inline std::uint8_t clamp8(int v) noexcept { return static_cast<std::uint8_t>(std::clamp(v, 0, 255)); }

// BT.601 limited range, 8-bit fixed point (the coefficients x 256).
inline void yuv_to_rgb(int y, int u, int v, std::uint8_t* rgb) noexcept {
    const int c = 298 * (y - 16);
    const int d = u - 128;
    const int e = v - 128;
    rgb[0] = clamp8((c + 409 * e + 128) >> 8);
    rgb[1] = clamp8((c - 100 * d - 208 * e + 128) >> 8);
    rgb[2] = clamp8((c + 516 * d + 128) >> 8);
}

} // namespace

Status split_yuyv_side_by_side(const std::uint8_t* src, std::size_t bytes, int width_both, int height, ImageView left,
                               ImageView right) noexcept {
    if (src == nullptr || width_both <= 0 || height <= 0 || width_both % 4 != 0)
        return fail(Errc::invalid_argument, "YUYV side by side: the width must be a positive multiple of 4");
    const int w = width_both / 2;
    for (const ImageView* v : {&left, &right})
        if (v->empty() || v->format != PixelFormat::rgb8 || v->width != w || v->height != height)
            return fail(Errc::invalid_argument, "YUYV side by side: the output images must be rgb8 of half the width");
    if (bytes != static_cast<std::size_t>(width_both) * static_cast<std::size_t>(height) * 2)
        return fail(Errc::format_error, "YUYV side by side: the frame has the wrong size");
    for (int y = 0; y < height; ++y) {
        const std::uint8_t* row = src + static_cast<std::size_t>(y) * static_cast<std::size_t>(width_both) * 2;
        for (int half = 0; half < 2; ++half) {
            const std::uint8_t* in = row + static_cast<std::size_t>(half * w) * 2;
            std::uint8_t* out = (half == 0 ? left : right).row(y);
            for (int x = 0; x < w; x += 2, in += 4, out += 6) {
                yuv_to_rgb(in[0], in[1], in[3], out);
                yuv_to_rgb(in[2], in[1], in[3], out + 3);
            }
        }
    }
    return {};
}

} // namespace sb::camera
