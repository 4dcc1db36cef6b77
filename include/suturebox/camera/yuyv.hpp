#pragma once
// The ZED Mini's UVC frame: one YUYV 4:2:2 image holding the left and the
// right view side by side (2560 x 720 for 720p). Split and converted to two
// RGB images (BT.601, limited range, the UVC default) in one pass, in
// integer arithmetic, into the caller's buffers.
#include <cstddef>
#include <cstdint>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::camera {

/// `src`: width_both x height YUYV (2 bytes per pixel, rows packed);
/// `left`, `right`: rgb8, (width_both / 2) x height. Errors (nothing
/// written): invalid_argument for an odd or mismatched geometry,
/// format_error when `bytes` is not the frame's size.
Status split_yuyv_side_by_side(const std::uint8_t* src, std::size_t bytes, int width_both, int height, ImageView left,
                               ImageView right) noexcept;

} // namespace sb::camera
