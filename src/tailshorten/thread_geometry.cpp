#include "suturebox/tailshorten/thread_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sb::tail {

void sample_model(const recon::ThreadCurve3d& curve, const Eigen::Isometry3d& T_world_camera,
                  ModelSamples& out) noexcept {
    out.finite = false;
    out.length = 0.0;
    if (!curve.valid()) return;
    const double u0 = curve.u_min(), u1 = curve.u_max();
    const Eigen::Vector3d a = T_world_camera * curve.point(u0), b = T_world_camera * curve.point(u1);
    const bool reversed = b.z() > a.z(); // the needle end is the higher one
    bool finite = true;
    for (int i = 0; i < kModelSamples; ++i) {
        const double f = static_cast<double>(i) / (kModelSamples - 1);
        const double u = reversed ? u1 + (u0 - u1) * f : u0 + (u1 - u0) * f;
        const auto k = static_cast<std::size_t>(i);
        out.point[k] = T_world_camera * curve.point(u);
        finite = finite && out.point[k].allFinite();
        out.arc[k] = k == 0 ? 0.0 : out.arc[k - 1] + (out.point[k] - out.point[k - 1]).norm();
    }
    out.finite = finite;
    out.length = out.arc[kModelSamples - 1];
}

namespace {

/// Largest distance of samples first..last from the chord between them.
double chord_deviation(const ModelSamples& m, int first, int last) noexcept {
    const Eigen::Vector3d a = m.point[static_cast<std::size_t>(first)];
    const Eigen::Vector3d d = m.point[static_cast<std::size_t>(last)] - a;
    const double len = d.norm();
    if (len < 1e-9) return 0.0;
    const Eigen::Vector3d u = d / len;
    double worst = 0.0;
    for (int j = first + 1; j < last; ++j) {
        const Eigen::Vector3d v = m.point[static_cast<std::size_t>(j)] - a;
        worst = std::max(worst, (v - v.dot(u) * u).norm());
    }
    return worst;
}

} // namespace

