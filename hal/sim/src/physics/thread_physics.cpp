// See thread_physics.hpp for the model in short. Per substep:
//   1. predict: gravity, damping, speed clamp; node 0 follows the anchor;
//   2. bending: one direct solve of the (constant) pentadiagonal system;
//   3. stretch + wound pin: one direct tridiagonal solve along the chain;
//      its multipliers give the tensions either side of the wound;
//   4. self contact (segment-segment capsules from the Verlet pair list);
//   5. surfaces (pad box and table) with Coulomb friction;
//   6. velocities from positions; the wound slips if the tension jump
//      exceeds the holding force.
// Contacts come last so that non-penetration is what each substep ends on;
// the stretch error they leave is removed by the next substep's solve.
#include "suturebox/sim/thread_physics.hpp"

#include <algorithm>
#include <cmath>

#include "suturebox/sim/random.hpp"

namespace sb::sim {

namespace {

bool finite3(const Eigen::Vector3d& p) noexcept { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

// Closest points of segments p0-p1 and q0-q1 (Ericson, Real-Time Collision
// Detection, 5.1.9), parameters s, t in [0, 1]. Returns squared distance.
double segment_closest(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                       const Eigen::Vector3d& q1, double& s, double& t) noexcept {
    const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
    const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
    constexpr double eps = 1e-18;
    if (a <= eps && e <= eps) {
        s = t = 0.0;
        return r.squaredNorm();
    }
    if (a <= eps) {
        s = 0.0;
        t = std::clamp(f / e, 0.0, 1.0);
    } else {
        const double c = d1.dot(r);
        if (e <= eps) {
            t = 0.0;
            s = std::clamp(-c / a, 0.0, 1.0);
        } else {
            const double b = d1.dot(d2);
            const double denom = a * e - b * b;
            s = denom > eps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
            t = (b * s + f) / e;
            if (t < 0.0) {
                t = 0.0;
                s = std::clamp(-c / a, 0.0, 1.0);
            } else if (t > 1.0) {
                t = 1.0;
                s = std::clamp((b - c) / a, 0.0, 1.0);
            }
        }
    }
    return (p0 + s * d1 - (q0 + t * d2)).squaredNorm();
}

// Grid cell -> bucket. Unsigned arithmetic: wrap-around is defined.
std::uint32_t cell_bucket(std::int64_t ix, std::int64_t iy, std::int64_t iz, std::uint32_t mask) noexcept {
    const auto ux = static_cast<std::uint32_t>(ix), uy = static_cast<std::uint32_t>(iy), uz = static_cast<std::uint32_t>(iz);
    return ((ux * 73856093u) ^ (uy * 19349663u) ^ (uz * 83492791u)) & mask;
}

} // namespace

// ---------------------------------------------------------------- set-up

Status ThreadPhysics::configure(const ThreadParams& p, const Phantom& ph) noexcept {
    ready_ = false;
    configured_ = false;
    const auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
    if (!in(p.length_mm, 100.0, 400.0)) return fail(Errc::invalid_argument, "thread length outside 100..400 mm");
    if (!in(p.diameter_mm, 0.35, 0.40)) return fail(Errc::invalid_argument, "thread diameter outside 0.35..0.40 mm");
    if (!in(p.spacing_mm, 0.05, 1.0)) return fail(Errc::invalid_argument, "node spacing outside 0.05..1 mm");
    if (!in(p.density_g_mm3, 1e-5, 1e-1)) return fail(Errc::invalid_argument, "density out of range");
    if (!in(p.stretch_stiffness, 1e3, 1e12)) return fail(Errc::invalid_argument, "stretch stiffness out of range");
    if (!in(p.bending_stiffness, 0.0, 1e9)) return fail(Errc::invalid_argument, "bending stiffness out of range");
    if (!in(p.surface_friction_static, 0.0, 10.0) || !in(p.surface_friction_kinetic, 0.0, p.surface_friction_static))
        return fail(Errc::invalid_argument, "surface friction: need 0 <= kinetic <= static");
    if (!in(p.self_friction_static, 0.0, 10.0) || !in(p.self_friction_kinetic, 0.0, p.self_friction_static))
        return fail(Errc::invalid_argument, "self friction: need 0 <= kinetic <= static");
    if (!in(p.damping_per_s, 0.0, 1e3)) return fail(Errc::invalid_argument, "damping out of range");
    if (!in(p.substep_s, 1e-5, 2e-3)) return fail(Errc::invalid_argument, "substep outside 1e-5..2e-3 s");
    if (!in(p.wound_static_force, 0.0, 1e12) || !in(p.wound_kinetic_force, 0.0, p.wound_static_force))
        return fail(Errc::invalid_argument, "wound forces: need 0 <= kinetic <= static");
    if (!(ph.size_x > 0.0 && ph.size_y > 0.0 && ph.thickness >= 0.0 && std::isfinite(ph.yaw)))
        return fail(Errc::invalid_argument, "phantom box degenerate");
    if (p.wound_enabled && (std::abs(ph.wound_local.x()) >= 0.5 * ph.size_x || std::abs(ph.wound_local.y()) >= 0.5 * ph.size_y))
        return fail(Errc::invalid_argument, "wound outside the pad top");

    const auto segments = static_cast<std::size_t>(std::ceil(p.length_mm / p.spacing_mm - 1e-9));
    if (segments + 1 > kThreadMaxNodes) return fail(Errc::capacity_exceeded, "length/spacing needs more than kThreadMaxNodes nodes");

    params_ = p;
    phantom_ = ph;
    n_ = segments + 1;
    seg_len_ = p.length_mm / static_cast<double>(segments);
    radius_ = 0.5 * p.diameter_mm;
    const double area = M_PI * radius_ * radius_;
    node_mass_ = p.density_g_mm3 * area * seg_len_;
    inv_mass_ = 1.0 / node_mass_;
    h_ = p.substep_s;
    cos_yaw_ = std::cos(ph.yaw);
    sin_yaw_ = std::sin(ph.yaw);
    // Why the clamp: a node moving at most 0.4 diameters per substep cannot
    // pass through another segment between two contact checks (relative
    // motion < 0.8 d < d). It only binds for fast free fall (> ~150 mm/s at
    // 1 ms substeps), never for the gripper's speeds.
    v_max_ = 0.4 * p.diameter_mm / h_;
    // Verlet margin: small enough that neighbours i, i+2 along a straight
    // chain (distance = one segment) are not candidates at ~1 mm spacing,
    // as large as that allows (0.40 mm at 0.8 mm; it was 0.26): a thread
    // pulled through the wound slides along itself, and every half margin
    // it slides costs a rebuild.
    margin_ = std::clamp(0.98 * seg_len_ - p.diameter_mm, 0.05, 0.45);
    // Two segments can touch only if their midpoints are within
    // (segment + diameter); stretch is < 1%, so 1.05 segments is safe. Twice
    // that, so the 2x2x2 query block of rebuild_pairs covers the reach.
    cell_ = 2.0 * (1.05 * seg_len_ + p.diameter_mm + margin_);
    // Segments i and i+m with (m-1) segments between them are at least
    // (m-1)*spacing apart along the thread; skip those that cannot touch
    // without folding back within a diameter.
    self_skip_ = std::max<std::size_t>(2, static_cast<std::size_t>(std::ceil((p.diameter_mm + margin_) / seg_len_)) + 1);
    if (p.bending_stiffness > 0.0) {
        // Discrete Laplacian C = x[i-1] - 2x[i] + x[i+1], |C| ~ L*theta, energy
        // EI/(2L) theta^2 = |C|^2/(2 alpha) -> alpha = L^3/EI.
        bend_alpha_tilde_ = seg_len_ * seg_len_ * seg_len_ / p.bending_stiffness / (h_ * h_);
    } else {
        bend_alpha_tilde_ = 0.0;
    }
    // The centre line is pinned one radius above the skin at the wound, the
    // height at which it lies on the pad: so the pin and the pad contact
    // agree and the thread lies on the skin right up to the hole.
    wound_ = ph.wound_world() + Eigen::Vector3d(0.0, 0.0, radius_);
    configured_ = true;
    return {};
}

Status ThreadPhysics::reset(std::span<const Eigen::Vector3d> poly, const ThreadResetOptions& opt) noexcept {
    if (!configured_) return fail(Errc::not_ready, "thread physics not configured");
    ready_ = false;
    if (poly.size() < 2) return fail(Errc::invalid_argument, "polyline needs at least two points");
    for (const auto& q : poly)
        if (!finite3(q)) return fail(Errc::invalid_argument, "polyline has a non-finite point");
    if (!finite3(opt.initial_velocity)) return fail(Errc::invalid_argument, "initial velocity not finite");

    // Walk the polyline placing each node exactly one segment (chord) from the previous one.
    x_[0] = poly[0];
    std::size_t seg = 0;             // polyline segment the cursor is on
    Eigen::Vector3d cursor = poly[0]; // cursor point on that segment
    const double L = seg_len_;
    for (std::size_t i = 1; i < n_; ++i) {
        const Eigen::Vector3d& p = x_[i - 1];
        bool found = false;
        while (seg + 1 < poly.size()) { // bounded: seg only increases
            const Eigen::Vector3d e = poly[seg + 1] - cursor;
            const Eigen::Vector3d d = cursor - p;
            const double ee = e.squaredNorm();
            if (ee > 1e-18) {
                // |d + tau e| = L, the far root (|d| <= L holds: the cursor is
                // where the previous node was placed or a vertex inside the sphere).
                const double de = d.dot(e);
                const double disc = de * de - ee * (d.squaredNorm() - L * L);
                if (disc >= 0.0) {
                    const double tau = (-de + std::sqrt(disc)) / ee;
                    if (tau >= 0.0 && tau <= 1.0) {
                        cursor = cursor + tau * e;
                        x_[i] = cursor;
                        found = true;
                        break;
                    }
                }
            }
            ++seg;
            cursor = poly[seg];
        }
        if (!found) return fail(Errc::invalid_argument, "polyline too short for the thread");
    }

    // Nothing may start deep inside the pad or the table.
    for (std::size_t i = 0; i < n_; ++i) {
        const Eigen::Vector3d& q = x_[i];
        const double ground = phantom_.surface_height(q.head<2>());
        if (q.z() < -1.0 || (phantom_.contains_xy(q.head<2>()) && q.z() < ground - 1.0))
            return fail(Errc::invalid_argument, "polyline runs more than 1 mm inside the pad or the table");
    }

    wound_engaged_ = params_.wound_enabled;
    wound_sliding_ = false;
    if (wound_engaged_) {
        double s = opt.wound_coordinate;
        if (s < 0.0) {
            // The material point closest to the wound.
            double best = 1e300;
            for (std::size_t i = 0; i + 1 < n_; ++i) {
                const Eigen::Vector3d e = x_[i + 1] - x_[i];
                const double t = std::clamp((wound_ - x_[i]).dot(e) / e.squaredNorm(), 0.0, 1.0);
                const double d2 = (x_[i] + t * e - wound_).squaredNorm();
                if (d2 < best) {
                    best = d2;
                    s = (static_cast<double>(i) + t) * L;
                }
            }
        }
        if (!(s > 0.0 && s < params_.length_mm)) return fail(Errc::invalid_argument, "wound coordinate outside the thread");
        s_wound_ = s;
        if ((material_point(s) - wound_).norm() > 3.0)
            return fail(Errc::invalid_argument, "polyline does not pass within 3 mm of the wound");
    } else {
        s_wound_ = 0.0;
    }

    for (std::size_t i = 0; i < n_; ++i) {
        w_[i] = i == 0 ? 0.0 : inv_mass_;
        v_[i] = i == 0 ? Eigen::Vector3d::Zero() : opt.initial_velocity;
        x_prev_[i] = x_[i];
    }
    anchor_ = x_[0];
    time_ = 0.0;
    substeps_ = 0;
    tension_needle_ = tension_tail_ = tension_max_ = 0.0;
    pairs_valid_ = false;
    pair_count_ = 0;
    pairs_dropped_ = 0;
    rebuilds_ = 0;
    bending_wound_k_ = -2;
    ready_ = true;
    return {};
}

// ---------------------------------------------------------------- queries

double ThreadPhysics::polyline_length() const noexcept {
    double len = 0.0;
    for (std::size_t i = 0; i + 1 < n_; ++i) len += (x_[i + 1] - x_[i]).norm();
    return len;
}

Eigen::Vector3d ThreadPhysics::material_point(double s) const noexcept {
    if (n_ < 2) return Eigen::Vector3d::Zero();
    const double u = std::clamp(s / seg_len_, 0.0, static_cast<double>(n_ - 1));
    const auto k = std::min(static_cast<std::size_t>(u), n_ - 2);
    const double t = u - static_cast<double>(k);
    return (1.0 - t) * x_[k] + t * x_[k + 1];
}

std::uint64_t ThreadPhysics::state_hash() const noexcept {
    std::uint64_t hsh = kFnvOffset;
    const auto mix = [&hsh](double v) { hsh = fnv1a(hsh, &v, sizeof v); };
    for (std::size_t i = 0; i < n_; ++i)
        for (int c = 0; c < 3; ++c) {
            mix(x_[i][c]);
            mix(v_[i][c]);
        }
    mix(s_wound_);
    return hsh;
}

int ThreadPhysics::wound_segment() const noexcept {
    if (!wound_engaged_) return -1;
    const auto k = static_cast<std::size_t>(s_wound_ / seg_len_);
    return static_cast<int>(std::min(k, n_ - 2));
}

// ---------------------------------------------------------------- stepping

Status ThreadPhysics::step(double dt, const Eigen::Vector3d& anchor_target) noexcept {
    if (!ready_) return fail(Errc::not_ready, "thread physics not reset");
    if (!(dt > 0.0 && dt <= 1.0)) return fail(Errc::invalid_argument, "step dt outside (0, 1] s");
    if (!finite3(anchor_target)) return fail(Errc::invalid_argument, "anchor target not finite");
    // Whole substeps of at most substep_s: the count is bounded by 1 s / 1e-5 s.
    const auto count = static_cast<int>(std::ceil(dt / params_.substep_s - 1e-9));
    const double h_saved = h_;
    h_ = dt / count;
    const Eigen::Vector3d start = anchor_;
    for (int s = 1; s <= count; ++s) {
        const double f = static_cast<double>(s) / count;
        substep((1.0 - f) * start + f * anchor_target);
    }
    h_ = h_saved;
    anchor_ = anchor_target;
    time_ += dt;
    return {};
}

Status ThreadPhysics::settle(double duration_s) noexcept {
    if (!ready_) return fail(Errc::not_ready, "thread physics not reset");
    if (!(duration_s > 0.0 && duration_s <= 60.0)) return fail(Errc::invalid_argument, "settle duration outside (0, 60] s");
    const int frames = static_cast<int>(std::ceil(duration_s / 0.1 - 1e-9));
    for (int i = 0; i < frames; ++i) {
        const Status st = step(duration_s / frames, anchor_);
        if (!st) return st;
    }
    return {};
}

void ThreadPhysics::substep(const Eigen::Vector3d& anchor_pos) noexcept {
    const double h = h_;
    const double damp = std::exp(-params_.damping_per_s * h);
    const Eigen::Vector3d g_h(0.0, 0.0, -kGravity_mm_s2 * h);
    const double vmax2 = v_max_ * v_max_;
    for (std::size_t i = 0; i < n_; ++i) x_prev_[i] = x_[i];
    x_[0] = anchor_pos;
    for (std::size_t i = 1; i < n_; ++i) {
        Eigen::Vector3d v = damp * v_[i] + g_h;
        const double v2 = v.squaredNorm();
        if (v2 > vmax2) v *= v_max_ / std::sqrt(v2);
        x_[i] += h * v;
    }

    solve_bending();
    pre_slip_wound();
    // Two Newton steps: a single linearised projection per substep lets a
    // swinging chain's residual grow (the stretch runs away by tens of per
    // cent within a second); two keep it at ~1e-4 mm.
    // An iteration in which the wound slips is solved again before it moves
    // anything: its multipliers are those of an infeasible pin (the needle
    // side pulled taut against a wound that has not slipped yet), and a
    // step with that tension would throw the taut chain sideways.
    {
        int applied = 0;
        bool first = true;
        for (int it = 0; it < kStretchIterations + 2 && applied < kStretchIterations; ++it) {
            if (solve_stretch_and_wound(first, it < kStretchIterations + 1)) ++applied;
            first = false;
            if (stretch_rejected_) break;
            // Converged (at rest, typically after one): no second iteration.
            // (With a tolerance of 1e-4 L the rest case always took two.)
            if (applied > 0 && last_stretch_error_ < kStretchTolerance * seg_len_) break;
        }
    }
    // If even the shortest line-search step made the worst constraint error
    // grow, local Gauss-Seidel sweeps (which never overshoot) do the substep.
    if (stretch_rejected_) solve_stretch_gauss_seidel();

    // Verlet pair list: rebuilt only when some node moved more than half
    // the margin since the last build (pair distances change by at most
    // twice the largest displacement).
    // Relative to a common shift t (any t: a pair's distance changes by at
    // most |(dx_a - t) - (dx_b - t)|): the centre of the displacements'
    // bounding box, so a thread dragged as a whole costs fewer rebuilds.
    Eigen::Vector3d lo = x_[0] - x_ref_[0], hi = lo;
    for (std::size_t i = 1; i < n_; ++i) {
        const Eigen::Vector3d dd = x_[i] - x_ref_[i];
        lo = lo.cwiseMin(dd);
        hi = hi.cwiseMax(dd);
    }
    const Eigen::Vector3d shift = 0.5 * (lo + hi);
    double md2 = 0.0;
    for (std::size_t i = 0; i < n_; ++i) md2 = std::max(md2, (x_[i] - x_ref_[i] - shift).squaredNorm());
    if (!pairs_valid_ || 4.0 * md2 > margin_ * margin_) rebuild_pairs();
    solve_self_contact();
    solve_surfaces();
    // Once more: where the thread rests on itself on a surface, the surface
    // pass pushes the lower strand back up into the upper one.
    if (pair_count_ > 0) solve_self_contact();

    const double inv_h = 1.0 / h;
    for (std::size_t i = 0; i < n_; ++i) v_[i] = (x_[i] - x_prev_[i]) * inv_h;
    ++substeps_;
}

// ---------------------------------------------------------------- bending

void ThreadPhysics::factor_bending() noexcept {
    // Rows r = c - 1 for interior nodes c = 1..n-2; C_c = x[c-1] - 2 x[c] + x[c+1].
    // A = J W J^T + alpha~ I: A[r][r] = w[c-1] + 4 w[c] + w[c+1] + alpha~,
    // A[r][r+1] = -2 (w[c] + w[c+1]), A[r][r+2] = w[c+1]. Rows at the wound
    // (centres k, k+1) are inactive: the thread turns sharply where it goes
    // into the tissue, and a straightening moment there would fight the pin.
    const std::size_t m = n_ - 2;
    const int k = wound_segment();
    const double at = bend_alpha_tilde_ * (params_.substep_s * params_.substep_s) / (h_ * h_);
    bend_h_ = h_;
    for (std::size_t r = 0; r < m; ++r) {
        const auto c = static_cast<int>(r + 1);
        bactive_[r] = (k >= 0 && (c == k || c == k + 1)) ? 0 : 1;
    }
    for (std::size_t r = 0; r < m; ++r) {
        const std::size_t c = r + 1;
        double diag = bactive_[r] ? w_[c - 1] + 4.0 * w_[c] + w_[c + 1] + at : 1.0;
        if (diag <= 0.0) diag = 1.0; // only if a constraint has no free node
        const double e1 = (r + 1 < m && bactive_[r] && bactive_[r + 1]) ? -2.0 * (w_[c] + w_[c + 1]) : 0.0;
        const double e2 = (r + 2 < m && bactive_[r] && bactive_[r + 2]) ? w_[c + 1] : 0.0;
        // LDL^T with bandwidth 2 (A[r+1][r] = e1, A[r+2][r] = e2).
        double d = diag;
        if (r >= 1) d -= bl1_[r - 1] * bl1_[r - 1] * bd_[r - 1];
        if (r >= 2) d -= bl2_[r - 2] * bl2_[r - 2] * bd_[r - 2];
        bd_[r] = d;
        bdinv_[r] = 1.0 / d;
        // l1[r] = (A[r+1][r] - l2[r-1] D[r-1] l1[r-1]) / D[r]
        double a10 = e1;
        if (r >= 1) a10 -= bl2_[r - 1] * bd_[r - 1] * bl1_[r - 1];
        bl1_[r] = a10 / d;
        bl2_[r] = e2 / d;
    }
    bending_wound_k_ = k;
}

void ThreadPhysics::solve_bending() noexcept {
    if (n_ < 3 || params_.bending_stiffness <= 0.0) return;
    if (bending_wound_k_ != wound_segment() || h_ != bend_h_) factor_bending();
    const std::size_t m = n_ - 2;
    // Forward: L y = -C; then z = y / D; back: L^T lambda = z.
    for (std::size_t r = 0; r < m; ++r) {
        Eigen::Vector3d y = Eigen::Vector3d::Zero();
        if (bactive_[r]) y = -(x_[r] - 2.0 * x_[r + 1] + x_[r + 2]);
        if (r >= 1) y -= bl1_[r - 1] * blam_[r - 1];
        if (r >= 2) y -= bl2_[r - 2] * blam_[r - 2];
        blam_[r] = y;
    }
    for (std::size_t r = 0; r < m; ++r) blam_[r] *= bdinv_[r];
    for (std::size_t rr = m; rr-- > 0;) {
        if (rr + 1 < m) blam_[rr] -= bl1_[rr] * blam_[rr + 1];
        if (rr + 2 < m) blam_[rr] -= bl2_[rr] * blam_[rr + 2];
    }
    for (std::size_t r = 0; r < m; ++r) {
        if (!bactive_[r]) continue;
        const Eigen::Vector3d& l = blam_[r];
        x_[r] += w_[r] * l;
        x_[r + 1] -= 2.0 * w_[r + 1] * l;
        x_[r + 2] += w_[r + 2] * l;
    }
}

// ---------------------------------------------------------------- stretch and wound

bool ThreadPhysics::solve_stretch_and_wound(bool first, bool may_resolve) noexcept {
    // Constraint chain: segments 0..n-2, where segment k (the one holding the
    // wound) is split at the wound point W into A = (x_k, W) and
    // B = (W, x_k+1) with rest lengths s - k*L and (k+1)*L - s. W is a fixed
    // point (inverse mass 0), so the system decouples there by itself, and
    // the multipliers of A and B are the tensions either side of the wound.
    // The wound slips after the solve (update_wound), by the amount that
    // brings the tension jump back to the friction limit in this
    // linearisation. (Tried and dropped: s as a degree of freedom inside the
    // system, rigid or on a stick spring; a kinetic friction force on a
    // node-mass slider is ill-conditioned.)
    if (first) {
        wound_k_ = wound_segment();
        stretch_rejected_ = false;
    }
    if (stretch_rejected_) return false;
    const int k = wound_k_;
    const double L = seg_len_;
    const double h2 = h_ * h_;
    const double alpha_per_mm = 1.0 / params_.stretch_stiffness / h2; // alpha~ = rest/EA/h^2
    // A half shorter than a tenth of a segment is too nonlinear for one
    // Newton step (its direction swings with any sideways motion of its
    // node). Then that node itself is pinned, kinematically, at the wound
    // point minus/plus its rest length along the thread (tangent from the
    // substep start, so the pin is fixed within the substep): the
    // constraint becomes linear, and the node's zero inverse mass
    // decouples the system there just like W. (The threshold was L/3: a
    // pin moves its node kinematically along last substep's tangent, and
    // while the thread slides through, pinning a third of the time cost
    // more Newton error at the wound than the short half does.)
    std::size_t m = 0;
    constexpr std::size_t none = kThreadMaxNodes + 1;
    std::size_t row_needle = none, row_tail = none;
    pinned_node_ = -1;
    const double ra = k >= 0 ? s_wound_ - static_cast<double>(k) * L : 0.0;
    const double short_half = L / 10.0;
    const auto ku = static_cast<std::size_t>(std::max(k, 0));
    if (k >= 1 && ra < short_half) {
        const Eigen::Vector3d t = x_prev_[ku] - x_prev_[ku - 1];
        pinned_node_ = k;
        pin_pos_ = wound_ - ra * (t.norm() > 1e-12 ? Eigen::Vector3d(t / t.norm()) : Eigen::Vector3d::UnitX());
    } else if (k >= 0 && L - ra < short_half) {
        const std::size_t a = ku + 2 < n_ ? ku + 1 : ku;
        const Eigen::Vector3d t = x_prev_[a + 1] - x_prev_[a];
        pinned_node_ = k + 1;
        pin_pos_ = wound_ + (L - ra) * (t.norm() > 1e-12 ? Eigen::Vector3d(t / t.norm()) : Eigen::Vector3d::UnitX());
    }
    if (pinned_node_ >= 0) x_[static_cast<std::size_t>(pinned_node_)] = pin_pos_;
    for (std::size_t i = 0; i + 1 < n_; ++i) {
        if (static_cast<int>(i) == k && pinned_node_ < 0) {
            row_needle = m;
            sa_[m] = static_cast<int>(i);
            sb_[m] = -1;
            srest_[m] = ra;
            ++m;
            row_tail = m;
            sa_[m] = -1;
            sb_[m] = static_cast<int>(i + 1);
            srest_[m] = L - ra;
            ++m;
        } else {
            if (pinned_node_ >= 0 && static_cast<int>(i) + 1 == pinned_node_) row_needle = m;
            if (pinned_node_ >= 0 && static_cast<int>(i) == pinned_node_) row_tail = m;
            sa_[m] = static_cast<int>(i);
            sb_[m] = static_cast<int>(i + 1);
            srest_[m] = L;
            ++m;
        }
    }
    const auto P = [this](int id) -> const Eigen::Vector3d& { return id < 0 ? wound_ : x_[static_cast<std::size_t>(id)]; };
    const bool has_wound = k >= 0 && (row_needle != none || row_tail != none);
    const auto Wm = [this](int id) { return id < 0 || id == pinned_node_ ? 0.0 : w_[static_cast<std::size_t>(id)]; };

    double err_before = 0.0;
    for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Vector3d d = P(sb_[j]) - P(sa_[j]);
        const double len = d.norm();
        if (len > 1e-12) {
            sdir_[j] = d / len;
        } else {
            // A zero-length half at the wound: pull along the thread.
            const auto a = static_cast<std::size_t>(sa_[j] >= 0 ? sa_[j] : sb_[j] - 1);
            const Eigen::Vector3d e = x_[a + 1] - x_[a];
            sdir_[j] = e.norm() > 1e-12 ? Eigen::Vector3d(e / e.norm()) : Eigen::Vector3d::UnitX();
        }
        if (first) slam_[j] = 0.0;
        err_before = std::max(err_before, std::abs(len - srest_[j]));
        const double at = std::max(srest_[j], 0.0) * alpha_per_mm;
        sc_[j] = len - srest_[j] + at * slam_[j]; // XPBD: C + alpha~ lambda
        const double wa = Wm(sa_[j]), wb = Wm(sb_[j]);
        sdiag_[j] = wa + wb + at;
        // Coupling with the previous constraint through their shared point sa_[j].
        soff_[j] = j > 0 ? -wa * sdir_[j - 1].dot(sdir_[j]) : 0.0;
    }
    for (std::size_t j = 0; j < m; ++j) {
        if (sdiag_[j] < 1e-300) { // both ends kinematic: cannot act
            sdiag_[j] = 1.0;
            sc_[j] = 0.0;
            soff_[j] = 0.0;
        }
    }
    // Thomas algorithm on A dlambda = -C (A symmetric tridiagonal, soff_[j] = A[j][j-1]).
    double pivot_needle = 1.0;
    for (std::size_t j = 0; j < m; ++j) {
        double diag = sdiag_[j];
        double rhs = -sc_[j];
        if (j > 0) {
            diag -= soff_[j] * sl_[j - 1];
            rhs -= soff_[j] * sc_[j - 1];
        }
        const double upper = j + 1 < m ? soff_[j + 1] : 0.0;
        const double inv = 1.0 / diag; // one division per row: this loop is a serial chain
        sl_[j] = upper * inv;
        sc_[j] = rhs * inv;
        if (j == row_needle) pivot_needle = diag; // Schur complement of the needle block at W
    }
    for (std::size_t j = m - 1; j-- > 0;) sc_[j] -= sl_[j] * sc_[j + 1];

