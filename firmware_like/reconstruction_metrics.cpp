// The figures of `suturebox eval reconstruction` (reconstruction_metrics.hpp).
#include "reconstruction_metrics.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "suturebox/geometry/segment_distance.hpp"

namespace sb::eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

double ratio(double num, double den) noexcept { return den > 0.0 ? num / den : kNaN; }

/// Clips the segment [a, b] to the box [lo, hi] (Liang-Barsky); false when
/// nothing of it is inside.
bool clip_segment(Eigen::Vector2d& a, Eigen::Vector2d& b, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
    double t0 = 0.0, t1 = 1.0;
    const Eigen::Vector2d d = b - a;
    for (int axis = 0; axis < 2; ++axis) {
        for (int side = 0; side < 2; ++side) {
            const double p = side == 0 ? -d[axis] : d[axis];
            const double q = side == 0 ? a[axis] - lo[axis] : hi[axis] - a[axis];
            if (p == 0.0) {
                if (q < 0.0) return false;
                continue;
            }
            const double r = q / p;
            if (p < 0.0) t0 = std::max(t0, r);
            else t1 = std::min(t1, r);
        }
    }
    if (t0 > t1) return false;
    const Eigen::Vector2d a0 = a;
    a = a0 + t0 * d;
    b = a0 + t1 * d;
    return true;
}

} // namespace

double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) noexcept {
    return geo::segment_distance(p, a, b);
}

double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept {
    return geo::segment_distance(p, a, b);
}

double polyline_distance(const Eigen::Vector3d& p, const Eigen::MatrixX3d& line) noexcept {
    if (line.rows() == 0) return kInf;
    if (line.rows() == 1) return (p - line.row(0).transpose()).norm();
    double best = kInf;
    for (Eigen::Index k = 0; k + 1 < line.rows(); ++k)
        best = std::min(best, segment_distance(p, Eigen::Vector3d(line.row(k).transpose()),
                                               Eigen::Vector3d(line.row(k + 1).transpose())));
    return best;
}

double polyline_length(const Eigen::MatrixX3d& line) noexcept {
    double sum = 0.0;
    for (Eigen::Index k = 0; k + 1 < line.rows(); ++k) sum += (line.row(k + 1) - line.row(k)).norm();
    return sum;
}

// ---- MaskIndex ----

MaskIndex::MaskIndex(const ImageView& mask) {
    if (mask.empty() || mask.format != PixelFormat::gray8) return;
    width_ = mask.width;
    height_ = mask.height;
    thread_.assign(static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_), 0);
    // distanceTransform measures from each non-zero pixel to the nearest zero
    // pixel: thread pixels are the zeros.
    cv::Mat background(height_, width_, CV_8UC1);
    for (int y = 0; y < height_; ++y) {
        const std::uint8_t* row = mask.row(y);
        for (int x = 0; x < width_; ++x) {
            const bool thread = row[x] > 127;
            thread_[index(x, y)] = thread ? 1 : 0;
            background.at<std::uint8_t>(y, x) = thread ? 0 : 255;
            if (thread) pixels_.emplace_back(x, y);
        }
    }
    if (pixels_.empty()) return;
    cv::Mat dist;
    cv::distanceTransform(background, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    to_thread_.resize(thread_.size());
    for (int y = 0; y < height_; ++y)
        for (int x = 0; x < width_; ++x) to_thread_[index(x, y)] = dist.at<float>(y, x);
}