WoundFix localize_wound(const ModelSamples& m, const LocalizeParams& p) noexcept {
    WoundFix fix;
    if (!m.finite || m.length <= 0.0) {
        fix.why = "the model is not finite";
        return fix;
    }
    // Candidates: every sample k whose chord from the needle end all the
    // samples before it stay close to (a straight stretch 0..k), at least
    // min_taut_mm along. The wound is the candidate where the thread turns
    // most sharply: the angle between the stretch (needle -> k) and the
    // thread's direction over angle_window_mm past k.
    int best = -1;
    double best_angle = -1.0;
    Eigen::Vector3d best_slack = Eigen::Vector3d::Zero();
    const char* why = "no straight stretch from the needle end as long as a taut needle side";
    for (int k = 2; k < kModelSamples - 1; ++k) {
        if (chord_deviation(m, 0, k) > p.straight_tolerance_mm) break;
        const auto ku = static_cast<std::size_t>(k);
        if (m.arc[ku] < p.min_taut_mm) continue;
        const Eigen::Vector3d taut = m.point[0] - m.point[ku];
        if (taut.norm() < 1e-9) continue;
        const Eigen::Vector3d up = taut.normalized();
        if (up.z() < p.min_rise) {
            why = "the straight stretch does not rise from its end towards the needle";
            continue;
        }
        int w = k;
        while (w + 1 < kModelSamples && m.arc[static_cast<std::size_t>(w)] - m.arc[ku] < p.angle_window_mm) ++w;
        const Eigen::Vector3d slack = m.point[static_cast<std::size_t>(w)] - m.point[ku];
        if (w == k || slack.norm() < 1e-6) continue;
        const double angle = std::acos(std::clamp((-up).dot(slack.normalized()), -1.0, 1.0));
        if (angle > best_angle) {
            best_angle = angle;
            best = k;
            best_slack = slack.normalized();
        }
    }
    if (best < 0) {
        fix.why = why;
        return fix;
    }
    const auto ku = static_cast<std::size_t>(best);
    fix.index = best;
    fix.wound = m.point[ku];
    fix.taut_mm = m.arc[ku];
    fix.tail_mm = m.length - m.arc[ku];
    fix.taut_direction = (m.point[0] - m.point[ku]).normalized();
    fix.angle_rad = best_angle;
    // The model rounds the corner at the wound (the spline is smooth), and
    // the sharpest turn seen this way lies past it, on the tail: on an
    // exact 60 mm tail the sample was 1.5 mm along it and the tail measured
    // 58.5 mm (the trials' tails ended 1.5 mm longer than measured). The
    // corner is where the needle side's line and the slack side's meet:
    // the point of the needle side's line nearest the slack side's, and the
    // tail gains the stretch of the slack side's line from there to the
    // sample. Bounded: nearly parallel lines say little about where they meet.
    {
        // The needle side's line: from the needle end through the stretch's
        // sample an angle window before the turn (the chord to the turn's
        // own sample passes through it, and its lines would meet there).
        int j = best;
        while (j > 1 && m.arc[ku] - m.arc[static_cast<std::size_t>(j)] < p.angle_window_mm) --j;
        const Eigen::Vector3d d1 = (m.point[static_cast<std::size_t>(j)] - m.point[0]).normalized(); // down the needle side
        const Eigen::Vector3d d2 = best_slack;                                                     // along the tail
        const Eigen::Vector3d w = m.point[0] - m.point[ku];
        const double b = d1.dot(d2), dw1 = d1.dot(w), dw2 = d2.dot(w);
        const double den = 1.0 - b * b;
        if (den > 0.25) { // the lines at least 30 degrees apart
            const double s1 = (b * dw2 - dw1) / den; // along d1 from the needle end
            const double t2 = (dw2 - b * dw1) / den; // along d2 from the sample
            const Eigen::Vector3d corner = m.point[0] + s1 * d1;
            if (t2 < 0.0 && -t2 <= p.max_corner_mm && (corner - m.point[ku]).norm() <= p.max_corner_mm) {
                fix.wound = corner;
                fix.taut_mm = s1;
                fix.tail_mm += -t2;
            }
        }
    }
    if (best_angle < p.min_angle_rad) {
        fix.why = "no sharp angle where the straight stretch ends";
        return fix;
    }
    // Past the wound the slack side lies on the tissue: it runs along the
    // surface, not steeply down as a bend in thread still hanging would.
    if (std::abs(best_slack.z()) > p.max_slack_slope) {
        fix.why = "the thread past the angle does not lie on a surface (still hanging?)";
        return fix;
    }
    // The wound is on the surface the tail lies on: not above the thread
    // just past it. A bend in the air where a drawn needle side turns
    // down (seen in the trials, 11-15 mm before the wound, the thread past
    // it still descending to the skin) is not the wound; the pull on it
    // over-pulled.
    {
        std::array<double, kModelSamples> zs{};
        int n = 0;
        const double from = m.arc[ku] + p.angle_window_mm;
        for (int i = best; i < kModelSamples; ++i) {
            const auto iu = static_cast<std::size_t>(i);
            if (m.arc[iu] < from) continue;
            if (m.arc[iu] > from + p.surface_window_mm) break;
            zs[static_cast<std::size_t>(n++)] = m.point[iu].z();
        }
        if (n > 0) {
            std::sort(zs.begin(), zs.begin() + n);
            const double lying = zs[static_cast<std::size_t>(n / 2)];
            if (fix.wound.z() - lying > p.max_wound_height_mm) {
                fix.why = "the angle point is above the thread lying past it (a bend in the air, not the wound)";
                return fix;
            }
        }
    }
    fix.found = true;
    return fix;
}

TailFromWound tail_from_wound(const ModelSamples& m, const Eigen::Vector3d& wound, double passing_mm) noexcept {
    TailFromWound r;
    // With passing_mm > 0 the thread's first approach to the wound is the
    // one: the needle side ends there, and a tail that curls back can come
    // nearer it later (seen in the trials: its end 2.7 mm from it, a 50 mm
    // tail measured as 7 mm; and seed 18013, a model that rounded the
    // corner 8 mm from the wound and ended 4 mm from it, measured the tail
    // as 0 mm on every model and the machine never looked for the wound
    // again). The first approach ends where the thread, once within
    // approach_factor x passing_mm of the wound, has moved release_factor x
    // passing_mm further from it than its nearest point so far; a needle
    // side that sags on its way down may come nearer and leave again
    // farther out without ending it.
    constexpr double kApproachFactor = 3.0;
    constexpr double kReleaseFactor = 0.5;
    double best = std::numeric_limits<double>::infinity();
    double best_arc = 0.0;
    for (int i = 0; i + 1 < kModelSamples; ++i) {
        const Eigen::Vector3d a = m.point[static_cast<std::size_t>(i)];
        const Eigen::Vector3d d = m.point[static_cast<std::size_t>(i) + 1] - a;
        const double len2 = d.squaredNorm();
        const double t = len2 > 0.0 ? std::clamp((wound - a).dot(d) / len2, 0.0, 1.0) : 0.0;
        const double dist = (a + t * d - wound).norm();
        if (passing_mm > 0.0 && best <= kApproachFactor * passing_mm && dist > best + kReleaseFactor * passing_mm) break;
        if (dist < best) {
            best = dist;
            best_arc = m.arc[static_cast<std::size_t>(i)] + t * std::sqrt(len2);
        }
    }
    r.distance_mm = best;
    r.needle_side_mm = best_arc;
    r.tail_mm = m.length - best_arc;
    return r;
}

} // namespace sb::tail
