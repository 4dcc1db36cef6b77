// The per-frame renderer: see stereo_renderer.hpp for the life cycle.
//
// Per camera and frame:
//  1. the tiles (16 x 16 px) the last frame drew on are copied back from the
//     sharp static background into the work image;
//  2. the shadows of the thread, needle and gripper are cast along the light
//     onto the table/pad plane and darken the work image;
//  3. the gripper (shaft, wrist, two jaws: capsules) is drawn with a depth
//     buffer and analytic edge coverage;
//  4. the thin strands (thread, needle) are rasterised as capsules into a
//     strand layer that resolves joints (max coverage along one strand) and
//     crossings (the nearer strand in front), then composited with a depth
//     test against the gripper and the static surface;
//  5. the touched tiles are blurred (3x3), the rest comes from the
//     pre-blurred background, and the frame's exposure and sensor noise are
//     applied while writing the caller's image.
// All buffers are sized by the constructor; only the touched tiles of the
// per-pass layers are cleared (lazily, on first touch).
#include "suturebox/sim/stereo_renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "render_internal.hpp"

namespace sb::sim {

namespace {

using Vec3 = Eigen::Vector3d;
using render::kTile;

constexpr double kNear = 5.0;           ///< mm, near clipping plane
constexpr float kShadowHiddenMm = 1.0f;  ///< a shadow point this far behind the visible surface is hidden
constexpr int kNoiseLen = 1 << 18;      ///< sensor noise table (int8, Q4 sigma 1)
constexpr int kNeedleSegments = 24;
constexpr int kMaxGripperParts = 4;
constexpr float kInf = std::numeric_limits<float>::infinity();
const Vec3 kLight(1.0, 0.96, 0.88);

enum class Strand : std::uint8_t { none = 0, thread = 1, needle = 2 };

/// One pixel of the strand layer (thread + needle).
struct StrandPx {
    float cov = 0.0f;
    float z = kInf;
    float col[3] = {0, 0, 0}; ///< visible-light colour, 0..255
    float uv[3] = {0, 0, 0};  ///< UV-light colour, 0..255
    float thread_z = kInf;    ///< nearest camera z where the thread covers the pixel centre
    float needle_z = kInf;    ///< same for the needle
    std::int16_t idx = 0;     ///< segment index (thread) or needle segment
    Strand strand = Strand::none;
};

struct Frag {
    float cov, z;
    float col[3];
    float uv[3];
    std::int16_t idx;
    Strand strand;
    bool solid;
};

struct Capsule {
    Vec3 a, b;
    double ra, rb;
    Vec3 albedo;
    double spec, shininess;
};

/// What a capsule's rasteriser hands to the shader of one pixel.
struct PixelHit {
    int x, y;
    std::size_t i;  ///< pixel index
    double d;       ///< distance of the pixel centre to the projected axis (px)
    double r;       ///< projected radius there (px)
    double s;       ///< signed offset across the capsule, -1..1
    double t;       ///< 3D parameter along the axis, 0..1
    double z_axis;  ///< camera z of the axis point
};

double overlap_coverage(double d, double r) noexcept {
    return std::clamp(std::min(d + r, 0.5) - std::max(d - r, -0.5), 0.0, 1.0);
}

bool finite(const Vec3& v) noexcept { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

bool finite(const Eigen::Isometry3d& T) noexcept { return T.matrix().allFinite(); }

double smoothstep(double e0, double e1, double x) noexcept {
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

/// 1D value noise along the node index.
double noise1(std::uint64_t seed, double x) noexcept {
    const double f = std::floor(x);
    const auto i = static_cast<std::int64_t>(f);
    double t = x - f;
    t = t * t * (3.0 - 2.0 * t);
    const double a = render::hash01(seed, i), b = render::hash01(seed, i + 1);
    return a + (b - a) * t;
}

} // namespace

struct StereoRenderer::Impl {
    StereoCameraRig rig;
    std::array<render::Camera, 2> cams;
    std::array<render::CameraBuffers, 2> buf;
    render::NoiseLattice lattice;
    RenderScene scene;
    bool prepared = false;

    int tiles_x = 0, tiles_y = 0;
    std::vector<StrandPx> strand;
    std::vector<float> gz, gcov, shadow;
    std::vector<int> tile_stamp, touched;
    int stamp = 0, touched_count = 0;
    std::vector<std::int8_t> noise;
    std::vector<std::uint8_t> row_tmp;

    // Per frame.
    std::array<float, kMaxThreadNodes> paint{}, node_shade{}, arclen{};
    std::array<Capsule, kMaxGripperParts> parts{};
    int part_count = 0;
    std::array<Vec3, kNeedleSegments + 1> needle_pts{};
    Vec3 L = Vec3::UnitZ();
    double same_strand_mm = 3.0;

    explicit Impl(const StereoCameraRig& r) : rig(r) {
        const auto npx = static_cast<std::size_t>(std::max(rig.width, 1)) * static_cast<std::size_t>(std::max(rig.height, 1));
        tiles_x = (rig.width + kTile - 1) / kTile;
        tiles_y = (rig.height + kTile - 1) / kTile;
        const auto ntiles = static_cast<std::size_t>(std::max(tiles_x * tiles_y, 1));
        for (int c = 0; c < 2; ++c) {
            cams[static_cast<std::size_t>(c)] = render::make_camera(rig, c);
            auto& b = buf[static_cast<std::size_t>(c)];
            for (auto* v : {&b.vis_bg, &b.vis_bg_blur, &b.vis_work, &b.uv_bg, &b.uv_bg_blur, &b.uv_work}) v->assign(3 * npx, 0);
            b.surface_z.assign(npx, kInf);
            b.vis_dirty.assign(ntiles, 0);
            b.uv_dirty.assign(ntiles, 0);
        }
        strand.assign(npx, StrandPx{});
        gz.assign(npx, kInf);
        gcov.assign(npx, 0.0f);
        shadow.assign(npx, 0.0f);
        tile_stamp.assign(ntiles, -1);
        touched.assign(ntiles, 0);
        noise.resize(kNoiseLen);
        Rng rng(0x5e9503e15eull);
        for (auto& n : noise) n = static_cast<std::int8_t>(std::clamp(std::lround(16.0 * rng.normal()), -127l, 127l));
        row_tmp.assign(3 * static_cast<std::size_t>(std::max(rig.width, 1)), 0);
    }

    std::size_t index(int x, int y) const noexcept {
        return static_cast<std::size_t>(y) * static_cast<std::size_t>(rig.width) + static_cast<std::size_t>(x);
    }

    /// Marks the tiles under a pixel rectangle (inclusive) as drawn on in
    /// this pass, clearing their layers on first touch.
    void touch(int x0, int y0, int x1, int y1) noexcept {
        const int tx0 = x0 / kTile, tx1 = x1 / kTile, ty0 = y0 / kTile, ty1 = y1 / kTile;
        for (int ty = ty0; ty <= ty1; ++ty)
            for (int tx = tx0; tx <= tx1; ++tx) {
                const int tile = ty * tiles_x + tx;
                if (tile_stamp[static_cast<std::size_t>(tile)] == stamp) continue;
                tile_stamp[static_cast<std::size_t>(tile)] = stamp;
                touched[static_cast<std::size_t>(touched_count++)] = tile;
                const int px0 = tx * kTile, py0 = ty * kTile;
                const int px1 = std::min(px0 + kTile, rig.width), py1 = std::min(py0 + kTile, rig.height);
                for (int y = py0; y < py1; ++y) {
                    const std::size_t i0 = index(px0, y), n = static_cast<std::size_t>(px1 - px0);
                    std::fill_n(strand.begin() + static_cast<std::ptrdiff_t>(i0), n, StrandPx{});
                    std::fill_n(gz.begin() + static_cast<std::ptrdiff_t>(i0), n, kInf);
                    std::fill_n(gcov.begin() + static_cast<std::ptrdiff_t>(i0), n, 0.0f);
                    std::fill_n(shadow.begin() + static_cast<std::ptrdiff_t>(i0), n, 0.0f);
                }
            }
    }

    bool tile_touched(int tx, int ty) const noexcept {
        return tile_stamp[static_cast<std::size_t>(ty * tiles_x + tx)] == stamp;
    }

    void restore(const std::vector<std::uint8_t>& bg, std::vector<std::uint8_t>& work, const std::vector<int>& tiles,
                 int count) noexcept {
        for (int k = 0; k < count; ++k) {
            const int tile = tiles[static_cast<std::size_t>(k)];
            const int tx = tile % tiles_x, ty = tile / tiles_x;
            const int px0 = tx * kTile, py0 = ty * kTile;
            const int px1 = std::min(px0 + kTile, rig.width), py1 = std::min(py0 + kTile, rig.height);
            for (int y = py0; y < py1; ++y) {
                const std::size_t o = 3 * index(px0, y);
                std::memcpy(work.data() + o, bg.data() + o, 3 * static_cast<std::size_t>(px1 - px0));
            }
        }
    }

    Vec3 to_cam(const render::Camera& cam, const Vec3& p) const noexcept { return cam.R * p + cam.t; }

    /// Rasterises the capsule a-b (radii ra, rb in mm) in camera `cam`,
    /// calling shade(PixelHit) for every pixel within `margin` px of it.
    template <class Shade>
    void raster(const render::Camera& cam, const Vec3& a_w, const Vec3& b_w, double ra, double rb, double margin,
                Shade&& shade) noexcept {
        Vec3 a = to_cam(cam, a_w), b = to_cam(cam, b_w);
        if (a.z() < kNear && b.z() < kNear) return;
        if (a.z() < kNear) {
            const double f = (kNear - a.z()) / (b.z() - a.z());
            a = a + f * (b - a);
            ra = ra + f * (rb - ra);
        } else if (b.z() < kNear) {
            const double f = (kNear - b.z()) / (a.z() - b.z());
            b = b + f * (a - b);
            rb = rb + f * (ra - rb);
        }
        const double ua = rig.fx * a.x() / a.z() + rig.cx, va = rig.fy * a.y() / a.z() + rig.cy;
        const double ub = rig.fx * b.x() / b.z() + rig.cx, vb = rig.fy * b.y() / b.z() + rig.cy;
        const double rpa = ra * rig.fx / a.z(), rpb = rb * rig.fx / b.z();
        const double ext = std::max(rpa, rpb) + margin + 1.0;
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min(ua, ub) - ext)));
        const int x1 = std::min(rig.width - 1, static_cast<int>(std::ceil(std::max(ua, ub) + ext)));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min(va, vb) - ext)));
        const int y1 = std::min(rig.height - 1, static_cast<int>(std::ceil(std::max(va, vb) + ext)));
        if (x0 > x1 || y0 > y1) return;
        touch(std::max(0, x0 - 2), std::max(0, y0 - 2), std::min(rig.width - 1, x1 + 2), std::min(rig.height - 1, y1 + 2));
        const double ex = ub - ua, ey = vb - va;
        const double len2 = ex * ex + ey * ey;
        const double inv_len = len2 > 1e-12 ? 1.0 / std::sqrt(len2) : 0.0;
        const double iza = 1.0 / a.z(), izb = 1.0 / b.z();
        const double reach = std::max(rpa, rpb) + margin + 0.5;
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                const double wx = x - ua, wy = y - va;
                const double t2 = len2 > 1e-12 ? std::clamp((wx * ex + wy * ey) / len2, 0.0, 1.0) : 0.0;
                const double dx = wx - t2 * ex, dy = wy - t2 * ey;
                const double d2 = dx * dx + dy * dy;
                if (d2 > reach * reach) continue;
                PixelHit h;
                h.x = x;
                h.y = y;
                h.i = index(x, y);
                h.d = std::sqrt(d2);
                h.r = rpa + t2 * (rpb - rpa);
                const double perp = (wx * -ey + wy * ex) * inv_len; // signed, +: left of a->b
                h.s = h.r > 1e-9 ? std::clamp(perp / std::max(h.r, 0.5), -1.0, 1.0) : 0.0;
                const double iz = (1.0 - t2) * iza + t2 * izb;
                h.z_axis = 1.0 / iz;
                h.t = t2 * izb / iz;
                shade(h);
            }
        }
    }

    /// Across/towards-camera frame of a capsule for its tube normals: n(s) =
    /// across * s + towards * sqrt(1 - s^2), `across` matching the sign of
    /// PixelHit::s in camera `cam`.
    void tube_frame(const render::Camera& cam, const Vec3& a, const Vec3& b, Vec3& across, Vec3& towards) const noexcept {
        const Vec3 mid = 0.5 * (a + b);
        Vec3 axis = b - a;
        const double len = axis.norm();
        axis = len > 1e-12 ? Vec3(axis / len) : Vec3::UnitX();
        const Vec3 v = (cam.centre - mid).normalized();
        towards = v - v.dot(axis) * axis;
        towards = towards.norm() > 1e-9 ? Vec3(towards.normalized()) : v;
        across = axis.cross(towards).normalized();
        // Screen direction of `across` vs the rasteriser's +perp (left of a->b).
        const Vec3 ca = to_cam(cam, a), cb = to_cam(cam, b), cm = to_cam(cam, mid), cx = to_cam(cam, mid + across);
        const double ex = cb.x() / cb.z() - ca.x() / ca.z(), ey = cb.y() / cb.z() - ca.y() / ca.z();
        const double qx = cx.x() / cx.z() - cm.x() / cm.z(), qy = cx.y() / cx.z() - cm.y() / cm.z();
        if (qx * -ey + qy * ex < 0.0) across = -across;
    }

    /// Where a point's shadow falls along the light: the pad top if it lands
    /// there, else the table. false if the point is below the surface.
    bool shadow_point(const Vec3& p, Vec3& q, double& h) const noexcept {
        const Phantom& pad = scene.phantom;
        const double s_top = (p.z() - pad.thickness) / L.z();
        if (s_top >= 0.0) {
            const Vec3 q_top = p - s_top * L;
            if (pad.contains_xy(q_top.head<2>())) {
                q = q_top;
                h = s_top;
                return true;
            }
        } else if (pad.contains_xy(p.head<2>())) {
            return false;
        }
        const double s0 = p.z() / L.z();
        if (s0 < 0.0) return false;
        q = p - s0 * L;
        h = s0;
        return true;
    }

    /// Darkens the static surface under the shadow of segment a-b (cast
    /// along the frame's light onto the pad's top or the table), only where
    /// that receiving point is what the camera sees: the shadow of a thread
    /// lying on the table behind the pad falls on the table, hidden by the
    /// pad, and must not show on the pad's top in front of it.
    void cast_shadow(const render::Camera& cam, const render::CameraBuffers& receiver, const Vec3& a, const Vec3& b,
                     double r, double strength) noexcept {
        Vec3 qa, qb;
        double ha = 0.0, hb = 0.0;
        const bool oka = shadow_point(a, qa, ha), okb = shadow_point(b, qb, hb);
        if (!oka && !okb) return;
        if (!oka) { qa = qb; ha = hb; }
        if (!okb) { qb = qa; hb = ha; }
        const double h = 0.5 * (ha + hb);
        constexpr double kPenumbra = 0.035; // lamp's angular size, rad
        const double za = std::max(kNear, to_cam(cam, qa).z()), zb = std::max(kNear, to_cam(cam, qb).z());
        const double pen = h * kPenumbra * rig.fx / (0.5 * (za + zb));
        raster(cam, qa, qb, r, r, pen + 1.0, [&](const PixelHit& p) {
            // The receiving surface lies in one plane along the shadow's
            // axis, so its depth there matches the visible surface's within
            // a fraction of a millimetre; the pad is several mm thick.
            if (p.z_axis > receiver.surface_z[p.i] + kShadowHiddenMm) return;
            const double outer = p.r + 0.5 + pen;
            const double profile = std::clamp((outer - p.d) / (1.0 + 2.0 * pen), 0.0, 1.0);
            const double peak = (p.r + 0.5) / (p.r + 0.5 + pen);
            float& sh = shadow[p.i];
            sh = std::max(sh, static_cast<float>(strength * std::min(1.0, peak) * profile));
        });
    }

    void build_frame(const FrameState& f) noexcept {
        L = (scene.light_direction.normalized() + f.light_jitter).normalized();
        // Paint coverage and shade along the thread, per node index.
        for (int k = 0; k < f.node_count; ++k) {
            const auto kk = static_cast<std::size_t>(k);
            const double weak = smoothstep(0.38, 0.18, noise1(f.paint_seed, k / 14.0));
            const double block = std::floor(k / 33.0);
            const double gap_at = block * 33.0 + 33.0 * render::hash01(f.paint_seed ^ 0x9a9ull, static_cast<std::int64_t>(block));
            const double gap_len = render::hash01(f.paint_seed ^ 0x1e9ull, static_cast<std::int64_t>(block)) < 0.55
                                       ? 2.0 + 4.0 * render::hash01(f.paint_seed ^ 0x2e9ull, static_cast<std::int64_t>(block))
                                       : 0.0;
            double p = (1.0 - 0.62 * weak) * (0.9 + 0.1 * render::hash01(f.paint_seed, k, 3));
            if (k >= gap_at && k < gap_at + gap_len) p = 0.06;
            paint[kk] = static_cast<float>(p);
            node_shade[kk] = static_cast<float>(0.86 + 0.14 * noise1(scene.appearance_seed ^ 0x7e4dull, k / 9.0));
            arclen[kk] = k == 0 ? 0.0f : arclen[kk - 1] + static_cast<float>((f.thread_nodes[k] - f.thread_nodes[k - 1]).norm());
        }
        same_strand_mm = 2.5 + 4.0 * f.thread_radius_mm;
        // Gripper parts, sorted later per camera.
        part_count = 0;
        if (f.gripper.visible) {
            const GripperPose& g = f.gripper;
            const Vec3 o = g.T_world_tip.translation();
            const Eigen::Matrix3d R = g.T_world_tip.linear();
            const Vec3 z = R.col(2), y = R.col(1);
            parts[0] = {o - 7.0 * z, o - g.shaft_length_mm * z, g.shaft_radius_mm, g.shaft_radius_mm, Vec3(0.15, 0.15, 0.17), 0.5, 28.0};
            parts[1] = {o - 0.2 * z, o - 7.0 * z, 0.62 * g.shaft_radius_mm, 0.62 * g.shaft_radius_mm, Vec3(0.52, 0.52, 0.55), 0.9, 40.0};
            const double half = 0.5 * g.jaw_angle_rad;
            for (int j = 0; j < 2; ++j) {
                const double sgn = j == 0 ? 1.0 : -1.0;
                const Vec3 dir = std::cos(half) * z + sgn * std::sin(half) * y;
                parts[static_cast<std::size_t>(2 + j)] = {o + sgn * 0.3 * y, o + sgn * 0.3 * y + g.jaw_length_mm * dir, 1.5, 0.8,
                                                          Vec3(0.60, 0.60, 0.62), 1.0, 50.0};
            }
            part_count = 4;
        }
        if (f.needle.visible) {
            for (int k = 0; k <= kNeedleSegments; ++k) {
                const double ang = f.needle.arc_rad * k / kNeedleSegments;
                needle_pts[static_cast<std::size_t>(k)] =
                    f.needle.T_world_needle * Vec3(f.needle.radius_mm * std::cos(ang), f.needle.radius_mm * std::sin(ang), 0.0);
            }
        }
    }

    /// Rasterises one strand segment a-e (the needle wire or the thread) as
    /// a shaded tube of `radius` into the strand layer, hidden where it is
    /// below the surface. shade(n, H, sq, t, col, uv) gives the visible and
    /// UV colours of the tube point with normal n (sq: how squarely it faces
    /// the camera, t: position along the segment; H: the half vector of the
    /// frame's light L).
    template <class Shade>
    void strand_segment(const render::Camera& cam, const render::CameraBuffers& b, const Vec3& a, const Vec3& e,
                        double radius, int idx, Strand kind, Shade&& shade) noexcept {
        Vec3 across, towards;
        tube_frame(cam, a, e, across, towards);
        const Vec3 H = (L + towards).normalized();
        raster(cam, a, e, radius, radius, 0.0, [&](const PixelHit& p) {
            const double cov = overlap_coverage(p.d, p.r);
            if (cov <= 0.0) return;
            const double sq = std::sqrt(std::max(0.0, 1.0 - p.s * p.s));
            const auto z = static_cast<float>(p.z_axis - radius * sq);
            if (z > b.surface_z[p.i] + 0.02f) return;
            const Vec3 n = across * p.s + towards * sq;
            Vec3 col, uvc;
            shade(n, H, sq, p.t, col, uvc);
            Frag fr{static_cast<float>(cov), z, {}, {}, static_cast<std::int16_t>(idx), kind, p.d <= std::max(p.r, 0.5)};
            for (int ch = 0; ch < 3; ++ch) {
                fr.col[ch] = static_cast<float>(col[ch]);
                fr.uv[ch] = static_cast<float>(uvc[ch]);
            }
            merge(strand[p.i], fr);
        });
    }

    void merge(StrandPx& px, const Frag& f) const noexcept {
        if (f.solid) {
            if (f.strand == Strand::thread) px.thread_z = std::min(px.thread_z, f.z);
            else px.needle_z = std::min(px.needle_z, f.z);
        }
        auto assign = [&] {
            px.cov = f.cov;
            px.z = f.z;
            px.idx = f.idx;
            px.strand = f.strand;
            for (int c = 0; c < 3; ++c) {
                px.col[c] = f.col[c];
                px.uv[c] = f.uv[c];
            }
        };
        if (px.strand == Strand::none) {
            assign();
            return;
        }
        bool same = px.strand == f.strand;
        if (same) {
            if (f.strand == Strand::needle) same = std::abs(px.idx - f.idx) <= 3;
            else same = std::abs(arclen[static_cast<std::size_t>(px.idx)] - arclen[static_cast<std::size_t>(f.idx)]) < same_strand_mm;
        }
        if (same) {
            if (f.cov > px.cov) assign();
            return;
        }
        // A crossing: the nearer strand over the farther.
        const bool f_front = f.z < px.z;
        const float fc = f_front ? f.cov : px.cov, bc = f_front ? px.cov : f.cov;
        const float cov = fc + (1.0f - fc) * bc;
        if (cov <= 0.0f) return;
        for (int c = 0; c < 3; ++c) {
            const float fcol = f_front ? f.col[c] : px.col[c], bcol = f_front ? px.col[c] : f.col[c];
            const float fuv = f_front ? f.uv[c] : px.uv[c], buv = f_front ? px.uv[c] : f.uv[c];
            px.col[c] = (fcol * fc + bcol * bc * (1.0f - fc)) / cov;
            px.uv[c] = (fuv * fc + buv * bc * (1.0f - fc)) / cov;
        }
        px.cov = cov;
        if (f_front) {
            px.z = f.z;
            px.idx = f.idx;
            px.strand = f.strand;
        }
    }

    void render_camera(int c, const FrameState& f, ImageView vis, ImageView uv, ImageView mask, std::uint16_t* seg) noexcept;
    void finish(const std::vector<std::uint8_t>& bg_blur, const std::vector<std::uint8_t>& work, ImageView out, int cam,
                std::uint64_t seed, double gain, double sigma) noexcept;
};

