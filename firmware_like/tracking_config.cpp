#include "tracking_config.hpp"

#include "config_read.hpp"
#include "suturebox/io/config_file.hpp"

namespace sb::app {

LoadResult<track::TrackingParams> load_tracking_params(const std::string& path) {
    auto file = ConfigFile::open(path);
    if (!file) return Unexpected<LoadError>{file.error()};
    const ConfigFile& cfg = *file;
    track::TrackingParams p;
    std::string mode;
    SB_READ(mode, cfg.choice("correction.mode", {"none", "mask", "trace", "full"}));
    p.mode = *track::correction_mode_from(mode.c_str());
    std::string when_full_fails;
    SB_READ(when_full_fails, cfg.choice("correction.when_full_fails", {"mask", "fresh"}));
    p.retry_with_mask_term = when_full_fails == "mask";
    SB_READ(p.retry_min_mask_support, cfg.real("retry.min_mask_support", 0.0, 1.0));
    SB_READ(p.retry_min_trace_agreement, cfg.real("retry.min_trace_agreement", 0.0, 1.0));
    SB_READ(p.retry_max_length_change, cfg.real("retry.max_length_change", 0.001, 1.0));
    SB_READ(p.correction_points, cfg.integer("correction.points", 33, 1024));
    SB_READ(p.iterations, cfg.integer("correction.iterations", 1, 10));
    SB_READ(p.mask_gate_px, cfg.real("correction.mask_gate_px", 0.1, 1000.0));
    SB_READ(p.trace_gate_px, cfg.real("correction.trace_gate_px", 0.1, 1000.0));
    SB_READ(p.probability_threshold, cfg.integer("correction.probability_threshold", 1, 255));
    SB_READ(p.roi_margin_px, cfg.real("correction.roi_margin_px", 0.0, 10000.0));
    SB_READ(p.control_points, cfg.integer("model.control_points", 4, recon::kThreadControlPoints));
    SB_READ(p.smoothing, cfg.real("model.smoothing", 0.0, 1e3));
    SB_READ(p.max_mean_mask_distance_px, cfg.real("loss.max_mean_mask_distance_px", 0.01, 1000.0));
    SB_READ(p.support_radius_px, cfg.real("loss.support_radius_px", 0.01, 1000.0));
    SB_READ(p.min_mask_support, cfg.real("loss.min_mask_support", 0.0, 1.0));
    SB_READ(p.trace_agreement_px, cfg.real("loss.trace_agreement_px", 0.01, 1000.0));
    SB_READ(p.min_trace_agreement, cfg.real("loss.min_trace_agreement", 0.0, 1.0));
    SB_READ(p.max_trace_failures, cfg.integer("loss.max_trace_failures", 0, 1000));
    SB_READ(p.max_length_change, cfg.real("loss.max_length_change", 0.001, 1.0));
    SB_READ(p.reference_width_px, cfg.real("scale.reference_width_px", 16.0, 20000.0));
    if (p.correction_points <= p.control_points)
        return load_fail(path, "correction.points", "must exceed model.control_points");
    if (Status s = track::validate(p); !s) return load_fail(path, "", s.error().reason);
    return p;
}

} // namespace sb::app
