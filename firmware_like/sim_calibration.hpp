#pragma once
// The simulated camera pair's calibration as a recording carries it: what
// `suturebox sim generate` and `suturebox run --record` write as calib.yml.
#include "suturebox/io/calibration_file.hpp"
#include "suturebox/sim/scenarios.hpp"

namespace sb::app {

/// Two identical ideal pinhole cameras, already rectified (R1 = R2 = I), in mm.
StereoCalibrationFile sim_calibration(const sim::StereoCameraRig& rig);

} // namespace sb::app
