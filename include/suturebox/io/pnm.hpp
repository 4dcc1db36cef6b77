#pragma once
// Binary PNM (Netpbm P5 gray / P6 RGB, 8 bit): the image files of a recorded
// sequence (see docs/recording-format.md).
//
// OpenCV-free. Pixel data goes through POSIX open/read/write straight into the
// caller's buffer, so reading a frame into a preallocated ImageView does not
// touch the heap: the replay camera driver calls read_pnm_into() in the cycle.
// Only the error path allocates (a LoadError carries strings).
//
// What is accepted (the Netpbm spec, restricted to one 8-bit image):
//  - magic "P5" or "P6";
//  - width, height, maxval as ASCII decimals separated by any whitespace
//    (space, TAB, CR, LF, VT, FF); a '#' comment runs to the next CR or LF and
//    counts as whitespace anywhere in the header before the raster;
//  - maxval 255 exactly (16-bit and other maxvals are refused, not rescaled);
//  - exactly one whitespace character after maxval, then width*height*channels
//    bytes, then end of file. Bytes after the raster are refused: a frame file
//    holds one image, and extra bytes almost always mean the header's geometry
//    disagrees with the data.
//  - width and height in [1, kPnmMaxSide] and at most kPnmMaxBytes of pixels;
//    larger headers are refused before anything is allocated.
#include <cstddef>
#include <string>

#include "suturebox/core/image.hpp"
#include "suturebox/core/load_error.hpp"

namespace sb {

inline constexpr int kPnmMaxSide = 16384;
inline constexpr std::size_t kPnmMaxBytes = std::size_t{256} << 20; // 256 MiB

/// What a PNM file holds, from its header (and its size on disk).
struct PnmInfo {
    int width = 0;
    int height = 0;
    PixelFormat format = PixelFormat::gray8; ///< gray8 for P5, rgb8 for P6
    std::size_t data_offset = 0;             ///< byte where the raster starts
};

/// Which pixel formats a caller accepts.
enum class PnmAccept : unsigned char { gray_or_rgb, gray_only, rgb_only };

/// "P5 gray" or "P6 RGB", for messages.
const char* pnm_format_name(PixelFormat f) noexcept;

/// Reads and checks the header, and checks that the file's size is exactly
/// header + raster (so truncation and trailing bytes are found without reading
/// the pixels). Allocates nothing on success.
LoadResult<PnmInfo> read_pnm_info(const std::string& path, PnmAccept accept = PnmAccept::gray_or_rgb);

/// Reads the image into `dst`, whose width, height and format must be the
/// file's: a mismatch is an error, never a reallocation. Any row stride
/// >= width*channels is fine. No heap allocation on success.
LoadResult<PnmInfo> read_pnm_into(const std::string& path, const ImageView& dst);

/// Start-up variant: allocates a buffer of the file's geometry and reads it.
LoadResult<ImageBuffer> read_pnm(const std::string& path, PnmAccept accept = PnmAccept::gray_or_rgb);

/// Writes `img` as P5 (gray8) or P6 (rgb8), maxval 255, header "P6\n<w> <h>\n255\n".
/// No heap allocation on success.
Result<void, LoadError> write_pnm(const std::string& path, const ImageView& img);
Result<void, LoadError> write_pnm(const std::string& path, const ImageBuffer& img);

} // namespace sb
