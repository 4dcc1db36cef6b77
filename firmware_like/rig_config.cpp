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
    SB_READ(c.trace_samples, cfg.integer("nurbs.trace_samples", 16, 1024));
    SB_READ(c.result_samples, cfg.integer("nurbs.result_samples", 2, 1024));
    SB_READ(c.max_reprojection_error_px, cfg.real("reconstruction.max_reprojection_error_px", 0.01, 100.0));
    SB_READ(c.min_match_fraction, cfg.real("reconstruction.min_match_fraction", 0.0, 1.0));
    return c;
}

} // namespace sb::app
