#include "suturebox/io/stereo_rectifier.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <vector>

#include "suturebox/geometry/rectify_map.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"

namespace sb {
namespace {

// OpenCV's fixed-point map format: the source position in 1/32 pixel,
// rounded to nearest (even) as cvRound does, split into the integer pixel
// (CV_16SC2) and the 5+5-bit sub-pixel index (CV_16UC1).
void quantize(const Eigen::Vector2d& p, std::int16_t* xy, std::uint16_t* frac) noexcept {
    auto to_fixed = [](double v) {
        const double s = std::nearbyint(v * 32.0);
        return static_cast<int>(std::clamp(s, static_cast<double>(INT_MIN), static_cast<double>(INT_MAX)));
    };
    const int iu = std::isfinite(p.x()) ? to_fixed(p.x()) : INT_MIN;
    const int iv = std::isfinite(p.y()) ? to_fixed(p.y()) : INT_MIN;
    // Clamp instead of wrapping: a wrapped far-away source could land inside the image.
    xy[0] = static_cast<std::int16_t>(std::clamp(iu >> 5, -32768, 32767));
    xy[1] = static_cast<std::int16_t>(std::clamp(iv >> 5, -32768, 32767));
    *frac = static_cast<std::uint16_t>((iv & 31) * 32 + (iu & 31));
}

// Bilinear remap over OpenCV's fixed-point maps. map2 holds the sub-pixel
// position in 1/32 pixel (INTER_BITS = 5) as (ty << 5) | tx; the weights
// (32 - tx)(32 - ty), tx(32 - ty), (32 - tx)ty, tx*ty sum to 1024, which is
// exactly OpenCV's 2^15-scaled table divided by 32, so the rounding
// (sum + 512) >> 10 reproduces cv::remap. Neighbours outside the source
// image count as 0 (BORDER_CONSTANT).
template <int CN>
void remap_bilinear(const cv::Mat& src, const cv::Mat& xy, const cv::Mat& frac, cv::Mat& dst) noexcept {
    const int sw = src.cols, sh = src.rows;
    for (int y = 0; y < dst.rows; ++y) {
        const std::int16_t* m1 = xy.ptr<std::int16_t>(y);
        const std::uint16_t* m2 = frac.ptr<std::uint16_t>(y);
        std::uint8_t* out = dst.ptr<std::uint8_t>(y);
        for (int x = 0; x < dst.cols; ++x, out += CN) {
            const int sx = m1[2 * x], sy = m1[2 * x + 1];
            const int f = m2[x] & 1023;
            const int tx = f & 31, ty = f >> 5;
            const int w[4] = {(32 - tx) * (32 - ty), tx * (32 - ty), (32 - tx) * ty, tx * ty};
            if (sx >= 0 && sy >= 0 && sx + 1 < sw && sy + 1 < sh) {
                const std::uint8_t* p0 = src.ptr<std::uint8_t>(sy) + sx * CN;
                const std::uint8_t* p1 = src.ptr<std::uint8_t>(sy + 1) + sx * CN;
                for (int c = 0; c < CN; ++c)
                    out[c] = static_cast<std::uint8_t>((w[0] * p0[c] + w[1] * p0[c + CN] + w[2] * p1[c] + w[3] * p1[c + CN] + 512) >> 10);
                continue;
            }
            for (int c = 0; c < CN; ++c) {
                int sum = 0;
                for (int k = 0; k < 4; ++k) {
                    const int px = sx + (k & 1), py = sy + (k >> 1);
                    if (px >= 0 && py >= 0 && px < sw && py < sh) sum += w[k] * src.ptr<std::uint8_t>(py)[px * CN + c];
                }
                out[c] = static_cast<std::uint8_t>((sum + 512) >> 10);
            }
        }
    }
}

} // namespace

Result<StereoRectifier> StereoRectifier::create(const StereoCalibration& calib, const StereoRectification& rect) {
    if (auto s = geo::check_stereo_calibration(calib); !s) return Unexpected<Error>{s.error()};
    if (!geo::check_rotation(rect.R1) || !geo::check_rotation(rect.R2) || !rect.P1.allFinite() || !rect.P2.allFinite() ||
        !(rect.P1(0, 0) > 0.0) || !(rect.P2(0, 0) > 0.0))
        return fail(Errc::invalid_argument, "invalid rectification (R1/R2 not rotations or P1/P2 not projections)");
    StereoRectifier r;
    r.size_ = cv::Size(calib.width, calib.height);
    std::vector<Eigen::Vector2d> row(static_cast<std::size_t>(calib.width));
    for (int k = 0; k < 2; ++k) {
        const auto mapping = geo::RectifyMapping::create(k == 0 ? calib.K1 : calib.K2, k == 0 ? calib.D1 : calib.D2,
                                                         k == 0 ? rect.R1 : rect.R2, k == 0 ? rect.P1 : rect.P2);
        if (!mapping) return Unexpected<Error>{mapping.error()};
        r.xy_[k].create(r.size_, CV_16SC2);
        r.frac_[k].create(r.size_, CV_16UC1);
        for (int y = 0; y < calib.height; ++y) {
            mapping->raw_pixels_of_row(y, row);
            auto* xy = r.xy_[k].ptr<std::int16_t>(y);
            auto* frac = r.frac_[k].ptr<std::uint16_t>(y);
            for (int x = 0; x < calib.width; ++x) quantize(row[static_cast<std::size_t>(x)], xy + 2 * x, frac + x);
        }
    }
    return r;
}

Status StereoRectifier::rectify(int camera, const cv::Mat& raw, cv::Mat& rectified) const noexcept {
    if (camera != 0 && camera != 1) return fail(Errc::invalid_argument, "camera must be 0 (left) or 1 (right)");
    if (xy_[0].empty()) return fail(Errc::not_ready, "rectifier not built");
    if (raw.dims != 2 || raw.size() != size_) return fail(Errc::invalid_argument, "raw image size differs from the calibration's");
    if (raw.depth() != CV_8U || raw.channels() < 1 || raw.channels() > 4)
        return fail(Errc::invalid_argument, "raw image must be 8-bit with 1 to 4 channels");
    if (rectified.dims != 2 || rectified.size() != size_ || rectified.type() != raw.type())
        return fail(Errc::invalid_argument, "output must be preallocated with the raw image's size and type");
    // remap reads around each target pixel: it cannot work in place.
    const auto* r0 = raw.datastart;
    const auto* r1 = raw.dataend;
    const auto* o0 = rectified.datastart;
    const auto* o1 = rectified.dataend;
    if (r0 < o1 && o0 < r1) return fail(Errc::invalid_argument, "output must not share pixels with the raw image");

    const cv::Mat& xy = xy_[static_cast<std::size_t>(camera)];
    const cv::Mat& frac = frac_[static_cast<std::size_t>(camera)];
    switch (raw.channels()) {
        case 1: remap_bilinear<1>(raw, xy, frac, rectified); break;
        case 2: remap_bilinear<2>(raw, xy, frac, rectified); break;
        case 3: remap_bilinear<3>(raw, xy, frac, rectified); break;
        default: remap_bilinear<4>(raw, xy, frac, rectified); break;
    }
    return {};
}

} // namespace sb
