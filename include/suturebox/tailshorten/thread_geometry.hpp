#pragma once
// What the tail-shortening task measures on a 3D thread model (module 5):
// the model sampled in the world frame with the needle end first, the
// paper's interactive-perception localisation of the wound (the taut
// needle side is a straight segment from the needle end; the sharp angle
// where it meets the slack thread is the wound), and the tail length from
// a known wound (the arc length from the model's point nearest the wound to
// the far end).
//
// Bounded and allocation-free: a fixed number of samples, every search over
// them at most quadratic in kModelSamples.
#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "suturebox/reconstruction/thread_reconstructor.hpp"

namespace sb::tail {

/// Samples of a model, evenly spaced in its parameter.
inline constexpr int kModelSamples = 160;

struct ModelSamples {
    std::array<Eigen::Vector3d, kModelSamples> point{}; ///< world frame (z up), mm, needle end first
    std::array<double, kModelSamples> arc{};            ///< arc length from the needle end, mm
    double length = 0.0;                                ///< total, mm
    bool finite = false;                                ///< every sample finite
};

/// Samples `curve` (the left camera frame) into the world frame with
/// `T_world_camera`; the needle end is the end highest in world z (the
/// paper's rule: the gripper has lifted it).
void sample_model(const recon::ThreadCurve3d& curve, const Eigen::Isometry3d& T_world_camera,
                  ModelSamples& out) noexcept;

struct LocalizeParams {
    double straight_tolerance_mm = 4.0; ///< the taut segment's samples stay this close to its chord
    double min_taut_mm = 30.0;          ///< shorter straight stretches are not a taut needle side
    double angle_window_mm = 8.0;       ///< the slack side's direction is taken over this arc past the wound
    double min_angle_rad = 0.52;        ///< ~30 deg: the sharp angle at the wound
    double min_rise = 0.3;              ///< the taut segment rises from the wound at least this much (z of its unit direction)
    double max_slack_slope = 0.5;       ///< the slack side past the wound: at most this z in its unit direction
    /// The wound lies on the surface: at most this far above the median
    /// height of the thread over surface_window_mm past the angle window.
    double max_wound_height_mm = 3.0;
    double surface_window_mm = 15.0;
    /// The wound is put where the needle side's and the slack side's lines
    /// meet when that is at most this far from the sharpest turn's sample.
    double max_corner_mm = 4.0;
};

struct WoundFix {
    bool found = false;
    const char* why = "";          ///< why not, a static string
    Eigen::Vector3d wound = Eigen::Vector3d::Zero();
    Eigen::Vector3d taut_direction = Eigen::Vector3d::Zero(); ///< unit, from the wound towards the needle
    double taut_mm = 0.0;          ///< the taut (needle-side) segment's arc length
    double tail_mm = 0.0;          ///< the slack side: arc length from the wound to the far end
    double angle_rad = 0.0;        ///< between the taut segment and the slack side at the wound
    int index = 0;                 ///< the wound's sample
};

/// The paper's localisation: the longest straight stretch from the needle
/// end, and the angle where it ends.
WoundFix localize_wound(const ModelSamples& m, const LocalizeParams& p) noexcept;

struct TailFromWound {
    double tail_mm = 0.0;          ///< arc length from the point nearest the wound to the far end
    double distance_mm = 0.0;      ///< of that point from the wound
    double needle_side_mm = 0.0;   ///< arc length from the needle end to it
};

/// The tail measured from a wound located before (world frame): from the
/// model's point nearest it, or, with passing_mm > 0, nearest it on the
/// thread's first approach to it from the needle end (the thread passes
/// the wound once, where the needle side ends; a tail curled back near it
/// comes later): the approach ends where the thread, once within
/// 3 x passing_mm of the wound, has moved passing_mm / 2 further away than
/// its nearest point so far. A distance_mm above passing_mm: the model
/// misses the wound.
TailFromWound tail_from_wound(const ModelSamples& m, const Eigen::Vector3d& wound, double passing_mm = 0.0) noexcept;

} // namespace sb::tail
