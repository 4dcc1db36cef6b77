// The HSV colour-threshold baseline and its oracle tuner; see hsv_threshold.hpp.
#include "suturebox/detection/hsv_threshold.hpp"

#include <opencv2/imgproc.hpp>

namespace sb::detect {

namespace {

Status check_rgb(const ImageView& rgb, int width, int height) {
    if (rgb.empty() || rgb.format != PixelFormat::rgb8 || rgb.width != width || rgb.height != height)
        return fail(Errc::invalid_argument, "HSV threshold: expected an rgb8 image of the configured size");
    return {};
}

/// RGB view -> HSV into `hsv` (reallocated only when the size changes).
void to_hsv(const ImageView& rgb, cv::Mat& hsv) {
    const cv::Mat src(rgb.height, rgb.width, CV_8UC3, rgb.data, rgb.stride);
    cv::cvtColor(src, hsv, cv::COLOR_RGB2HSV);
}

constexpr int kH = HsvThresholdTuner::kHueBins;
constexpr int kL = HsvThresholdTuner::kLevelBins;
constexpr std::size_t bin(int h, int s, int v) {
    return (static_cast<std::size_t>(h) * kL + static_cast<std::size_t>(s)) * kL + static_cast<std::size_t>(v);
}

} // namespace

Status HsvRange::validate() const noexcept {
    const auto in = [](int x, int hi) { return x >= 0 && x <= hi; };
    if (!in(h_min, 179) || !in(h_max, 179)) return fail(Errc::invalid_argument, "HSV hue bounds must be in [0, 179]");
    if (!in(s_min, 255) || !in(s_max, 255) || !in(v_min, 255) || !in(v_max, 255))
        return fail(Errc::invalid_argument, "HSV saturation/value bounds must be in [0, 255]");
    if (s_min > s_max || v_min > v_max) return fail(Errc::invalid_argument, "HSV ranges must have min <= max");
    return {};
}

Result<HsvThresholdDetector> HsvThresholdDetector::create(int width, int height, const HsvRange& range) {
    if (width <= 0 || height <= 0) return fail(Errc::invalid_argument, "HsvThresholdDetector: image size must be positive");
    if (auto v = range.validate(); !v) return Unexpected(v.error());
    HsvThresholdDetector d;
    d.width_ = width;
    d.height_ = height;
    d.range_ = range;
    d.hsv_.create(height, width, CV_8UC3);
    return d;
}

Status HsvThresholdDetector::detect(const ImageView& rgb, const ImageView& mask) {
    if (auto c = check_rgb(rgb, width_, height_); !c) return c;
    if (mask.empty() || mask.format != PixelFormat::gray8 || mask.width != width_ || mask.height != height_)
        return fail(Errc::invalid_argument, "HsvThresholdDetector: the mask must be gray8 of the image's size");
    to_hsv(rgb, hsv_);
    for (int y = 0; y < height_; ++y) {
        const std::uint8_t* p = hsv_.ptr<std::uint8_t>(y);
        std::uint8_t* m = mask.row(y);
        for (int x = 0; x < width_; ++x, p += 3) m[x] = range_.contains(p[0], p[1], p[2]) ? 255 : 0;
    }
    return {};
}

HsvThresholdTuner::HsvThresholdTuner()
    : thread_(static_cast<std::size_t>(kH) * kL * kL, 0), background_(static_cast<std::size_t>(kH) * kL * kL, 0) {}

Status HsvThresholdTuner::add(const ImageView& rgb, const ImageView& truth) {
    if (auto c = check_rgb(rgb, rgb.width, rgb.height); !c) return c;
    if (truth.empty() || truth.format != PixelFormat::gray8 || truth.width != rgb.width || truth.height != rgb.height)
        return fail(Errc::invalid_argument, "HsvThresholdTuner: the truth mask must be gray8 of the image's size");
    to_hsv(rgb, hsv_);
    for (int y = 0; y < rgb.height; ++y) {
        const std::uint8_t* p = hsv_.ptr<std::uint8_t>(y);
        const std::uint8_t* t = truth.row(y);
        for (int x = 0; x < rgb.width; ++x, p += 3) {
            const std::size_t b = bin(p[0] / 4, p[1] / 4, p[2] / 4);
            if (t[x] > 127) {
                ++thread_[b];
                ++thread_total_;
            } else {
                ++background_[b];
            }
        }
    }
    return {};
}

Result<HsvThresholdTuner::Best> HsvThresholdTuner::best() const {
    if (thread_total_ == 0) return fail(Errc::invalid_argument, "HsvThresholdTuner: no thread pixels were added");
    // For every hue range (start, length), accumulate the (s, v) histograms
    // of its bins, turn them into sums over s <= s_bin and v >= v_bin, and
    // score every corner. 45 * 45 ranges * 3 passes over 64 * 64 cells.
    std::vector<std::int64_t> t_sv(static_cast<std::size_t>(kL) * kL), b_sv(t_sv.size());
    std::vector<std::int64_t> t_cum(t_sv.size()), b_cum(t_sv.size());
    Best best;
    double best_iou = -1.0;
    for (int start = 0; start < kH; ++start) {
        std::fill(t_sv.begin(), t_sv.end(), 0);
        std::fill(b_sv.begin(), b_sv.end(), 0);
        for (int len = 1; len <= kH; ++len) {
            const int h = (start + len - 1) % kH;
            for (std::size_t i = 0; i < t_sv.size(); ++i) {
                t_sv[i] += thread_[bin(h, 0, 0) + i];
                b_sv[i] += background_[bin(h, 0, 0) + i];
            }
            for (int s = 0; s < kL; ++s)
                for (int v = kL - 1; v >= 0; --v) {
                    const std::size_t i = static_cast<std::size_t>(s) * kL + static_cast<std::size_t>(v);
                    std::int64_t tc = t_sv[i], bc = b_sv[i];
                    if (s > 0) tc += t_cum[i - kL], bc += b_cum[i - kL];
                    if (v < kL - 1) tc += t_cum[i + 1], bc += b_cum[i + 1];
                    if (s > 0 && v < kL - 1) tc -= t_cum[i - kL + 1], bc -= b_cum[i - kL + 1];
                    t_cum[i] = tc;
                    b_cum[i] = bc;
                    const double iou = static_cast<double>(tc) / static_cast<double>(thread_total_ + bc);
                    if (iou > best_iou) {
                        best_iou = iou;
                        best.range = HsvRange{4 * start, len == kH ? 179 : 4 * h + 3, 0, 4 * s + 3, 4 * v, 255};
                        if (len == kH) best.range.h_min = 0;
                        best.counts = MaskCounts{tc, bc, thread_total_ - tc};
                    }
                }
        }
    }
    return best;
}

} // namespace sb::detect
