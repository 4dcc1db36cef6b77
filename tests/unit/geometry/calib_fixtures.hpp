#pragma once
// Stereo calibrations the geometry and calibration tests share: the rigs the
// product must serve (a ZED Mini, a stereo endoscope) and the awkward cases
// of the rectification (vertical offset, strong rotation, vertical rig,
// millimetre units, the 8/12/14-coefficient distortion models).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "suturebox/geometry/rotation.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb::test {

inline Eigen::Matrix3d camera(double fx, double fy, double cx, double cy) {
    Eigen::Matrix3d K;
    K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
    return K;
}

struct NamedCalibration {
    std::string name;
    StereoCalibration calib;
};

inline StereoCalibration zed_mini() {
    StereoCalibration c;
    c.K1 = camera(700.2, 700.5, 641.3, 358.7);
    c.K2 = camera(699.1, 698.9, 638.2, 361.4);
    c.D1 = {-0.171, 0.0253, 0.00041, -0.00032, -0.0011};
    c.D2 = {-0.168, 0.0241, -0.00023, 0.00051, 0.0009};
    c.R = geo::rotation_matrix(Eigen::Vector3d(0.0021, -0.0043, 0.0012));
    c.T = Eigen::Vector3d(-0.0630, 0.00021, -0.00034);
    c.width = 1280;
    c.height = 720;
    c.units = LengthUnit::m;
    return c;
}

inline StereoCalibration endoscope() {
    StereoCalibration c;
    c.K1 = camera(521.7, 522.9, 318.4, 243.1);
    c.K2 = camera(518.2, 519.6, 324.9, 237.8);
    // rational model: k1 k2 p1 p2 k3 k4 k5 k6
    c.D1 = {-0.372, 0.161, 0.0012, -0.0017, -0.031, 0.021, -0.004, 0.0011};
    c.D2 = {-0.355, 0.149, -0.0009, 0.0021, -0.027, 0.018, -0.003, 0.0009};
    c.R = geo::rotation_matrix(Eigen::Vector3d(0.011, 0.019, -0.0052));
    c.T = Eigen::Vector3d(-0.0060, 0.00005, 0.00011);
    c.width = 640;
    c.height = 480;
    return c;
}

inline StereoCalibration vertical_offset() {
    StereoCalibration c = zed_mini();
    c.T = Eigen::Vector3d(-0.060, 0.0081, 0.0013);
    return c;
}

inline StereoCalibration rotated_rig() {
    StereoCalibration c = zed_mini();
    c.R = geo::rotation_matrix(Eigen::Vector3d(0.061, -0.083, 0.072)); // 3.5, 4.8, 4.1 degrees
    c.T = Eigen::Vector3d(-0.101, 0.0032, 0.0104);
    return c;
}

inline StereoCalibration vertical_rig() {
    StereoCalibration c = endoscope();
    c.T = Eigen::Vector3d(0.0011, -0.070, 0.0021);
    return c;
}

inline StereoCalibration zed_mini_mm() {
    StereoCalibration c = zed_mini();
    c.T *= 1000.0;
    c.units = LengthUnit::mm;
    return c;
}

inline StereoCalibration thin_prism_rig() { // 12 coefficients
    StereoCalibration c = endoscope();
    c.D1 = {-0.30, 0.12, 0.001, -0.001, -0.02, 0.01, -0.002, 0.0005, 0.0011, -0.0004, -0.0008, 0.0002};
    c.D2 = {-0.29, 0.11, -0.001, 0.002, -0.02, 0.01, -0.002, 0.0004, -0.0007, 0.0003, 0.0012, -0.0001};
    return c;
}

inline StereoCalibration tilted_rig() { // 14 coefficients (tilted sensor)
    StereoCalibration c = thin_prism_rig();
    c.D1.insert(c.D1.end(), {0.004, -0.003});
    c.D2.insert(c.D2.end(), {-0.002, 0.005});
    return c;
}

inline StereoCalibration four_coeff_rig() {
    StereoCalibration c = rotated_rig();
    c.D1 = {-0.2, 0.05, 0.001, -0.002};
    c.D2 = {};
    return c;
}

inline std::vector<NamedCalibration> all_calibrations() {
    return {{"zed_mini", zed_mini()},         {"endoscope", endoscope()},
            {"vertical_offset", vertical_offset()}, {"rotated_rig", rotated_rig()},
            {"vertical_rig", vertical_rig()}, {"zed_mini_mm", zed_mini_mm()},
            {"thin_prism_rig", thin_prism_rig()}, {"tilted_rig", tilted_rig()},
            {"four_coeff_rig", four_coeff_rig()}};
}

} // namespace sb::test