    // Tension demand (full step), for the read-out and the stick/slip decision.
    double tmax = 0.0, max_corr = 0.0;
    for (std::size_t j = 0; j < m; ++j) {
        tmax = std::max(tmax, -(slam_[j] + sc_[j]) / h2);
        const double prev = j > 0 ? std::abs(sc_[j - 1]) : 0.0;
        max_corr = std::max(max_corr, Wm(sa_[j]) * (std::abs(sc_[j]) + prev));
    }
    if (has_wound) {
        tension_needle_ = row_needle != none ? -(slam_[row_needle] + sc_[row_needle]) / h2 : 0.0;
        tension_tail_ = row_tail != none ? -(slam_[row_tail] + sc_[row_tail]) / h2 : 0.0;
    }
    tension_max_ = tmax;
    if (has_wound) {
        // Slip now, between this solve and its position update, so the next
        // iteration already solves with the new rest lengths (and the tension
        // it reports while slipping is the friction force, not a lag artefact).
        // Mobility of the jump: lengthening A by ds changes its multiplier by
        // ds * (A^-1)_AA, shortening B by -ds * (A^-1)_BB; W decouples the
        // blocks, so each is 1/pivot of that block's elimination towards W
        // (a backward sweep for the tail block, done only when it may slip).
        const double jump = tension_needle_ - tension_tail_;
        const double limit = wound_sliding_ ? params_.wound_kinetic_force : params_.wound_static_force;
        // Drawn out on the needle's side, the wound slips only through the
        // pre-slip, where the needle side is straight and as long as the
        // chord (a thread at the 5 mN holding force, 40x the weight of its
        // needle side, is straight; a needle side that is not cannot carry
        // the holding force). The multipliers said it here too, but on a
        // taut chain Newton's are those of a near-singular step: in the
        // trials they slipped the wound on a rejected step, the fallback
        // then drew the needle side out 15 mm longer than its material
        // with a 30 mm kink, and the wound slipped on while the arm stood
        // (a 94 mm tail ended at 18 mm). A tail pulled (the jump negative)
        // slips here as before.
        if (jump < -limit) {
            double pivot_tail = 1e300;
            if (row_tail != none) {
                pivot_tail = sdiag_[m - 1];
                for (std::size_t j = m - 1; j > row_tail; --j) pivot_tail = sdiag_[j - 1] - soff_[j] * soff_[j] / pivot_tail;
            }
            update_wound(jump, limit, (row_needle != none ? 1.0 / pivot_needle : 0.0) + 1.0 / pivot_tail);
            if (may_resolve && wound_engaged_ && wound_segment() == k) return false;
        } else if (std::abs(jump) < 0.95 * params_.wound_kinetic_force) {
            // (0.95: after a slip the jump sits at the kinetic limit; rounding must not flip it to stick.)
            wound_sliding_ = false;
        }
    }

