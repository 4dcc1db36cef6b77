#pragma once
// The ZED's own calibration file, SN<serial>.conf (the INI file Stereolabs
// ships for every camera), read into the project's StereoCalibration for
// one resolution: [LEFT_CAM_<RES>] and [RIGHT_CAM_<RES>] give fx, fy, cx,
// cy, k1, k2, p1, p2 (k3 when present), [STEREO] gives Baseline, TY, TZ
// (mm) and the rotation as a Rodrigues vector (RX_<RES>, CV_<RES>,
// RZ_<RES>). In OpenCV's convention (X_right = R X_left + T) the right
// camera sits at +Baseline on x, so T = (-Baseline, TY, TZ). Units: mm.
// Resolutions: HD (1280 x 720 per view), FHD (1920 x 1080), 2K (2208 x
// 1242), VGA (672 x 376).
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb::camera {

/// Errors name the file, the section and key, and the problem.
LoadResult<StereoCalibration> read_zed_conf(const std::string& path, const std::string& resolution = "HD");

} // namespace sb::camera
