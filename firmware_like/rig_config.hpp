#pragma once
// The rig application's configuration (firmware_like/config/*.yml), loaded
// and checked once at boot. A bad value stops the boot with a message that
// names the file, the key and the problem.
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"

namespace sb::app {

struct RigConfig {
    std::string source_path; ///< the file this came from

    // Module 3: stereo matching by spline parameter (paper: alpha = 5 px, beta = 0.05).
    double match_alpha_px = 5.0;
    double match_beta = 0.05;

    // NURBS models (paper: 32 control points, cubic).
    int control_points = 32;
    double smoothing = 1e-6;  ///< weight of the fit's smoothness term
    double knot_turn_weight = 8.0; ///< knots crowd where the thread turns (nurbs::FitOptions)
    int trace_samples = 200;  ///< samples of each 2D spline used for matching
    int result_samples = 200; ///< M of result.yml's curve

    // Rejection of a bad reconstruction (module 3).
    double max_reprojection_error_px = 2.0;
    double min_match_fraction = 0.5;
    // Our additions to the matching (docs/reconstruction.md): the parameter
    // alignment by rows, how far it may shift t, and the disparity band
    // around the median (a thread's depth range).
    bool align_parameters = true;
    bool complete_along_rows = true;
    double max_alignment_shift = 0.2;
    double disparity_band = 0.25;
};

/// Reads and checks `path`. Every key is required: a rig runs on values
/// someone chose, never on silent defaults.
LoadResult<RigConfig> load_rig_config(const std::string& path);

/// The reconstruction's parameters from the rig configuration (the rig's
/// geometry, principal offset and baseline sign, comes from the calibration).
recon::ReconstructionParams reconstruction_params(const RigConfig& config);

} // namespace sb::app