    // Backtracking line search on the worst constraint error: Newton
    // overshoots sideways on a taut or crumpled chain (its transverse waves
    // cross many segments per substep), a shorter step of the same
    // direction does not.
    // Small corrections (the usual case at rest) have a negligible
    // second-order error (~ corr^2 / L): applied without the check.
    const bool small = max_corr < 0.02 * L;
    if (!small)
        for (std::size_t i = 0; i < n_; ++i) x_save_[i] = x_[i];
    double step = 1.0;
    bool accepted = false;
    for (int tries = 0; tries < kLineSearchTries; ++tries, step *= 0.5) {
        if (tries > 0)
            for (std::size_t i = 0; i < n_; ++i) x_[i] = x_save_[i];
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Vector3d dl = (step * sc_[j]) * sdir_[j];
            x_[static_cast<std::size_t>(std::max(sa_[j], 0))] -= Wm(sa_[j]) * dl; // W itself is not a node: weight 0
            x_[static_cast<std::size_t>(std::max(sb_[j], 0))] += Wm(sb_[j]) * dl;
        }
        if (small) {
            accepted = true;
            last_stretch_error_ = max_corr * max_corr / L;
            break;
        }
        double err_after = 0.0;
        for (std::size_t j = 0; j < m; ++j) err_after = std::max(err_after, std::abs((P(sb_[j]) - P(sa_[j])).norm() - srest_[j]));
        // The floor: under tension the compliance stretch itself (EA finite)
        // is the error neither step can remove.
        if (err_after <= std::max(err_before, 1e-3 * L)) {
            accepted = true;
            last_stretch_error_ = err_after;
            break;
        }
    }
    if (accepted) {
        for (std::size_t j = 0; j < m; ++j) slam_[j] += step * sc_[j];
    } else {
        for (std::size_t i = 0; i < n_; ++i) x_[i] = x_save_[i];
        stretch_rejected_ = true;
    }
    return accepted;
}

