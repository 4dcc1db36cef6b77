#pragma once
// result.yml: what the pipeline writes when it runs over a recorded sequence
// (see docs/recording-format.md, "Results"). Start-up / shutdown code: it
// allocates freely; the cycle hands frames over as plain data.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "suturebox/core/load_error.hpp"
#include "suturebox/core/units.hpp"

namespace sb {

/// Samples of the 3D curve per frame unless a caller asks otherwise.
inline constexpr int kDefaultResultCurveSamples = 200;

/// One frame of a result, as plain data (the NURBS code converts to it).
/// When ok is false the model is not meaningful and not written; the
/// tracking strings are written for every frame where they are non-empty.
struct ResultFrame {
    int index = 0;
    bool ok = false;
    std::string tracking;        ///< the tracker's state (init, tracked, reinit, lost); empty: not recorded
    std::string tracking_reason; ///< why it reinitialised or was lost (free text); needs `tracking`
    Eigen::MatrixX3d curve;          ///< Mx3, sampled at M uniform normalized arc-length values, head first
    int degree = 0;                  ///< NURBS degree p >= 1
    Eigen::MatrixX3d control_points; ///< Kx3
    Eigen::VectorXd weights;         ///< Kx1, all > 0
    Eigen::RowVectorXd knots;        ///< 1xL, L = K + degree + 1, non-decreasing
};

struct ResultFile {
    LengthUnit units = LengthUnit::m;
    std::vector<ResultFrame> frames; ///< same order as the sequence's frames
};

/// Checks one frame (used by both the writer and the reader): the tracking
/// strings (one line each, a reason only with a state), and for ok frames the
/// shapes. Empty when fine, else the problem ("weights: 5 rows but
/// control_points has 6").
/// `key` prefixes the key in the error, e.g. "frames[3]".
Result<void, LoadError> validate_result_frame(const ResultFrame& frame, const std::string& file,
                                              const std::string& key);

/// Writes `result` to `path` (format suture-result, version 1). Refuses a
/// frame that does not validate, or indices that do not increase.
Result<void, LoadError> write_result_file(const std::string& path, const ResultFile& result);

/// Whether write_result_file() may write `path`, checked before the work: a
/// new file, or a result file (never a recording's sequence.yml, an image, a
/// calibration, a folder or a device), and none of `inputs`.
Result<void, LoadError> check_result_output(const std::string& path, const std::vector<std::string>& inputs);

/// Reads and validates a result file: format, version, units, every frame's
/// keys, types and shapes, increasing indices. Unknown keys are ignored.
LoadResult<ResultFile> read_result_file(const std::string& path);

} // namespace sb