void StereoRenderer::Impl::render_camera(int c, const FrameState& f, ImageView vis, ImageView uv, ImageView mask,
                                         std::uint16_t* seg) noexcept {
    const render::Camera& cam = cams[static_cast<std::size_t>(c)];
    render::CameraBuffers& b = buf[static_cast<std::size_t>(c)];
    const bool do_vis = !vis.empty(), do_uv = !uv.empty();
    ++stamp;
    touched_count = 0;
    if (do_vis) restore(b.vis_bg, b.vis_work, b.vis_dirty, b.vis_dirty_count);
    if (do_uv) restore(b.uv_bg, b.uv_work, b.uv_dirty, b.uv_dirty_count);
    const int W = rig.width;

    // Shadows on the static surface (visible light only).
    if (do_vis) {
        for (int k = 0; k + 1 < f.node_count; ++k)
            cast_shadow(cam, b, f.thread_nodes[k], f.thread_nodes[k + 1], f.thread_radius_mm, 0.42);
        if (f.needle.visible)
            for (int k = 0; k < kNeedleSegments; k += 2)
                cast_shadow(cam, b, needle_pts[static_cast<std::size_t>(k)], needle_pts[static_cast<std::size_t>(k + 2)],
                            f.needle.wire_radius_mm, 0.40);
        for (int p = 0; p < part_count; ++p) {
            const Capsule& cap = parts[static_cast<std::size_t>(p)];
            const int pieces = p == 0 ? 8 : 1;
            for (int k = 0; k < pieces; ++k) {
                const Vec3 a = cap.a + (cap.b - cap.a) * (static_cast<double>(k) / pieces);
                const Vec3 e = cap.a + (cap.b - cap.a) * (static_cast<double>(k + 1) / pieces);
                cast_shadow(cam, b, a, e, 0.5 * (cap.ra + cap.rb), 0.55);
            }
        }
        for (int k = 0; k < touched_count; ++k) {
            const int tile = touched[static_cast<std::size_t>(k)];
            const int px0 = (tile % tiles_x) * kTile, py0 = (tile / tiles_x) * kTile;
            for (int y = py0; y < std::min(py0 + kTile, rig.height); ++y)
                for (int x = px0; x < std::min(px0 + kTile, W); ++x) {
                    const std::size_t i = index(x, y);
                    if (shadow[i] <= 0.0f) continue;
                    const float keep = 1.0f - shadow[i];
                    for (int ch = 0; ch < 3; ++ch) {
                        std::uint8_t& v = b.vis_work[3 * i + static_cast<std::size_t>(ch)];
                        v = static_cast<std::uint8_t>(static_cast<float>(v) * keep + 0.5f);
                    }
                }
        }
    }

    // Gripper: back to front.
    std::array<int, kMaxGripperParts> order{};
    std::array<double, kMaxGripperParts> depth{};
    for (int p = 0; p < part_count; ++p) {
        order[static_cast<std::size_t>(p)] = p;
        const Capsule& cap = parts[static_cast<std::size_t>(p)];
        depth[static_cast<std::size_t>(p)] = to_cam(cam, 0.5 * (cap.a + cap.b)).z();
    }
    for (int k = 1; k < part_count; ++k) // insertion sort, farthest first
        for (int j = k; j > 0 && depth[static_cast<std::size_t>(order[static_cast<std::size_t>(j - 1)])] <
                                     depth[static_cast<std::size_t>(order[static_cast<std::size_t>(j)])];
             --j)
            std::swap(order[static_cast<std::size_t>(j - 1)], order[static_cast<std::size_t>(j)]);
    for (int k = 0; k < part_count; ++k) {
        const Capsule& cap = parts[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])];
        Vec3 across, towards;
        tube_frame(cam, cap.a, cap.b, across, towards);
        const Vec3 H = (L + towards).normalized();
        raster(cam, cap.a, cap.b, cap.ra, cap.rb, 0.0, [&](const PixelHit& p) {
            const double cov = overlap_coverage(p.d, p.r);
            if (cov <= 0.0) return;
            const double rw = cap.ra + p.t * (cap.rb - cap.ra);
            const double sq = std::sqrt(std::max(0.0, 1.0 - p.s * p.s));
            const auto z = static_cast<float>(p.z_axis - rw * sq);
            if (z > b.surface_z[p.i] + 0.05f) return;
            if (z > gz[p.i] + 0.2f && gcov[p.i] >= 0.99f) return;
            const Vec3 n = across * p.s + towards * sq;
            const double diff = std::max(0.0, n.dot(L));
            const double spec = cap.spec * std::pow(std::max(0.0, n.dot(H)), cap.shininess);
            const auto a = static_cast<float>(cov);
            if (do_vis) {
                const Vec3 col = 255.0 * (cap.albedo.cwiseProduct(kLight) * (0.25 + 0.75 * diff) + spec * kLight);
                for (int ch = 0; ch < 3; ++ch) {
                    std::uint8_t& v = b.vis_work[3 * p.i + static_cast<std::size_t>(ch)];
                    v = render::to_u8(v * (1.0 - a) + col[ch] * a);
                }
            }
            if (do_uv) {
                const Vec3 col = 255.0 * (Vec3(0.05, 0.035, 0.085) * (0.5 + diff) + spec * Vec3(0.10, 0.07, 0.20));
                for (int ch = 0; ch < 3; ++ch) {
                    std::uint8_t& v = b.uv_work[3 * p.i + static_cast<std::size_t>(ch)];
                    v = render::to_u8(v * (1.0 - a) + col[ch] * a);
                }
            }
            gz[p.i] = std::min(gz[p.i], z);
            gcov[p.i] = std::max(gcov[p.i], a);
        });
    }

    // Strands: the needle, then the thread.
    if (f.needle.visible) {
        const double rw = f.needle.wire_radius_mm;
        for (int k = 0; k < kNeedleSegments; ++k)
            strand_segment(cam, b, needle_pts[static_cast<std::size_t>(k)], needle_pts[static_cast<std::size_t>(k + 1)], rw,
                           k, Strand::needle,
                           [&](const Vec3& n, const Vec3& H, double, double, Vec3& col, Vec3& uvc) {
                               const double diff = std::max(0.0, n.dot(L));
                               const double spec = 1.3 * std::pow(std::max(0.0, n.dot(H)), 36.0);
                               col = 255.0 * (Vec3(0.46, 0.46, 0.49).cwiseProduct(kLight) * (0.3 + 0.7 * diff) + spec * kLight);
                               uvc = 255.0 * (Vec3(0.06, 0.045, 0.10) * (0.5 + diff) + spec * Vec3(0.12, 0.08, 0.24));
                           });
    }
    const double r = f.thread_radius_mm;
    const Vec3 kAmbient(0.36, 0.28, 0.27);
    for (int k = 0; k + 1 < f.node_count; ++k) {
        const double sh = node_shade[static_cast<std::size_t>(k)];
        const double pa = paint[static_cast<std::size_t>(k)], pb = paint[static_cast<std::size_t>(k + 1)];
        strand_segment(cam, b, f.thread_nodes[k], f.thread_nodes[k + 1], r, k, Strand::thread,
                       [&](const Vec3& n, const Vec3& H, double sq, double t, Vec3& col, Vec3& uvc) {
                           const double diff = std::max(0.0, n.dot(L));
                           // A braided suture scatters light inside its fibres: wrapped
                           // diffuse lighting, so its side away from the lamp is not black
                           // (a lit white thread reads brighter than the pad, as in the paper's images).
                           const double wrap = std::max(0.0, (n.dot(L) + 0.7) / 1.7);
                           const double spec = 0.32 * std::pow(std::max(0.0, n.dot(H)), 20.0);
                           col = 255.0 * (Vec3(0.92, 0.88, 0.78).cwiseProduct(kLight).cwiseProduct(kAmbient + Vec3::Constant(0.72 * wrap)) * sh +
                                          spec * kLight);
                           const double glow = (pa + t * (pb - pa)) * (0.72 + 0.28 * sq);
                           uvc = 255.0 * (Vec3(0.08, 0.055, 0.13) * (0.6 + 0.4 * diff) + glow * Vec3(0.42, 0.98, 0.68));
                       });
    }

    // Composite the strand layer; the ground-truth mask.
    if (!mask.empty())
        for (int y = 0; y < rig.height; ++y) std::memset(mask.row(y), 0, static_cast<std::size_t>(W));
    if (seg != nullptr) std::fill_n(seg, static_cast<std::size_t>(W) * static_cast<std::size_t>(rig.height), kNoSegment);
    for (int k = 0; k < touched_count; ++k) {
        const int tile = touched[static_cast<std::size_t>(k)];
        const int px0 = (tile % tiles_x) * kTile, py0 = (tile / tiles_x) * kTile;
        for (int y = py0; y < std::min(py0 + kTile, rig.height); ++y)
            for (int x = px0; x < std::min(px0 + kTile, W); ++x) {
                const std::size_t i = index(x, y);
                const StrandPx& px = strand[i];
                if (px.strand == Strand::none) continue;
                const float a = px.z < gz[i] ? px.cov : px.cov * (1.0f - gcov[i]);
                if (a > 0.0f) {
                    for (int ch = 0; ch < 3; ++ch) {
                        const auto o = 3 * i + static_cast<std::size_t>(ch);
                        if (do_vis) b.vis_work[o] = render::to_u8(b.vis_work[o] * (1.0f - a) + px.col[ch] * a);
                        if (do_uv) b.uv_work[o] = render::to_u8(b.uv_work[o] * (1.0f - a) + px.uv[ch] * a);
                    }
                }
                const bool visible = px.thread_z < kInf && px.thread_z < px.needle_z && (px.thread_z < gz[i] || gcov[i] < 0.5f);
                if (visible && !mask.empty()) mask.row(y)[x] = 255;
                if (visible && seg != nullptr && px.strand == Strand::thread) seg[i] = static_cast<std::uint16_t>(px.idx);
            }
    }

    const std::uint64_t seed = hash64(f.frame_seed * 4 + static_cast<std::uint64_t>(c));
    if (do_vis) finish(b.vis_bg_blur, b.vis_work, vis, c, seed, f.exposure_gain, 2.2);
    if (do_uv) finish(b.uv_bg_blur, b.uv_work, uv, c, seed ^ 0x0f1e2d3c4b5a6978ull, f.exposure_gain, 3.2);
    if (do_vis) {
        std::copy_n(touched.begin(), touched_count, b.vis_dirty.begin());
        b.vis_dirty_count = touched_count;
    }
    if (do_uv) {
        std::copy_n(touched.begin(), touched_count, b.uv_dirty.begin());
        b.uv_dirty_count = touched_count;
    }
}