void ThreadPhysics::solve_stretch_gauss_seidel() noexcept {
    // Plain PBD distance projections, forward then backward, the wound
    // halves against the fixed wound point (s held this substep).
    const int k = wound_segment();
    const double L = seg_len_;
    const double ra = k >= 0 ? s_wound_ - static_cast<double>(k) * L : 0.0;
    const auto project = [this](Eigen::Vector3d& a, double wa, Eigen::Vector3d& b, double wb, double rest) {
        const double ws = wa + wb;
        if (ws <= 0.0) return;
        const Eigen::Vector3d d = b - a;
        const double len = d.norm();
        if (len < 1e-12) return;
        const Eigen::Vector3d corr = ((len - rest) / (len * ws)) * d;
        a += wa * corr;
        b -= wb * corr;
    };
    Eigen::Vector3d wfix = wound_;
    const auto seg = [&](std::size_t i) {
        if (static_cast<int>(i) == k) {
            project(x_[i], w_[i], wfix, 0.0, ra);
            project(wfix, 0.0, x_[i + 1], w_[i + 1], L - ra);
        } else {
            project(x_[i], w_[i], x_[i + 1], w_[i + 1], L);
        }
    };
    for (int sweep = 0; sweep < kGaussSeidelSweeps; ++sweep) {
        for (std::size_t i = 0; i + 1 < n_; ++i) seg(i);
        for (std::size_t i = n_ - 1; i-- > 0;) seg(i);
    }
    ++gs_fallbacks_;
}

