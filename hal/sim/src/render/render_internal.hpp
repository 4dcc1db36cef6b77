#pragma once
// Internals of sb_sim_render shared by the static scene (static_scene.cpp)
// and the per-frame renderer (stereo_renderer.cpp). Not installed.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/sim/random.hpp"
#include "suturebox/sim/stereo_renderer.hpp"

namespace sb::sim::render {

inline constexpr int kTile = 16; ///< dirty-tile edge in pixels

/// One rectified camera of the rig: p_cam = R * p_world + t.
struct Camera {
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< in the world
};

inline Camera make_camera(const StereoCameraRig& rig, int cam) {
    const Eigen::Isometry3d inv = rig.T_world_left.inverse();
    Camera c;
    c.R = inv.linear();
    c.t = inv.translation() - Eigen::Vector3d(cam == 0 ? 0.0 : rig.baseline, 0.0, 0.0);
    c.centre = rig.T_world_left * Eigen::Vector3d(cam == 0 ? 0.0 : rig.baseline, 0.0, 0.0);
    return c;
}

/// Everything static of one camera: the backgrounds (sharp, to restore the
/// tiles a frame drew on, and pre-blurred, for the untouched tiles) and the
/// depth of the static surface, for hiding what lies below it.
struct CameraBuffers {
    std::vector<std::uint8_t> vis_bg, vis_bg_blur, vis_work;
    std::vector<std::uint8_t> uv_bg, uv_bg_blur, uv_work;
    std::vector<float> surface_z; ///< camera z of the table/phantom at each pixel centre
    std::vector<int> vis_dirty, uv_dirty; ///< tiles of *_work that differ from *_bg
    int vis_dirty_count = 0, uv_dirty_count = 0;
};

/// Stateless hash of a few integers to [0, 1).
inline double hash01(std::uint64_t seed, std::int64_t a, std::int64_t b = 0) noexcept {
    std::uint64_t k = seed ^ (static_cast<std::uint64_t>(a) * 0x9E3779B97F4A7C15ull);
    k = hash64(k ^ (static_cast<std::uint64_t>(b) * 0xC2B2AE3D27D4EB4Full));
    return static_cast<double>(k >> 11) * 0x1.0p-53;
}

/// A 256 x 256 lattice of random values for value noise: a table look-up
/// per lattice point instead of a hash (prepare() evaluates millions).
struct NoiseLattice {
    static constexpr int kSize = 256;
    std::vector<float> v = std::vector<float>(kSize * kSize);

    void fill(std::uint64_t seed) noexcept {
        Rng rng(seed);
        for (auto& x : v) x = static_cast<float>(rng.uniform());
    }
    double at(std::int64_t ix, std::int64_t iy) const noexcept {
        return v[static_cast<std::size_t>((ix & (kSize - 1)) + kSize * (iy & (kSize - 1)))];
    }
    /// Smooth (C1) value noise in [0, 1).
    double noise(double x, double y) const noexcept {
        const double fx = std::floor(x), fy = std::floor(y);
        const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
        double tx = x - fx, ty = y - fy;
        tx = tx * tx * (3.0 - 2.0 * tx);
        ty = ty * ty * (3.0 - 2.0 * ty);
        const double a = at(ix, iy), b = at(ix + 1, iy), c = at(ix, iy + 1), d = at(ix + 1, iy + 1);
        const double ab = a + (b - a) * tx, cd = c + (d - c) * tx;
        return ab + (cd - ab) * ty;
    }
    /// Fractal sum of `octaves` noises, in [0, 1).
    double fbm(double x, double y, int octaves) const noexcept {
        double sum = 0.0, amp = 0.5, norm = 0.0;
        for (int o = 0; o < octaves; ++o) {
            sum += amp * noise(x, y);
            norm += amp;
            amp *= 0.5;
            x = 2.03 * x + 17.1;
            y = 2.03 * y - 5.3;
        }
        return sum / norm;
    }
};

inline std::uint8_t to_u8(double v) noexcept {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0l, 255l));
}

/// 3x3 binomial blur of a whole RGB image (borders clamped).
void blur3x3_rgb(const std::uint8_t* src, std::uint8_t* dst, int width, int height) noexcept;

/// Renders the static scene of camera `cam` into its buffers.
void render_static_scene(const StereoCameraRig& rig, int cam, const RenderScene& scene, const NoiseLattice& noise,
                         CameraBuffers& out) noexcept;

} // namespace sb::sim::render