void StereoRenderer::Impl::finish(const std::vector<std::uint8_t>& bg_blur, const std::vector<std::uint8_t>& work, ImageView out,
                                  int cam, std::uint64_t seed, double gain, double sigma) noexcept {
    const int W = rig.width, Hh = rig.height;
    const auto row_bytes = static_cast<std::size_t>(3 * W);
    const int g = static_cast<int>(std::lround(256.0 * std::clamp(gain, 0.0, 4.0)));
    const int amp = static_cast<int>(std::lround(16.0 * sigma));
    std::uint8_t* tmp = row_tmp.data();
    for (int y = 0; y < Hh; ++y) {
        const int ty = y / kTile;
        const std::uint8_t* bg_row = bg_blur.data() + static_cast<std::size_t>(y) * row_bytes;
        const std::uint8_t* r0 = work.data() + static_cast<std::size_t>(std::max(y - 1, 0)) * row_bytes;
        const std::uint8_t* r1 = work.data() + static_cast<std::size_t>(y) * row_bytes;
        const std::uint8_t* r2 = work.data() + static_cast<std::size_t>(std::min(y + 1, Hh - 1)) * row_bytes;
        for (int tx = 0; tx < tiles_x; ++tx) {
            const int x0 = tx * kTile, x1 = std::min(x0 + kTile, W);
            if (!tile_touched(tx, ty)) {
                std::memcpy(tmp + 3 * x0, bg_row + 3 * x0, 3 * static_cast<std::size_t>(x1 - x0));
                continue;
            }
            for (int x = x0; x < x1; ++x) {
                const int xl = std::max(x - 1, 0) * 3, xc = x * 3, xr = std::min(x + 1, W - 1) * 3;
                for (int ch = 0; ch < 3; ++ch) {
                    const int v = (r0[xl + ch] + 2 * r0[xc + ch] + r0[xr + ch]) + 2 * (r1[xl + ch] + 2 * r1[xc + ch] + r1[xr + ch]) +
                                  (r2[xl + ch] + 2 * r2[xc + ch] + r2[xr + ch]);
                    tmp[xc + ch] = static_cast<std::uint8_t>((v + 8) >> 4);
                }
            }
        }
        const std::uint64_t off =
            hash64(seed ^ (static_cast<std::uint64_t>(y) * 0x9E3779B97F4A7C15ull) ^ static_cast<std::uint64_t>(cam)) %
            static_cast<std::uint64_t>(kNoiseLen - static_cast<int>(row_bytes));
        const std::int8_t* nz = noise.data() + off;
        std::uint8_t* o = out.row(y);
        for (std::size_t i = 0; i < row_bytes; ++i) {
            const int v = (tmp[i] * g + nz[i] * amp + 128) >> 8;
            o[i] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
        }
    }
}

