#include "suturebox/geometry/reference_rigs.hpp"

#include "suturebox/geometry/rotation.hpp"

namespace sb::geo {

StereoCalibration zed_mini_like_rig() {
    StereoCalibration c;
    c.K1 << 700.0, 0.0, 641.5, 0.0, 700.0, 358.2, 0.0, 0.0, 1.0;
    c.K2 << 702.3, 0.0, 636.8, 0.0, 702.3, 362.9, 0.0, 0.0, 1.0;
    c.D1 = {-0.021, 0.012, 0.0004, -0.0003, 0.0};
    c.D2 = {-0.019, 0.010, -0.0002, 0.0005, 0.0};
    c.R = rotation_matrix(Eigen::Vector3d(0.004, -0.003, 0.0015));
    c.T = Eigen::Vector3d(-63.0, 0.15, -0.2);
    c.width = 1280;
    c.height = 720;
    c.units = LengthUnit::mm;
    return c;
}

} // namespace sb::geo
