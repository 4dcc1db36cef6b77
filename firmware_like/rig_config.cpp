#include "rig_config.hpp"

#include "config_read.hpp"
#include "suturebox/io/config_file.hpp"

namespace sb::app {

LoadResult<RigConfig> load_rig_config(const std::string& path) {
    auto file = ConfigFile::open(path);
    if (!file) return Unexpected<LoadError>{file.error()};
    const ConfigFile& cfg = *file;
    RigConfig c;
    c.source_path = path;

    SB_READ(c.match_alpha_px, cfg.real("stereo.match_alpha_px", 0.1, 100.0));
    SB_READ(c.match_beta, cfg.real("stereo.match_beta", 1e-4, 0.5));
    SB_READ(c.control_points, cfg.integer("nurbs.control_points", 4, 32));
    SB_READ(c.smoothing, cfg.real("nurbs.smoothing", 0.0, 1.0));
    SB_READ(c.knot_turn_weight, cfg.real("nurbs.knot_turn_weight", 0.0, 100.0));
    SB_READ(c.trace_samples, cfg.integer("nurbs.trace_samples", 16, 1024));
    SB_READ(c.result_samples, cfg.integer("nurbs.result_samples", 2, 1024));
    SB_READ(c.max_reprojection_error_px, cfg.real("reconstruction.max_reprojection_error_px", 0.01, 100.0));
    SB_READ(c.min_match_fraction, cfg.real("reconstruction.min_match_fraction", 0.0, 1.0));
    int align = 1;
    SB_READ(align, cfg.integer("stereo.align_parameters", 0, 1));
    c.align_parameters = align != 0;
    SB_READ(c.max_alignment_shift, cfg.real("stereo.max_alignment_shift", 0.0, 1.0));
    SB_READ(c.disparity_band, cfg.real("stereo.disparity_band", 0.01, 10.0));
    int complete = 1;
    SB_READ(complete, cfg.integer("stereo.complete_along_rows", 0, 1));
    c.complete_along_rows = complete != 0;
    return c;
}

recon::ReconstructionParams reconstruction_params(const RigConfig& c) {
    recon::ReconstructionParams p;
    p.match.alpha_px = c.match_alpha_px;
    p.match.beta = c.match_beta;
    p.match.max_alignment_shift = c.max_alignment_shift;
    p.match.disparity_band = c.disparity_band;
    p.align_parameters = c.align_parameters;
    p.complete_along_rows = c.complete_along_rows;
    p.control_points = c.control_points;
    p.smoothing = c.smoothing;
    p.knot_turn_weight = c.knot_turn_weight;
    p.trace_samples = c.trace_samples;
    p.max_mean_reprojection_error_px = c.max_reprojection_error_px;
    p.min_match_fraction = c.min_match_fraction;
    return p;
}

} // namespace sb::app