void ThreadPhysics::pre_slip_wound() noexcept {
    // A taut needle side is handled here, before the stretch solve, not by
    // Newton: a thread at the 5 mN holding force (~40x the weight of its
    // needle side) is straight, and a nearly straight chain is a nearly
    // singular problem for Newton (its constraint directions carry no
    // lateral correction). Seen in the trials: every line search failed,
    // the Gauss-Seidel fallback drew the needle side out 7-17% longer than
    // its material with 15-30 mm kinks in the air, and the wound slipped on
    // a rejected step's multipliers (a 94 mm tail ended at 18 mm while the
    // arm stood).
    //  * Feasibility: the needle side (rest length s) cannot span the
    //    straight distance d from the anchor to the wound unless it
    //    stretches, and below the holding force it stretches by at most
    //    s * F_static / EA. Beyond that the arm (far stronger than the
    //    holding force) draws thread through: the wound slips,
    //    kinematically, to s = d + slack.
    //  * Taut (d within 1.5 slack of s, slipping or not): the needle side
    //    lies on the chord from the anchor to the wound, at its material
    //    coordinates, its slack s - d as a shallow sag across the chord
    //    (a parabola; the slack, at least 0.02 segment or 1.07e-3 d, is a
    //    sag of 2% of the chord, the most the trials' 4 mm straightness
    //    allows at half of it; a perfectly straight chain could not carry
    //    its weight once the arm stands), at rest (its momentum is a few
    //    micrograms at the arm's speed).
    if (!wound_engaged_) return;
    const double d = (x_[0] - wound_).norm();
    const double slack = std::max(0.02 * seg_len_, 1.07e-3 * d);
    const double reach = s_wound_ * (1.0 + params_.wound_static_force / params_.stretch_stiffness);
    if (d > reach) {
        wound_sliding_ = true;
        s_wound_ = d + slack;
        if (s_wound_ >= params_.length_mm) {
            s_wound_ = params_.length_mm;
            wound_engaged_ = false;
            wound_sliding_ = false;
            return;
        }
    } else if (d < s_wound_ - 1.5 * slack || d < 1e-6) {
        return; // slack: Newton's (well-conditioned) problem
    }
    const int k = wound_segment();
    const Eigen::Vector3d chord = wound_ - x_[0];
    const Eigen::Vector3d u = chord / d;
    Eigen::Vector3d down = -Eigen::Vector3d::UnitZ() + u.z() * u; // gravity across the chord
    if (down.norm() < 0.05) down = u.cross(Eigen::Vector3d::UnitX()); // a vertical chord: any side
    down.normalize();
    const double sag = std::sqrt(3.0 * d * std::max(s_wound_ - d, 0.0) / 8.0); // a parabola of arc length s
    for (int i = 1; i <= k; ++i) {
        const auto iu = static_cast<std::size_t>(i);
        const double f = static_cast<double>(i) * seg_len_ / s_wound_;
        x_[iu] = x_[0] + f * chord + (4.0 * sag * f * (1.0 - f)) * down;
        x_prev_[iu] = x_[iu];
    }
}

