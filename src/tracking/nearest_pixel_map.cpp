#include "suturebox/tracking/nearest_pixel_map.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sb::track {

NearestPixelMap::NearestPixelMap(int max_width, int max_height)
    : max_width_(max_width), max_height_(max_height),
      column_row_(static_cast<std::size_t>(max_width) * static_cast<std::size_t>(max_height)),
      nearest_(column_row_.size()), squared_distance_(column_row_.size()),
      row_f_(static_cast<std::size_t>(max_width)), envelope_site_(static_cast<std::size_t>(max_width)),
      envelope_start_(static_cast<std::size_t>(max_width) + 1) {}

Result<std::unique_ptr<NearestPixelMap>> NearestPixelMap::create(int max_width, int max_height) {
    if (max_width <= 0 || max_height <= 0 || max_width > 16384 || max_height > 16384)
        return fail(Errc::invalid_argument, "nearest-pixel map: image size must be 1..16384 per side");
    return std::unique_ptr<NearestPixelMap>(new NearestPixelMap(max_width, max_height));
}

Result<int> NearestPixelMap::compute(ImageView map, int threshold, PixelRect roi) noexcept {
    roi_ = {};
    mask_pixels_ = 0;
    if (map.empty() || map.format != PixelFormat::gray8) return fail(Errc::invalid_argument, "nearest-pixel map: the map must be gray8");
    if (map.width > max_width_ || map.height > max_height_)
        return fail(Errc::invalid_argument, "nearest-pixel map: the map is larger than the size it was created for");
    if (threshold < 1 || threshold > 255) return fail(Errc::invalid_argument, "nearest-pixel map: threshold must be 1..255");
    roi.x0 = std::clamp(roi.x0, 0, map.width);
    roi.x1 = std::clamp(roi.x1, roi.x0, map.width);
    roi.y0 = std::clamp(roi.y0, 0, map.height);
    roi.y1 = std::clamp(roi.y1, roi.y0, map.height);
    roi_ = roi;
    if (roi.empty()) return 0;
    const int w = roi.x1 - roi.x0;
    const int h = roi.y1 - roi.y0;
    const auto at = [w](int x, int y) { return static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x); };

    // Pass 1, per column: the nearest mask row, scanning down then up.
    int count = 0;
    for (int x = 0; x < w; ++x) {
        int last = -1;
        for (int y = 0; y < h; ++y) {
            if (map.row(roi.y0 + y)[roi.x0 + x] >= threshold) {
                last = y;
                ++count;
            }
            column_row_[at(x, y)] = last;
        }
        last = -1;
        for (int y = h - 1; y >= 0; --y) {
            const std::int32_t above = column_row_[at(x, y)];
            if (above == y) last = y;
            if (last >= 0 && (above < 0 || last - y < y - above)) column_row_[at(x, y)] = last;
        }
    }
    mask_pixels_ = count;

    // Pass 2, per row: the lower envelope of (x - q)^2 + dy(q)^2 over the
    // columns q that have a mask pixel at all.
    constexpr double kInf = std::numeric_limits<double>::infinity();
    for (int y = 0; y < h; ++y) {
        int k = -1; // index of the envelope's last parabola
        for (int q = 0; q < w; ++q) {
            const std::int32_t r = column_row_[at(q, y)];
            if (r < 0) continue;
            const double dy = static_cast<double>(r - y);
            const double fq = dy * dy;
            row_f_[static_cast<std::size_t>(q)] = fq;
            double s = -kInf;
            while (k >= 0) {
                const int v = envelope_site_[static_cast<std::size_t>(k)];
                const double fv = row_f_[static_cast<std::size_t>(v)];
                s = ((fq + static_cast<double>(q) * q) - (fv + static_cast<double>(v) * v)) / (2.0 * (q - v));
                if (s > envelope_start_[static_cast<std::size_t>(k)]) break;
                --k;
            }
            ++k;
            envelope_site_[static_cast<std::size_t>(k)] = q;
            envelope_start_[static_cast<std::size_t>(k)] = k == 0 ? -kInf : s;
        }
        if (k < 0) {
            for (int x = 0; x < w; ++x) {
                nearest_[at(x, y)] = -1;
                squared_distance_[at(x, y)] = -1.0f;
            }
            continue;
        }
        const int last = k;
        k = 0;
        for (int x = 0; x < w; ++x) {
            while (k < last && envelope_start_[static_cast<std::size_t>(k + 1)] <= x) ++k;
            const int q = envelope_site_[static_cast<std::size_t>(k)];
            const int r = column_row_[at(q, y)];
            const double dx = static_cast<double>(x - q);
            nearest_[at(x, y)] = static_cast<std::int32_t>(at(q, r));
            squared_distance_[at(x, y)] = static_cast<float>(dx * dx + row_f_[static_cast<std::size_t>(q)]);
        }
    }
    return count;
}

double NearestPixelMap::squared_distance_at(int x, int y) const noexcept {
    if (!roi_.contains(x, y)) return -1.0;
    const int w = roi_.x1 - roi_.x0;
    return squared_distance_[static_cast<std::size_t>(y - roi_.y0) * static_cast<std::size_t>(w) +
                             static_cast<std::size_t>(x - roi_.x0)];
}

NearestPixel NearestPixelMap::nearest(double x, double y) const noexcept {
    NearestPixel out;
    if (!std::isfinite(x) || !std::isfinite(y)) return out;
    // Pixel (i, j) covers [i - 0.5, i + 0.5): its centre is at integer coordinates.
    const double fx = std::floor(x + 0.5);
    const double fy = std::floor(y + 0.5);
    if (fx < roi_.x0 || fx >= roi_.x1 || fy < roi_.y0 || fy >= roi_.y1) return out;
    const int ix = static_cast<int>(fx);
    const int iy = static_cast<int>(fy);
    const int w = roi_.x1 - roi_.x0;
    const std::size_t i = static_cast<std::size_t>(iy - roi_.y0) * static_cast<std::size_t>(w) + static_cast<std::size_t>(ix - roi_.x0);
    const std::int32_t n = nearest_[i];
    if (n < 0) return out;
    out.found = true;
    out.pixel = {static_cast<double>(roi_.x0 + n % w), static_cast<double>(roi_.y0 + n / w)};
    out.distance_px = (out.pixel - Eigen::Vector2d(x, y)).norm();
    return out;
}

} // namespace sb::track
