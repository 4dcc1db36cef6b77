// LUV label extraction; see uv_labeler.hpp for the two modes and why.
#include "suturebox/detection/uv_labeler.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <opencv2/imgproc.hpp>

namespace sb::detect {

namespace {

/// Bilinear sample of a CV_32F image, clamped at the border.
float sample(const cv::Mat& m, float x, float y) noexcept {
    const float cx = std::clamp(x, 0.0f, static_cast<float>(m.cols - 1));
    const float cy = std::clamp(y, 0.0f, static_cast<float>(m.rows - 1));
    const int x0 = static_cast<int>(cx), y0 = static_cast<int>(cy);
    const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
    const float fx = cx - static_cast<float>(x0), fy = cy - static_cast<float>(y0);
    const float* r0 = m.ptr<float>(y0);
    const float* r1 = m.ptr<float>(y1);
    return (r0[x0] * (1 - fx) + r0[x1] * fx) * (1 - fy) + (r1[x0] * (1 - fx) + r1[x1] * fx) * fy;
}

} // namespace

Status UvLabelConfig::validate() const noexcept {
    const auto finite = [](double v) { return std::isfinite(v); };
    if (!finite(weight_r) || !finite(weight_g) || !finite(weight_b) ||
        std::abs(weight_r) + std::abs(weight_g) + std::abs(weight_b) <= 0.0)
        return fail(Errc::invalid_argument, "UV labels: the channel weights must be finite and not all zero");
    if (!finite(smoothing_sigma_px) || smoothing_sigma_px < 0.0 || smoothing_sigma_px > 10.0)
        return fail(Errc::invalid_argument, "UV labels: smoothing_sigma_px must be in [0, 10]");
    if (!finite(threshold)) return fail(Errc::invalid_argument, "UV labels: threshold must be finite");
    if (!finite(ridge_offset_px) || ridge_offset_px <= 0.0 || ridge_offset_px > 5.0)
        return fail(Errc::invalid_argument, "UV labels: ridge_offset_px must be in (0, 5]");
    if (min_component_px < 1) return fail(Errc::invalid_argument, "UV labels: min_component_px must be at least 1");
    return {};
}

Result<UvLabeler> UvLabeler::create(int width, int height, const UvLabelConfig& config) {
    if (width <= 0 || height <= 0) return fail(Errc::invalid_argument, "UvLabeler: image size must be positive");
    if (auto v = config.validate(); !v) return Unexpected(v.error());
    UvLabeler l;
    l.width_ = width;
    l.height_ = height;
    l.config_ = config;
    l.feature_.create(height, width, CV_32F);
    l.glow_.create(height, width, CV_8U);
    return l;
}

Status UvLabeler::label(const ImageView& uv, const ImageView& label) {
    if (uv.empty() || uv.width != width_ || uv.height != height_)
        return fail(Errc::invalid_argument, "UvLabeler: the UV image does not have the labeler's size");
    if (label.empty() || label.format != PixelFormat::gray8 || label.width != width_ || label.height != height_)
        return fail(Errc::invalid_argument, "UvLabeler: the label must be gray8 of the UV image's size");
    const auto wr = static_cast<float>(config_.weight_r), wg = static_cast<float>(config_.weight_g),
               wb = static_cast<float>(config_.weight_b);
    const float wsum = wr + wg + wb;
    for (int y = 0; y < height_; ++y) {
        const std::uint8_t* p = uv.row(y);
        float* f = feature_.ptr<float>(y);
        if (uv.format == PixelFormat::rgb8)
            for (int x = 0; x < width_; ++x, p += 3)
                f[x] = wr * static_cast<float>(p[0]) + wg * static_cast<float>(p[1]) + wb * static_cast<float>(p[2]);
        else
            for (int x = 0; x < width_; ++x) f[x] = wsum * static_cast<float>(p[x]);
    }
    if (config_.smoothing_sigma_px > 0.0)
        cv::GaussianBlur(feature_, smooth_, cv::Size(0, 0), config_.smoothing_sigma_px, config_.smoothing_sigma_px,
                         cv::BORDER_REPLICATE);
    else
        feature_.copyTo(smooth_);

    const auto threshold = static_cast<float>(config_.threshold);
    const bool centre_line = config_.mode == UvLabelConfig::Mode::centre_line;
    if (centre_line) {
        cv::Sobel(smooth_, dxx_, CV_32F, 2, 0, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
        cv::Sobel(smooth_, dyy_, CV_32F, 0, 2, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
        cv::Sobel(smooth_, dxy_, CV_32F, 1, 1, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
    }
    const auto s = static_cast<float>(config_.ridge_offset_px);
    for (int y = 0; y < height_; ++y) {
        const float* g = smooth_.ptr<float>(y);
        std::uint8_t* out = glow_.ptr<std::uint8_t>(y);
        for (int x = 0; x < width_; ++x) {
            out[x] = 0;
            if (!(g[x] > threshold)) continue;
            if (!centre_line) {
                out[x] = 1;
                continue;
            }
            // The ridge's normal: eigenvector of the Hessian's most negative
            // eigenvalue (a bright line curves down across itself).
            const float hxx = dxx_.ptr<float>(y)[x], hyy = dyy_.ptr<float>(y)[x], hxy = dxy_.ptr<float>(y)[x];
            const float half_trace = 0.5f * (hxx + hyy);
            const float disc = std::sqrt(std::max(0.0f, half_trace * half_trace - (hxx * hyy - hxy * hxy)));
            const float l1 = half_trace - disc;
            if (!(l1 < 0.0f)) continue;
            float nx = hxy, ny = l1 - hxx;
            const float ax = l1 - hyy, ay = hxy;
            if (ax * ax + ay * ay > nx * nx + ny * ny) {
                nx = ax;
                ny = ay;
            }
            const float norm = std::sqrt(nx * nx + ny * ny);
            if (!(norm > 0.0f)) continue;
            nx *= s / norm;
            ny *= s / norm;
            const auto fx = static_cast<float>(x), fy = static_cast<float>(y);
            if (g[x] >= sample(smooth_, fx + nx, fy + ny) && g[x] >= sample(smooth_, fx - nx, fy - ny)) out[x] = 1;
        }
    }

    const int n = cv::connectedComponentsWithStats(glow_, components_, stats_, centroids_, 8, CV_32S);
    for (int y = 0; y < height_; ++y) {
        const std::int32_t* c = components_.ptr<std::int32_t>(y);
        std::uint8_t* out = label.row(y);
        for (int x = 0; x < width_; ++x) {
            const std::int32_t k = c[x];
            out[x] = k > 0 && k < n && stats_.at<std::int32_t>(k, cv::CC_STAT_AREA) >= config_.min_component_px ? 255 : 0;
        }
    }
    return {};
}

} // namespace sb::detect