void ThreadPhysics::update_wound(double jump, double limit, double gain) noexcept {
    // Coulomb slider in position form: the material that slips is what
    // brings the tension jump back to the friction limit in the linearised
    // chain, ds = excess * h^2 / gain, applied to the next substep's pin.
    // At most a quarter segment per substep (200 mm/s at 1 ms), because the
    // linearisation only holds for small changes.
    wound_sliding_ = true;
    const double excess = std::abs(jump) - limit;
    const double ds = std::copysign(std::min(excess * h_ * h_ / gain, 0.25 * seg_len_), jump);
    // Needle side taut -> material moves to the needle side (s grows, the tail shortens).
    s_wound_ = std::max(s_wound_ + ds, 0.0);
    if (s_wound_ >= params_.length_mm) {
        // The tail end has been pulled through: the thread is free.
        s_wound_ = params_.length_mm;
        wound_engaged_ = false;
        wound_sliding_ = false;
    }
}

// ---------------------------------------------------------------- self contact

void ThreadPhysics::rebuild_pairs() noexcept {
    ++rebuilds_;
    pairs_valid_ = true;
    for (std::size_t i = 0; i < n_; ++i) x_ref_[i] = x_[i];
    pair_count_ = 0;
    const std::size_t segs = n_ - 1;
    const double inv_cell = 1.0 / cell_;
    constexpr std::uint32_t mask = kBuckets - 1;
    const auto cell_of = [&](const Eigen::Vector3d& p, std::int64_t& cx, std::int64_t& cy, std::int64_t& cz) {
        cx = static_cast<std::int64_t>(std::floor(p.x() * inv_cell));
        cy = static_cast<std::int64_t>(std::floor(p.y() * inv_cell));
        cz = static_cast<std::int64_t>(std::floor(p.z() * inv_cell));
    };
    // Counting sort of segment midpoints into buckets: order within a
    // bucket is by segment index, so the pair order is deterministic.
    std::fill(bucket_start_.begin(), bucket_start_.end(), 0u);
    for (std::size_t s = 0; s < segs; ++s) {
        const Eigen::Vector3d mid = 0.5 * (x_[s] + x_[s + 1]);
        mids_[s] = mid;
        std::int64_t cx, cy, cz;
        cell_of(mid, cx, cy, cz);
        cells_[s] = {cx, cy, cz};
        const std::uint32_t b = cell_bucket(cx, cy, cz, mask);
        seg_bucket_[s] = static_cast<std::uint16_t>(b);
        ++bucket_start_[b + 1];
    }
    for (std::size_t b = 0; b < kBuckets; ++b) bucket_start_[b + 1] += bucket_start_[b];
    {
        std::array<std::uint32_t, kBuckets> fill{};
        for (std::size_t s = 0; s < segs; ++s) {
            const std::uint32_t b = seg_bucket_[s];
            bucket_items_[bucket_start_[b] + fill[b]++] = static_cast<std::uint16_t>(s);
        }
    }
    const double reach = params_.diameter_mm + margin_;
    // Midpoints further apart than a segment plus the reach cannot touch:
    // a cheap test before the closest-point computation.
    const double mid_reach = 1.05 * seg_len_ + reach;
    // The cell is at least 2 * mid_reach wide, so everything within reach of a
    // midpoint lies in the 2x2x2 block of cells on the midpoint's side of
    // its own cell in each axis: 8 lookups instead of 27.
    for (std::size_t s = 0; s < segs; ++s) {
        const auto& c = cells_[s];
        std::array<int, 3> side{};
        for (int a = 0; a < 3; ++a) {
            const double u = mids_[s][a] * inv_cell - static_cast<double>(c[static_cast<std::size_t>(a)]);
            side[static_cast<std::size_t>(a)] = u < 0.5 ? -1 : 1;
        }
        for (int cx8 = 0; cx8 < 2; ++cx8)
            for (int cy8 = 0; cy8 < 2; ++cy8)
                for (int cz8 = 0; cz8 < 2; ++cz8) {
                    const std::array<std::int64_t, 3> q{c[0] + cx8 * side[0], c[1] + cy8 * side[1], c[2] + cz8 * side[2]};
                    const std::uint32_t bq = cell_bucket(q[0], q[1], q[2], mask);
                    for (std::uint32_t it = bucket_start_[bq]; it < bucket_start_[bq + 1]; ++it) {
                        const std::size_t o = bucket_items_[it];
                        if (o < s + self_skip_) continue; // each pair once, chain neighbours skipped
                        // Only segments really in cell q: a bucket shared by two
                        // cells would otherwise yield a pair twice.
                        if (cells_[o] != q) continue;
                        if ((mids_[o] - mids_[s]).squaredNorm() >= mid_reach * mid_reach) continue;
                        double a, b;
                        const double d2 = segment_closest(x_[s], x_[s + 1], x_[o], x_[o + 1], a, b);
                        if (d2 >= reach * reach) continue;
                        if (pair_count_ == kThreadMaxContactPairs) {
                            ++pairs_dropped_;
                            continue;
                        }
                        pairs_[pair_count_++] = Pair{static_cast<std::uint16_t>(s), static_cast<std::uint16_t>(o)};
                    }
                }
    }
    // Bucket order depends on the hash, not on addresses; sorting makes the
    // solve order simply (i, j) lexicographic.
    std::sort(pairs_.begin(), pairs_.begin() + static_cast<std::ptrdiff_t>(pair_count_),
              [](const Pair& l, const Pair& r) { return l.i != r.i ? l.i < r.i : l.j < r.j; });
}