double MaskIndex::distance(const Eigen::Vector2d& p) const {
    if (pixels_.empty() || !p.allFinite()) return kInf;
    // Nearest in-image pixel q: the nearest thread pixel to p lies within
    // D(q) + |p - q| of p (triangle inequality), whatever D's own accuracy
    // (a small slack covers float rounding of the transform).
    const double qx = std::clamp(std::round(p.x()), 0.0, static_cast<double>(width_ - 1));
    const double qy = std::clamp(std::round(p.y()), 0.0, static_cast<double>(height_ - 1));
    const double dq = to_thread_[index(static_cast<int>(qx), static_cast<int>(qy))];
    const double bound = (dq + (p - Eigen::Vector2d(qx, qy)).norm()) * (1.0 + 1e-5) + 1e-3;
    const double x0 = std::max(0.0, std::ceil(p.x() - bound)), x1 = std::min(width_ - 1.0, std::floor(p.x() + bound));
    const double y0 = std::max(0.0, std::ceil(p.y() - bound)), y1 = std::min(height_ - 1.0, std::floor(p.y() + bound));
    double best2 = kInf;
    const double area = (x1 - x0 + 1.0) * (y1 - y0 + 1.0);
    if (x1 < x0 || y1 < y0 || area > static_cast<double>(pixels_.size())) {
        for (const Eigen::Vector2i& q : pixels_) best2 = std::min(best2, (q.cast<double>() - p).squaredNorm());
        return std::sqrt(best2);
    }
    for (int y = static_cast<int>(y0); y <= static_cast<int>(y1); ++y)
        for (int x = static_cast<int>(x0); x <= static_cast<int>(x1); ++x)
            if (thread_[index(x, y)] != 0) best2 = std::min(best2, (Eigen::Vector2d(x, y) - p).squaredNorm());
    if (best2 == kInf) // cannot happen (the bound holds a thread pixel); stay exact anyway
        for (const Eigen::Vector2i& q : pixels_) best2 = std::min(best2, (q.cast<double>() - p).squaredNorm());
    return std::sqrt(best2);
}

std::size_t MaskIndex::covered_pixels(std::span<const Eigen::Vector2d> points, std::span<const std::uint8_t> valid,
                                      double radius) const {
    if (pixels_.empty() || points.empty()) return 0;
    std::vector<std::uint8_t> hit(thread_.size(), 0);
    std::size_t count = 0;
    auto ok = [&](std::size_t k) { return (valid.empty() || valid[k] != 0) && points[k].allFinite(); };
    auto mark = [&](int x, int y, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        const std::size_t i = index(x, y);
        if (thread_[i] == 0 || hit[i] != 0) return;
        if (segment_distance(Eigen::Vector2d(x, y), a, b) <= radius) {
            hit[i] = 1;
            ++count;
        }
    };
    auto cover = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        const double x0 = std::max(0.0, std::ceil(std::min(a.x(), b.x()) - radius));
        const double x1 = std::min(width_ - 1.0, std::floor(std::max(a.x(), b.x()) + radius));
        const double y0 = std::max(0.0, std::ceil(std::min(a.y(), b.y()) - radius));
        const double y1 = std::min(height_ - 1.0, std::floor(std::max(a.y(), b.y()) + radius));
        if (x1 < x0 || y1 < y0) return;
        // A long segment's box can be most of the image: then the pixel list is shorter.
        if ((x1 - x0 + 1.0) * (y1 - y0 + 1.0) > static_cast<double>(pixels_.size())) {
            for (const Eigen::Vector2i& q : pixels_) mark(q.x(), q.y(), a, b);
            return;
        }
        for (int y = static_cast<int>(y0); y <= static_cast<int>(y1); ++y)
            for (int x = static_cast<int>(x0); x <= static_cast<int>(x1); ++x) mark(x, y, a, b);
    };
    for (std::size_t k = 0; k < points.size(); ++k) {
        if (!ok(k)) continue;
        const bool prev = k > 0 && ok(k - 1);
        const bool next = k + 1 < points.size() && ok(k + 1);
        if (next) cover(points[k], points[k + 1]);
        else if (!prev) cover(points[k], points[k]);
    }
    return count;
}

// ---- projection and one frame ----

ProjectedCurve project_curve(const RectifiedStereo& stereo, const Eigen::MatrixX3d& curve) {
    ProjectedCurve out;
    const auto m = static_cast<std::size_t>(curve.rows());
    out.left.assign(m, Eigen::Vector2d::Zero());
    out.right.assign(m, Eigen::Vector2d::Zero());
    out.valid.assign(m, 0);
    for (std::size_t k = 0; k < m; ++k) {
        auto px = stereo.project(curve.row(static_cast<Eigen::Index>(k)).transpose());
        if (!px) {
            ++out.behind_camera;
            continue;
        }
        out.left[k] = px->left;
        out.right[k] = px->right;
        out.valid[k] = 1;
    }
    return out;
}

