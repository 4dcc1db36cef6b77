#pragma once
// Initial configurations for ThreadPhysics::reset: the scenario generator's
// draped thread (needle end raised above the pad, a slightly sagging run
// down into the wound, the tail lying on the pad in a random curve, over
// the pad's edge onto the table if it gets there, and sometimes a loop that
// crosses itself, the later part lying on top). The polyline is a little
// longer than the thread; reset() resamples it at the node spacing, and a
// short settle() lets contact and gravity finish the job.
#include <array>
#include <cstddef>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/sim/random.hpp"
#include "suturebox/sim/thread_physics.hpp"
#include "suturebox/sim/world.hpp"

namespace sb::sim {

inline constexpr std::size_t kThreadLayoutMaxPoints = 2048;

struct ThreadPolyline {
    std::array<Eigen::Vector3d, kThreadLayoutMaxPoints> points{};
    std::size_t size = 0;
    std::span<const Eigen::Vector3d> span() const noexcept { return {points.data(), size}; }
};

struct DrapeSpec {
    Eigen::Vector3d anchor = Eigen::Vector3d(0.0, 20.0, 60.0); ///< needle end (gripper), above the pad
    double needle_sag_mm = 2.0;      ///< sag of the needle-side run at its middle
    double curvature_sigma = 0.04;   ///< 1/mm: spread of the tail's random curvature
    double curvature_corr_mm = 20.0; ///< correlation length of that curvature
    double loop_probability = 0.3;   ///< chance that the tail makes one loop (a self-crossing)
    double loop_radius_mm = 10.0;
    double point_spacing_mm = 2.0;   ///< of the generated polyline
};

/// Builds a draped polyline for `params.length_mm` of thread. Errors:
/// invalid_argument (anchor not at least 3 mm above the pad surface, or
/// not above the wound's height; bad spec), capacity_exceeded (more than
/// kThreadLayoutMaxPoints points would be needed).
Status make_draped_polyline(const Phantom& phantom, const ThreadParams& params, const DrapeSpec& spec, Rng& rng,
                            ThreadPolyline& out) noexcept;

/// A straight horizontal polyline from `start` along `direction` (for tests
/// and free-thread scenarios), length_mm + 5 mm long.
Status make_straight_polyline(const Eigen::Vector3d& start, const Eigen::Vector3d& direction, double length_mm,
                              ThreadPolyline& out) noexcept;

} // namespace sb::sim