void ThreadPhysics::solve_self_contact() noexcept {
    const double D = params_.diameter_mm;
    const double mu_s = params_.self_friction_static, mu_k = params_.self_friction_kinetic;
    // Both sides of the thread leave the single wound point, so the
    // segments next to it meet there by construction; contact between them
    // would fight the pin every substep and pump energy into the chain.
    const int k = wound_segment();
    const auto near_wound = [k](std::size_t s) { return k >= 0 && std::abs(static_cast<int>(s) - k) <= 2; };
    for (std::size_t p = 0; p < pair_count_; ++p) {
        const std::size_t i = pairs_[p].i, j = pairs_[p].j;
        if (near_wound(i) && near_wound(j)) continue;
        double s, t;
        const double d2 = segment_closest(x_[i], x_[i + 1], x_[j], x_[j + 1], s, t);
        if (d2 >= D * D) continue;
        const Eigen::Vector3d pa = (1.0 - s) * x_[i] + s * x_[i + 1];
        const Eigen::Vector3d pb = (1.0 - t) * x_[j] + t * x_[j + 1];
        const double dist = std::sqrt(d2);
        Eigen::Vector3d nrm;
        if (dist > 1e-9) {
            nrm = (pa - pb) / dist;
        } else {
            // Centre lines touch exactly: separate along the common normal,
            // using where the points were at the substep start to pick the side.
            nrm = (x_[i + 1] - x_[i]).cross(x_[j + 1] - x_[j]);
            const double nn = nrm.norm();
            nrm = nn > 1e-12 ? Eigen::Vector3d(nrm / nn) : Eigen::Vector3d::UnitZ();
            const Eigen::Vector3d prev = (1.0 - s) * x_prev_[i] + s * x_prev_[i + 1] - (1.0 - t) * x_prev_[j] - t * x_prev_[j + 1];
            if (prev.dot(nrm) < 0.0) nrm = -nrm;
        }
        const double wi = (1.0 - s) * (1.0 - s) * w_[i], wi1 = s * s * w_[i + 1];
        const double wj = (1.0 - t) * (1.0 - t) * w_[j], wj1 = t * t * w_[j + 1];
        const double wsum = wi + wi1 + wj + wj1;
        if (wsum <= 0.0) continue;
        const double depth = D - dist;
        const double lam = depth / wsum;
        x_[i] += (w_[i] * (1.0 - s) * lam) * nrm;
        x_[i + 1] += (w_[i + 1] * s * lam) * nrm;
        x_[j] -= (w_[j] * (1.0 - t) * lam) * nrm;
        x_[j + 1] -= (w_[j + 1] * t * lam) * nrm;
        // Friction on the relative tangential motion of the contact points
        // over this substep (position-based Coulomb: stick below mu_s*depth).
        const Eigen::Vector3d rel = ((1.0 - s) * (x_[i] - x_prev_[i]) + s * (x_[i + 1] - x_prev_[i + 1])) -
                                    ((1.0 - t) * (x_[j] - x_prev_[j]) + t * (x_[j + 1] - x_prev_[j + 1]));
        const Eigen::Vector3d tan = rel - rel.dot(nrm) * nrm;
        const double tl = tan.norm();
        if (tl <= 1e-15) continue;
        const double scale = tl < mu_s * depth ? 1.0 : std::min(1.0, mu_k * depth / tl);
        const double fl = scale / wsum;
        x_[i] -= (w_[i] * (1.0 - s) * fl) * tan;
        x_[i + 1] -= (w_[i + 1] * s * fl) * tan;
        x_[j] += (w_[j] * (1.0 - t) * fl) * tan;
        x_[j + 1] += (w_[j + 1] * t * fl) * tan;
    }
}