StereoRenderer::StereoRenderer(const StereoCameraRig& rig) : impl_(std::make_unique<Impl>(rig)) {}
StereoRenderer::~StereoRenderer() = default;

const StereoCameraRig& StereoRenderer::rig() const noexcept { return impl_->rig; }

Eigen::Vector3d StereoRenderer::frame_light_direction(const FrameState& frame) const noexcept {
    return (impl_->scene.light_direction.normalized() + frame.light_jitter).normalized();
}

Status StereoRenderer::prepare(const RenderScene& scene) noexcept {
    Impl& m = *impl_;
    const Phantom& pad = scene.phantom;
    if (m.rig.width <= 0 || m.rig.height <= 0 || !(m.rig.fx > 0.0) || !(m.rig.fy > 0.0))
        return fail(Errc::invalid_argument, "stereo renderer: the rig has no image size or focal length");
    if (!(pad.size_x > 0.0) || !(pad.size_y > 0.0) || !(pad.thickness > 0.0) || !std::isfinite(pad.yaw) ||
        !pad.centre.allFinite() || !pad.wound_local.allFinite())
        return fail(Errc::invalid_argument, "stereo renderer: degenerate phantom");
    if (!finite(scene.light_direction) || !(scene.light_direction.z() > 0.05 * scene.light_direction.norm()))
        return fail(Errc::invalid_argument, "stereo renderer: the light must come from above the table");
    m.scene = scene;
    m.lattice.fill(scene.appearance_seed ^ 0xa77ea5a9ceull);
    for (int c = 0; c < 2; ++c) render::render_static_scene(m.rig, c, scene, m.lattice, m.buf[static_cast<std::size_t>(c)]);
    m.prepared = true;
    return {};
}