FrameScore score_frame(const RectifiedStereo& stereo, const Eigen::MatrixX3d& curve, const FrameTruth& truth,
                       double coverage_radius_px) {
    FrameScore s;
    const ProjectedCurve proj = project_curve(stereo, curve);
    s.points_behind_camera = proj.behind_camera;
    for (int c = 0; c < 2; ++c) {
        const MaskIndex* mask = c == 0 ? truth.mask_left : truth.mask_right;
        const std::vector<Eigen::Vector2d>& px = c == 0 ? proj.left : proj.right;
        if (mask == nullptr) {
            ++s.images_without_mask;
            continue;
        }
        if (mask->empty()) {
            ++s.images_with_empty_mask;
            continue;
        }
        ++s.images_scored;
        for (std::size_t k = 0; k < px.size(); ++k) {
            if (proj.valid[k] == 0) continue;
            const double d = mask->distance(px[k]);
            s.reprojection_sum_px += d;
            s.reprojection_max_px = std::max(s.reprojection_max_px, d);
            ++s.reprojection_points;
        }
        s.gt_pixels += mask->pixel_count();
        s.gt_pixels_covered += mask->covered_pixels(px, proj.valid, coverage_radius_px);
    }
    if (truth.gt_curve != nullptr && truth.gt_curve->rows() > 0 && curve.rows() > 0) {
        const Eigen::MatrixX3d& gt = *truth.gt_curve;
        s.has_gt_curve = true;
        for (Eigen::Index k = 0; k < curve.rows(); ++k) {
            const double d = polyline_distance(curve.row(k).transpose(), gt);
            s.model_to_gt_sum += d;
            s.model_to_gt_max = std::max(s.model_to_gt_max, d);
        }
        s.model_points = static_cast<std::size_t>(curve.rows());
        for (Eigen::Index k = 0; k < gt.rows(); ++k) {
            const double d = polyline_distance(gt.row(k).transpose(), curve);
            s.gt_to_model_sum += d;
            s.gt_to_model_max = std::max(s.gt_to_model_max, d);
        }
        s.gt_points = static_cast<std::size_t>(gt.rows());
        s.model_length = polyline_length(curve);
        s.gt_length = polyline_length(gt);
    }
    return s;
}

// ---- sums per group ----

void GroupScore::add(const FrameScore& s, double scale) {
    ++frames;
    ++scored;
    images_scored += s.images_scored;
    images_without_mask += s.images_without_mask;
    images_with_empty_mask += s.images_with_empty_mask;
    reprojection_points += s.reprojection_points;
    reprojection_sum_px += s.reprojection_sum_px;
    reprojection_max_px = std::max(reprojection_max_px, s.reprojection_max_px);
    points_behind_camera += s.points_behind_camera;
    gt_pixels += s.gt_pixels;
    gt_pixels_covered += s.gt_pixels_covered;
    if (!s.has_gt_curve) {
        ++frames_without_gt_curve;
        return;
    }
    ++curve_frames;
    model_points += s.model_points;
    model_to_gt_sum += scale * s.model_to_gt_sum;
    model_to_gt_max = std::max(model_to_gt_max, scale * s.model_to_gt_max);
    gt_points += s.gt_points;
    gt_to_model_sum += scale * s.gt_to_model_sum;
    gt_to_model_max = std::max(gt_to_model_max, scale * s.gt_to_model_max);
    const double abs_err = scale * std::abs(s.model_length - s.gt_length);
    length_abs_sum += abs_err;
    length_abs_max = std::max(length_abs_max, abs_err);
    if (s.gt_length > 0.0) {
        const double rel = std::abs(s.model_length - s.gt_length) / s.gt_length;
        ++length_rel_frames;
        length_rel_sum += rel;
        length_rel_max = std::max(length_rel_max, rel);
    }
}

