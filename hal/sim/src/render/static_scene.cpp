// The static scene of one camera: the red cloth on the table, the suture pad
// (smooth underside or textured skin with incisions), their shading with the
// lamp's glare, vignetting; the same under UV light; the surface depth.
// Runs once per scene (prepare()), so it may be slow-ish, but it allocates
// nothing: every buffer was sized by the renderer's constructor.
#include <array>
#include <cmath>

#include "render_internal.hpp"

namespace sb::sim::render {

namespace {

using Vec3 = Eigen::Vector3d;

struct Incision {
    Eigen::Vector2d a, b; ///< pad frame, mm
    double half_width;    ///< of the open cut
};

constexpr int kMaxIncisions = 7;

struct SceneLook {
    std::array<Incision, kMaxIncisions> cuts{};
    int cut_count = 0;
};

SceneLook make_look(const RenderScene& scene) noexcept {
    SceneLook look;
    if (scene.phantom.side != PhantomSide::facing_up) return look;
    Rng rng(scene.appearance_seed ^ 0x1c15105ull);
    const double hx = 0.5 * scene.phantom.size_x - 12.0, hy = 0.5 * scene.phantom.size_y - 12.0;
    look.cut_count = 4 + rng.uniform_int(0, kMaxIncisions - 4);
    for (int i = 0; i < look.cut_count; ++i) {
        Eigen::Vector2d c;
        if (i == 0) c = scene.phantom.wound_local + Eigen::Vector2d(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
        else c = Eigen::Vector2d(rng.uniform(-hx, hx), rng.uniform(-hy, hy));
        const double ang = rng.uniform(0.0, M_PI);
        const double len = i == 0 ? 30.0 : rng.uniform(15.0, 45.0);
        const Eigen::Vector2d d(std::cos(ang), std::sin(ang));
        Incision& cut = look.cuts[static_cast<std::size_t>(i)];
        cut.a = c - 0.5 * len * d;
        cut.b = c + 0.5 * len * d;
        cut.half_width = rng.uniform(0.3, 0.55);
    }
    return look;
}

double smoothstep(double e0, double e1, double x) noexcept {
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

/// Lamp: warm white, distant. Ambient: the red room bounce.
const Vec3 kLightColour(1.0, 0.96, 0.88);
constexpr double kAmbient = 0.30;
constexpr double kDiffuse = 0.74;

Vec3 lit(const Vec3& albedo, const Vec3& n, const Vec3& L, const Vec3& H, double spec, double shininess, double glare = 0.0,
         double glare_shininess = 1.0) noexcept {
    const double diff = std::max(0.0, n.dot(L));
    const double nh = std::max(0.0, n.dot(H));
    const double s = spec * std::pow(nh, shininess) + (glare > 0.0 ? glare * std::pow(nh, glare_shininess) : 0.0);
    return albedo.cwiseProduct(kLightColour) * (kAmbient + kDiffuse * diff) + kLightColour * s;
}

/// Bump normal from the gradient of a noise field (pad or world frame).
Eigen::Vector2d noise_gradient(const NoiseLattice& nz, double x, double y, double scale, int octaves) noexcept {
    const double h = 0.35;
    const double f0 = nz.fbm(x / scale, y / scale, octaves);
    const double fx = nz.fbm(x / scale + h, y / scale, octaves);
    const double fy = nz.fbm(x / scale, y / scale + h, octaves);
    return {(fx - f0) / h, (fy - f0) / h};
}

enum class Hit { table, top, side };

} // namespace

void blur3x3_rgb(const std::uint8_t* src, std::uint8_t* dst, int width, int height) noexcept {
    const auto stride = static_cast<std::size_t>(width) * 3;
    for (int y = 0; y < height; ++y) {
        const std::uint8_t* r0 = src + static_cast<std::size_t>(std::max(y - 1, 0)) * stride;
        const std::uint8_t* r1 = src + static_cast<std::size_t>(y) * stride;
        const std::uint8_t* r2 = src + static_cast<std::size_t>(std::min(y + 1, height - 1)) * stride;
        std::uint8_t* out = dst + static_cast<std::size_t>(y) * stride;
        for (int x = 0; x < width; ++x) {
            const int xl = std::max(x - 1, 0) * 3, xc = x * 3, xr = std::min(x + 1, width - 1) * 3;
            for (int ch = 0; ch < 3; ++ch) {
                const int v = (r0[xl + ch] + 2 * r0[xc + ch] + r0[xr + ch]) + 2 * (r1[xl + ch] + 2 * r1[xc + ch] + r1[xr + ch]) +
                              (r2[xl + ch] + 2 * r2[xc + ch] + r2[xr + ch]);
                out[xc + ch] = static_cast<std::uint8_t>((v + 8) >> 4);
            }
        }
    }
}

void render_static_scene(const StereoCameraRig& rig, int cam, const RenderScene& scene, const NoiseLattice& nz,
                         CameraBuffers& out) noexcept {
    const Camera camera = make_camera(rig, cam);
    const Phantom& pad = scene.phantom;
    const Vec3 L = scene.light_direction.normalized();
    const SceneLook look = make_look(scene);
    const double c = std::cos(pad.yaw), s = std::sin(pad.yaw);
    const double hx = 0.5 * pad.size_x, hy = 0.5 * pad.size_y, T = pad.thickness;
    const Eigen::Matrix3d Rt = camera.R.transpose();
    const Vec3 o = camera.centre;
    // Ray origin in the pad frame (x, y along the pad's axes, z up).
    const Eigen::Vector2d o_l = pad.to_local(o.head<2>());
    const bool facing_up = pad.side == PhantomSide::facing_up;
    const double corner2 = rig.cx * rig.cx + rig.cy * rig.cy;

    for (int v = 0; v < rig.height; ++v) {
        for (int u = 0; u < rig.width; ++u) {
            const Vec3 d = Rt * Vec3((u - rig.cx) / rig.fx, (v - rig.cy) / rig.fy, 1.0); // camera z = 1 per unit t
            const Eigen::Vector2d d_l(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
            Hit hit = Hit::table;
            double t = -o.z() / d.z();
            Eigen::Vector2d side_n_l = Eigen::Vector2d::Zero();
            const double t_top = (T - o.z()) / d.z();
            const Eigen::Vector2d top_l = o_l + t_top * d_l;
            if (t_top > 0.0 && std::abs(top_l.x()) <= hx && std::abs(top_l.y()) <= hy) {
                hit = Hit::top;
                t = t_top;
            } else {
                // The four side faces, each seen only from outside.
                const double planes[4][3] = {{1, 0, hx}, {-1, 0, hx}, {0, 1, hy}, {0, -1, hy}};
                for (const auto& pl : planes) {
                    const double on = pl[0] * o_l.x() + pl[1] * o_l.y(), dn = pl[0] * d_l.x() + pl[1] * d_l.y();
                    if (on <= pl[2] || dn >= 0.0) continue;
                    const double ts = (pl[2] - on) / dn;
                    const Eigen::Vector2d q = o_l + ts * d_l;
                    const double z = o.z() + ts * d.z();
                    const double along = pl[0] != 0 ? q.y() : q.x();
                    const double extent = pl[0] != 0 ? hy : hx;
                    if (z >= 0.0 && z <= T && std::abs(along) <= extent && ts < t) {
                        t = ts;
                        hit = Hit::side;
                        side_n_l = Eigen::Vector2d(pl[0], pl[1]);
                    }
                }
            }
            const Vec3 p = o + t * d;
            const Vec3 V = -d.normalized();
            const Vec3 H = (L + V).normalized();
            Vec3 rgb, uv;
            if (hit == Hit::table) {
                // Red cloth: slow folds, a coarse weave, fine fibre grain.
                const Eigen::Vector2d g = noise_gradient(nz, p.x() + 300.0, p.y(), 45.0, 3);
                const Vec3 n = Vec3(-0.3 * g.x(), -0.3 * g.y(), 1.0).normalized();
                const double mottle = nz.fbm(p.x() / 14.0 + 40.0, p.y() / 14.0, 3);
                const double grain = nz.fbm(p.x() / 0.7, p.y() / 0.7 + 70.0, 2);
                const double weave = 0.5 + 0.25 * (std::sin(2.0 * M_PI * p.x() / 1.7) + std::sin(2.0 * M_PI * p.y() / 1.7));
                const double k = (0.88 + 0.16 * mottle) * (0.9 + 0.12 * grain) * (0.96 + 0.06 * weave);
                rgb = lit(Vec3(0.60, 0.075, 0.09) * k, n, L, H, 0.05, 8.0);
                uv = Vec3(0.045, 0.022, 0.085) * k * (0.6 + 0.5 * std::max(0.0, n.z()));
            } else if (hit == Hit::side) {
                const Vec3 n(c * side_n_l.x() - s * side_n_l.y(), s * side_n_l.x() + c * side_n_l.y(), 0.0);
                const double mottle = nz.fbm(p.x() / 6.0, p.z() / 6.0 + p.y() / 6.0, 2);
                const Vec3 albedo = facing_up ? Vec3(0.74, 0.44, 0.40) : Vec3(0.72, 0.36, 0.38);
                rgb = lit(albedo * (0.9 + 0.15 * mottle), n, L, H, 0.15, 10.0);
                uv = Vec3(0.06, 0.035, 0.10) * (0.9 + 0.15 * mottle);
            } else {
                const Eigen::Vector2d pl = pad.to_local(p.head<2>());
                // Rounded top edge: the normal tilts outward near the border,
                // which catches the lamp (reflections off the pad's edges).
                const double ex = hx - std::abs(pl.x()), ey = hy - std::abs(pl.y());
                Eigen::Vector2d tilt_l = Eigen::Vector2d::Zero();
                constexpr double kBevel = 2.2;
                if (ex < kBevel) tilt_l.x() += (pl.x() > 0 ? 1.0 : -1.0) * 1.2 * (1.0 - ex / kBevel);
                if (ey < kBevel) tilt_l.y() += (pl.y() > 0 ? 1.0 : -1.0) * 1.2 * (1.0 - ey / kBevel);
                Vec3 albedo;
                double spec = 0.0, shininess = 10.0, glare_k = 0.0, glare_e = 1.0;
                double uv_k = 1.0, uv_lip = 0.0;
                if (!facing_up) {
                    // Smooth silicone underside: pink, gently uneven, soft sheen.
                    const double mottle = nz.fbm(pl.x() / 9.0, pl.y() / 9.0, 3);
                    const double fine = nz.fbm(pl.x() / 1.5 + 90.0, pl.y() / 1.5, 2);
                    tilt_l += 0.10 * noise_gradient(nz, pl.x() + 500.0, pl.y(), 22.0, 2);
                    albedo = Vec3(0.78, 0.31, 0.33) * (0.9 + 0.14 * mottle + 0.04 * fine);
                    // A moderate lobe: the lamp's reflection is a pale patch
                    // where the thread loses its contrast and a colour
                    // threshold sees "thread" (the paper's low-contrast scenes).
                    spec = 0.55;
                    shininess = 40.0;
                    uv_k = 0.9 + 0.2 * mottle;
                } else {
                    // Skin: mottled colour, pores, a bumpy wet surface with glossy glare.
                    const double m1 = nz.fbm(pl.x() / 6.0 + 11.0, pl.y() / 6.0, 3);
                    const double m2 = nz.fbm(pl.x() / 2.2 + 50.0, pl.y() / 2.2, 2);
                    albedo = Vec3(0.84, 0.50, 0.46) * (0.82 + 0.28 * m1);
                    albedo.x() += 0.08 * (m2 - 0.5);
                    albedo.y() -= 0.07 * (m2 - 0.5);
                    // Pores: one jittered dot per 0.8 mm cell.
                    const double cell = 0.8;
                    const double gx = std::floor(pl.x() / cell), gy = std::floor(pl.y() / cell);
                    const auto ix = static_cast<std::int64_t>(gx), iy = static_cast<std::int64_t>(gy);
                    const double px = (gx + 0.2 + 0.6 * nz.at(ix, iy + 91)) * cell;
                    const double py = (gy + 0.2 + 0.6 * nz.at(ix + 37, iy)) * cell;
                    const double pr = 0.10 + 0.12 * nz.at(ix + 5, iy + 13);
                    const double dp = std::hypot(pl.x() - px, pl.y() - py);
                    if (dp < pr) albedo *= 0.62 + 0.38 * dp / pr;
                    tilt_l += 0.10 * noise_gradient(nz, pl.x(), pl.y(), 1.6, 2) +
                              0.08 * noise_gradient(nz, pl.x() + 200.0, pl.y(), 6.0, 2);
                    const double wet = smoothstep(0.48, 0.75, nz.fbm(pl.x() / 8.0 + 100.0, pl.y() / 8.0, 3));
                    spec = 0.10;
                    shininess = 18.0;
                    glare_k = 0.25 + 1.8 * wet;
                    glare_e = 260.0;
                    uv_k = 0.85 + 0.3 * m1;
                    // Incisions: a dark open cut between bright, wet lips.
                    for (int i = 0; i < look.cut_count; ++i) {
                        const Incision& cut = look.cuts[static_cast<std::size_t>(i)];
                        const Eigen::Vector2d e = cut.b - cut.a;
                        const double tt = std::clamp((pl - cut.a).dot(e) / e.squaredNorm(), 0.0, 1.0);
                        const Eigen::Vector2d off = pl - (cut.a + tt * e);
                        const double dd = off.norm();
                        constexpr double kLip = 0.95;
                        if (dd > cut.half_width + kLip) continue;
                        if (dd < cut.half_width) {
                            const double depth = 1.0 - dd / cut.half_width;
                            albedo = Vec3(0.36, 0.07, 0.08) * (1.0 - 0.45 * depth);
                            spec = 0.05;
                            glare_k = 0.0;
                            tilt_l = Eigen::Vector2d::Zero();
                            uv_k = 0.4;
                        } else {
                            const double lip = 1.0 - (dd - cut.half_width) / kLip;
                            const double w = std::pow(lip, 0.6);
                            albedo = albedo * (1.0 - 0.85 * w) + Vec3(0.96, 0.92, 0.86) * (0.85 * w);
                            const Eigen::Vector2d away = dd > 1e-9 ? Eigen::Vector2d(off / dd) : Eigen::Vector2d::Zero();
                            tilt_l = tilt_l * (1.0 - w) - 0.55 * lip * away;
                            spec = std::max(spec, 1.4 * w);
                            shininess = 28.0;
                            uv_lip = std::max(uv_lip, w);
                        }
                    }
                }
                const Vec3 n = Vec3(-(c * tilt_l.x() - s * tilt_l.y()), -(s * tilt_l.x() + c * tilt_l.y()), 1.0).normalized();
                rgb = lit(albedo, n, L, H, spec, shininess, glare_k, glare_e);
                const double glare = std::pow(std::max(0.0, n.dot(H)), shininess) * spec +
                                     (glare_k > 0.0 ? glare_k * std::pow(std::max(0.0, n.dot(H)), glare_e) : 0.0);
                uv = Vec3(0.085, 0.05, 0.15) * uv_k * (0.7 + 0.3 * std::max(0.0, n.z())) + Vec3(0.07, 0.05, 0.14) * uv_lip +
                     Vec3(0.05, 0.035, 0.11) * glare;
            }
            const double vig = 1.0 - 0.22 * ((u - rig.cx) * (u - rig.cx) + (v - rig.cy) * (v - rig.cy)) / corner2;
            const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(rig.width) + static_cast<std::size_t>(u);
            for (int ch = 0; ch < 3; ++ch) {
                out.vis_bg[3 * i + static_cast<std::size_t>(ch)] = to_u8(255.0 * vig * rgb[ch]);
                out.uv_bg[3 * i + static_cast<std::size_t>(ch)] = to_u8(255.0 * vig * uv[ch]);
            }
            out.surface_z[i] = static_cast<float>(t);
        }
    }
    blur3x3_rgb(out.vis_bg.data(), out.vis_bg_blur.data(), rig.width, rig.height);
    blur3x3_rgb(out.uv_bg.data(), out.uv_bg_blur.data(), rig.width, rig.height);
    const std::size_t n_bytes = out.vis_bg.size();
    std::copy(out.vis_bg.begin(), out.vis_bg.begin() + static_cast<std::ptrdiff_t>(n_bytes), out.vis_work.begin());
    std::copy(out.uv_bg.begin(), out.uv_bg.end(), out.uv_work.begin());
    out.vis_dirty_count = 0;
    out.uv_dirty_count = 0;
}

} // namespace sb::sim::render
