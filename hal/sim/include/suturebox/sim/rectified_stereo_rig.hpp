#pragma once
// The simulated rig's rectified stereo geometry, as `suturebox sim generate`
// writes it into calib.yml (zero disparity at infinity, no distortion):
// `suturebox run`, the bench cases and the tests that run the tracer, the 3D
// tracing or the tracker on simulated frames share it. Header-only: its
// users link sb::geometry (the simulator itself does not).
#include <Eigen/Core>

#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/sim/scenarios.hpp"

namespace sb::sim {

inline Result<RectifiedStereo> rectified_stereo(const StereoCameraRig& cam) noexcept {
    Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();
    P1(0, 0) = cam.fx;
    P1(0, 2) = cam.cx;
    P1(1, 1) = cam.fy;
    P1(1, 2) = cam.cy;
    P1(2, 2) = 1.0;
    Eigen::Matrix<double, 3, 4> P2 = P1;
    P2(0, 3) = -cam.fx * cam.baseline;
    return RectifiedStereo::from_projections(P1, P2);
}

} // namespace sb::sim
