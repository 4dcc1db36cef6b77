#pragma once
// calib.yml: the stereo calibration of a sequence, in OpenCV's naming (see
// ../shared/spec/recording-format.md and docs/geometry.md). Start-up code:
// it allocates, and every failure names the file, the key and the problem.
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/core/units.hpp"
#include "suturebox/geometry/stereo_calibration.hpp"

namespace sb {

struct StereoCalibrationFile {
    StereoCalibration calibration;     ///< raw calibration; `units` as passed to the loader
    StereoRectification rectification; ///< from the file, or computed (zero disparity)
    bool rectification_from_file = false;
};

/// Reads a calibration file (OpenCV FileStorage YAML/XML/JSON):
///  - K1, K2 (or M1, M2): 3x3 camera matrices [fx 0 cx; 0 fy cy; 0 0 1], fx, fy > 0, no skew;
///  - D1, D2: 4, 5, 8, 12 or 14 coefficients, 1xN or Nx1;
///  - R: 3x3 rotation (orthonormal, det +1, to 1e-5); T: 3x1 or 1x3, in `units`, non-zero;
///  - ImageSize: 1x2 (or 2x1) matrix [height, width], or a map with `width` and `height`;
///  - optional R1, R2, P1, P2, Q: all five or none. When present they must be
///    sane (rotations, rectified projections, baseline consistent with |T|);
///    when absent they are computed with geo::stereo_rectify_zero_disparity.
/// Values must be finite; the image size within [16, 20000] pixels, the
/// principal points in the central half of the image (catches a
/// swapped ImageSize) and the baseline between 0.1 mm and 10 m
/// (a wrong `units` usually shows up here).
LoadResult<StereoCalibrationFile> load_stereo_calibration(const std::string& path, LengthUnit units);

/// Writes `calib` with the same naming (K1 K2 D1 D2 R T ImageSize as a 1x2
/// [height, width] matrix); T is written as stored, in calib.units. Refuses
/// an invalid calibration. The second form also writes R1 R2 P1 P2 Q.
Result<void, LoadError> save_stereo_calibration(const std::string& path, const StereoCalibration& calib);
Result<void, LoadError> save_stereo_calibration(const std::string& path, const StereoCalibration& calib,
                                                const StereoRectification& rectification);

} // namespace sb