double GroupScore::rejected_fraction() const noexcept { return ratio(rejected, frames); }
double GroupScore::reprojection_mean_px() const noexcept {
    return ratio(reprojection_sum_px, static_cast<double>(reprojection_points));
}
double GroupScore::reprojection_max() const noexcept { return reprojection_points ? reprojection_max_px : kNaN; }
double GroupScore::coverage() const noexcept {
    return ratio(static_cast<double>(gt_pixels_covered), static_cast<double>(gt_pixels));
}
double GroupScore::model_to_gt_mean() const noexcept { return ratio(model_to_gt_sum, static_cast<double>(model_points)); }
double GroupScore::model_to_gt_max_value() const noexcept { return model_points ? model_to_gt_max : kNaN; }
double GroupScore::gt_to_model_mean() const noexcept { return ratio(gt_to_model_sum, static_cast<double>(gt_points)); }
double GroupScore::gt_to_model_max_value() const noexcept { return gt_points ? gt_to_model_max : kNaN; }
double GroupScore::length_abs_mean() const noexcept { return ratio(length_abs_sum, curve_frames); }
double GroupScore::length_abs_max_value() const noexcept { return curve_frames ? length_abs_max : kNaN; }
double GroupScore::length_rel_mean() const noexcept { return ratio(length_rel_sum, length_rel_frames); }
double GroupScore::length_rel_max_value() const noexcept { return length_rel_frames ? length_rel_max : kNaN; }

void TierTable::add(int tier, const FrameScore& s, double scale) {
    groups[0].add(s, scale);
    if (tier >= 1 && tier <= 4) groups[static_cast<std::size_t>(tier)].add(s, scale);
}

void TierTable::add_rejected(int tier) {
    groups[0].add_rejected();
    if (tier >= 1 && tier <= 4) groups[static_cast<std::size_t>(tier)].add_rejected();
}

// ---- overlays ----

std::array<std::uint8_t, 3> parameter_colour(double t) noexcept {
    t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
    auto byte = [](double v) { return static_cast<std::uint8_t>(std::lround(255.0 * std::clamp(v, 0.0, 1.0))); };
    if (t <= 0.5) return {0, byte(2.0 * t), byte(1.0 - 2.0 * t)};
    return {byte(2.0 * t - 1.0), byte(2.0 - 2.0 * t), 0};
}

void draw_overlay(const ImageView& rgb, const MaskIndex* mask, std::span<const Eigen::Vector2d> points,
                  std::span<const std::uint8_t> valid) {
    if (rgb.empty() || rgb.format != PixelFormat::rgb8) return;
    cv::Mat img(rgb.height, rgb.width, CV_8UC3, rgb.data, rgb.stride);
    if (mask != nullptr && mask->width() == rgb.width && mask->height() == rgb.height) {
        // Faint yellow tint: 35% towards (255, 255, 0).
        constexpr std::array<double, 3> tint = {255.0, 255.0, 0.0};
        for (int y = 0; y < rgb.height; ++y) {
            std::uint8_t* row = rgb.row(y);
            for (int x = 0; x < rgb.width; ++x) {
                if (!mask->is_thread(x, y)) continue;
                for (int c = 0; c < 3; ++c) {
                    std::uint8_t& v = row[3 * x + c];
                    v = static_cast<std::uint8_t>(std::lround(0.65 * v + 0.35 * tint[static_cast<std::size_t>(c)]));
                }
            }
        }
    }
    constexpr int kShift = 4; // 1/16 px vertex precision
    const Eigen::Vector2d lo(-8.0, -8.0), hi(rgb.width + 8.0, rgb.height + 8.0);
    const std::size_t n = points.size();
    auto ok = [&](std::size_t k) { return (valid.empty() || valid[k] != 0) && points[k].allFinite(); };
    for (std::size_t k = 0; k + 1 < n; ++k) {
        if (!ok(k) || !ok(k + 1)) continue;
        Eigen::Vector2d a = points[k], b = points[k + 1];
        if (!clip_segment(a, b, lo, hi)) continue;
        const double t = n > 1 ? (static_cast<double>(k) + 0.5) / static_cast<double>(n - 1) : 0.0;
        const auto c = parameter_colour(t);
        auto fixed = [](const Eigen::Vector2d& p) {
            return cv::Point(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                             static_cast<int>(std::lround(p.y() * (1 << kShift))));
        };
        cv::line(img, fixed(a), fixed(b), cv::Scalar(c[0], c[1], c[2]), 2, cv::LINE_AA, kShift);
    }
}

} // namespace sb::eval
