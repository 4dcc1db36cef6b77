#pragma once
// Reference stereo rigs: calibrations of a known, realistic shape for the
// synthetic demo, the benchmarks and (later) the simulated rig, so they all
// measure the same geometry. Not a default for a real rig: a real rig's
// calibration always comes from its calib.yml.
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb::geo {

/// A raw (unrectified) ZED-Mini-like rig at 1280x720 in millimetres: fx
/// about 700 px, 63 mm baseline, mild radial/tangential distortion and a
/// right camera rotated by a fraction of a degree, so rectification does
/// real work.
StereoCalibration zed_mini_like_rig();

} // namespace sb::geo
