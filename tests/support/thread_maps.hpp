#pragma once
// Test support: probability maps of a known 3D thread, drawn as a ridge
// about a pixel wide (as the detector's output on the simulated thread), for
// the tests of the tracer, the 3D tracing and the tracker.
#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"

namespace sb::test {

/// A ZED-Mini-like rectified pair: f = 700 px, principal point (640, 360),
/// baseline 63 (mm in the tests that use it).
inline RectifiedStereo zed_mini_like_stereo() {
    Eigen::Matrix<double, 3, 4> P1, P2;
    P1 << 700, 0, 640, 0, 0, 700, 360, 0, 0, 0, 1, 0;
    P2 = P1;
    P2(0, 3) = -700.0 * 63.0;
    return *RectifiedStereo::from_projections(P1, P2);
}

/// Draws the segment a-b into `img` (gray8), keeping the brighter value.
inline void draw_ridge(ImageBuffer& img, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const Eigen::Vector2d ab = b - a;
    for (int y = static_cast<int>(std::min(a.y(), b.y())) - 3; y <= static_cast<int>(std::max(a.y(), b.y())) + 3; ++y)
        for (int x = static_cast<int>(std::min(a.x(), b.x())) - 3; x <= static_cast<int>(std::max(a.x(), b.x())) + 3; ++x) {
            if (x < 0 || y < 0 || x >= img.width() || y >= img.height()) continue;
            const Eigen::Vector2d q(x, y);
            const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
            const double v = std::max(0.0, 1.0 - (a + ab * t - q).norm());
            auto& px = img.data()[static_cast<std::size_t>(y) * img.stride() + static_cast<std::size_t>(x)];
            px = static_cast<std::uint8_t>(std::max<int>(px, static_cast<int>(std::lround(255.0 * v))));
        }
}

/// Draws the thread `point(s)`, s in [0, 1], into both maps (600 segments).
/// Returns false when a point is behind the cameras.
template <class PointAt>
bool draw_thread_pair(const RectifiedStereo& stereo, PointAt point, ImageBuffer& left, ImageBuffer& right) {
    Eigen::Vector2d pl, pr;
    for (int k = 0; k <= 600; ++k) {
        auto px = stereo.project(point(k / 600.0));
        if (!px) return false;
        if (k > 0) {
            draw_ridge(left, pl, px->left);
            draw_ridge(right, pr, px->right);
        }
        pl = px->left;
        pr = px->right;
    }
    return true;
}

} // namespace sb::test