// ---------------------------------------------------------------- surfaces

void ThreadPhysics::contact_response(std::size_t i, std::size_t j, double b, const Eigen::Vector3d& n, double depth,
                                     double mu_s, double mu_k) noexcept {
    const double wi = (1.0 - b) * (1.0 - b) * w_[i], wj = b * b * w_[j];
    const double wsum = wi + wj;
    if (wsum <= 0.0) return;
    const double lam = depth / wsum;
    x_[i] += (w_[i] * (1.0 - b) * lam) * n;
    if (b > 0.0) x_[j] += (w_[j] * b * lam) * n;
    const Eigen::Vector3d disp = (1.0 - b) * (x_[i] - x_prev_[i]) + b * (x_[j] - x_prev_[j]);
    const Eigen::Vector3d tan = disp - disp.dot(n) * n;
    const double tl = tan.norm();
    if (tl <= 1e-15) return;
    const double scale = tl < mu_s * depth ? 1.0 : std::min(1.0, mu_k * depth / tl);
    const double fl = scale / wsum;
    x_[i] -= (w_[i] * (1.0 - b) * fl) * tan;
    if (b > 0.0) x_[j] -= (w_[j] * b * fl) * tan;
}

void ThreadPhysics::solve_surfaces() noexcept {
    // The pad is a solid box on the table: a sphere of the thread's radius
    // around a node (or a segment midpoint, so a segment bridging the edge
    // cannot cut through it) is pushed out of the box inflated by the
    // radius along the least-penetration face: the top, or one of the four
    // side walls, so the thread drapes over the edge and hangs down the wall.
    const double r = radius_;
    const double ax = 0.5 * phantom_.size_x + r, ay = 0.5 * phantom_.size_y + r, top = phantom_.thickness + r;
    const double mu_s = params_.surface_friction_static, mu_k = params_.surface_friction_kinetic;
    const Eigen::Vector2d& c = phantom_.centre;
    const double cs = cos_yaw_, sn = sin_yaw_;
    const auto one = [&](std::size_t i, std::size_t j, double b) {
        const Eigen::Vector3d p = (1.0 - b) * x_[i] + b * x_[j];
        {
            const double dx = p.x() - c.x(), dy = p.y() - c.y();
            const double lx = cs * dx + sn * dy, ly = -sn * dx + cs * dy;
            if (p.z() < top && std::abs(lx) < ax && std::abs(ly) < ay) {
                const double pt = top - p.z(), px = ax - std::abs(lx), py = ay - std::abs(ly);
                if (pt <= px && pt <= py) {
                    contact_response(i, j, b, Eigen::Vector3d::UnitZ(), pt, mu_s, mu_k);
                } else if (px <= py) {
                    const double sg = lx >= 0.0 ? 1.0 : -1.0;
                    contact_response(i, j, b, Eigen::Vector3d(sg * cs, sg * sn, 0.0), px, mu_s, mu_k);
                } else {
                    const double sg = ly >= 0.0 ? 1.0 : -1.0;
                    contact_response(i, j, b, Eigen::Vector3d(-sg * sn, sg * cs, 0.0), py, mu_s, mu_k);
                }
                return;
            }
        }
        if (p.z() < r) contact_response(i, j, b, Eigen::Vector3d::UnitZ(), r - p.z(), mu_s, mu_k);
    };
    for (std::size_t i = 1; i < n_; ++i) one(i, i, 0.0);
    // Midpoints matter only where a segment bridges the pad's edge (its
    // nodes over different surfaces); on one plane they cannot be deeper
    // than both nodes.
    std::uint8_t prev_over = 2;
    for (std::size_t i = 0; i < n_; ++i) {
        const double dx = x_[i].x() - c.x(), dy = x_[i].y() - c.y();
        const std::uint8_t over = (std::abs(cs * dx + sn * dy) < ax && std::abs(-sn * dx + cs * dy) < ay) ? 1 : 0;
        if (i > 0 && over != prev_over) one(i - 1, i, 0.5);
        prev_over = over;
    }
}

} // namespace sb::sim
