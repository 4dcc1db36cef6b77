#include "sim_calibration.hpp"

namespace sb::app {

StereoCalibrationFile sim_calibration(const sim::StereoCameraRig& rig) {
    StereoCalibrationFile f;
    StereoCalibration& c = f.calibration;
    c.K1 << rig.fx, 0.0, rig.cx, 0.0, rig.fy, rig.cy, 0.0, 0.0, 1.0;
    c.K2 = c.K1;
    c.D1.assign(5, 0.0);
    c.D2.assign(5, 0.0);
    c.R = Eigen::Matrix3d::Identity();
    c.T = Eigen::Vector3d(-rig.baseline, 0.0, 0.0); // OpenCV: x_right = R x_left + T
    c.width = rig.width;
    c.height = rig.height;
    c.units = LengthUnit::mm;
    StereoRectification& r = f.rectification;
    r.P1.leftCols<3>() = c.K1;
    r.P2.leftCols<3>() = c.K1;
    r.P2(0, 3) = -rig.fx * rig.baseline;
    r.Q << 1.0, 0.0, 0.0, -rig.cx, 0.0, 1.0, 0.0, -rig.cy, 0.0, 0.0, 0.0, rig.fx, 0.0, 0.0, 1.0 / rig.baseline, 0.0;
    f.rectification_from_file = true;
    return f;
}

} // namespace sb::app