namespace {

Status check_view(const ImageView& v, const StereoCameraRig& rig, PixelFormat format) noexcept {
    if (v.empty()) return {};
    if (v.width != rig.width || v.height != rig.height)
        return fail(Errc::invalid_argument, "stereo renderer: a target image is not the rig's size");
    if (v.format != format) return fail(Errc::invalid_argument, "stereo renderer: a target image has the wrong pixel format");
    if (v.stride < static_cast<std::size_t>(v.width) * static_cast<std::size_t>(channels_of(format)))
        return fail(Errc::invalid_argument, "stereo renderer: a target image's stride is shorter than its row");
    return {};
}

} // namespace

Status StereoRenderer::render(const FrameState& f, const RenderTargets& t) noexcept {
    Impl& m = *impl_;
    if (!m.prepared) return fail(Errc::not_ready, "stereo renderer: render() before prepare()");
    for (const ImageView* v : {&t.left, &t.right, &t.uv_left, &t.uv_right})
        if (auto st = check_view(*v, m.rig, PixelFormat::rgb8); !st) return st;
    for (const ImageView* v : {&t.mask_left, &t.mask_right})
        if (auto st = check_view(*v, m.rig, PixelFormat::gray8); !st) return st;
    if (f.node_count < 0) return fail(Errc::invalid_argument, "stereo renderer: negative node count");
    if (f.node_count > kMaxThreadNodes) return fail(Errc::capacity_exceeded, "stereo renderer: more thread nodes than kMaxThreadNodes");
    if (f.node_count > 0 && f.thread_nodes == nullptr)
        return fail(Errc::invalid_argument, "stereo renderer: node_count > 0 with no node array");
    for (int k = 0; k < f.node_count; ++k)
        if (!finite(f.thread_nodes[k])) return fail(Errc::invalid_argument, "stereo renderer: a thread node is not finite");
    if (!(f.thread_radius_mm > 0.0) || !(f.thread_radius_mm < 10.0))
        return fail(Errc::invalid_argument, "stereo renderer: thread radius outside (0, 10) mm");
    if (!std::isfinite(f.exposure_gain) || f.exposure_gain <= 0.0 || !finite(f.light_jitter))
        return fail(Errc::invalid_argument, "stereo renderer: exposure gain or light jitter out of range");
    const Vec3 L = m.scene.light_direction.normalized() + f.light_jitter;
    if (!(L.z() > 0.05 * L.norm())) return fail(Errc::invalid_argument, "stereo renderer: the jittered light is not above the table");
    if (f.needle.visible && (!finite(f.needle.T_world_needle) || !(f.needle.radius_mm > 0.0) || !(f.needle.wire_radius_mm > 0.0) ||
                             !std::isfinite(f.needle.arc_rad)))
        return fail(Errc::invalid_argument, "stereo renderer: bad needle pose");
    if (f.gripper.visible && (!finite(f.gripper.T_world_tip) || !std::isfinite(f.gripper.jaw_angle_rad) ||
                              !(f.gripper.jaw_length_mm > 0.0) || !(f.gripper.shaft_radius_mm > 0.0) ||
                              !(f.gripper.shaft_length_mm > 0.0)))
        return fail(Errc::invalid_argument, "stereo renderer: bad gripper pose");

    m.build_frame(f);
    if (!t.left.empty() || !t.uv_left.empty() || !t.mask_left.empty() || t.segment_left != nullptr)
        m.render_camera(0, f, t.left, t.uv_left, t.mask_left, t.segment_left);
    if (!t.right.empty() || !t.uv_right.empty() || !t.mask_right.empty() || t.segment_right != nullptr)
        m.render_camera(1, f, t.right, t.uv_right, t.mask_right, t.segment_right);
    return {};
}

} // namespace sb::sim
