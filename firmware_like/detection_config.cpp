#include "detection_config.hpp"

#include <filesystem>

#include "config_read.hpp"
#include "suturebox/io/config_file.hpp"

namespace sb::app {

LoadResult<detect::UvLabelConfig> load_uv_label_config(const std::string& path) {
    auto file = ConfigFile::open(path);
    if (!file) return Unexpected<LoadError>{file.error()};
    const ConfigFile& cfg = *file;
    detect::UvLabelConfig c;
    std::string mode;
    SB_READ(mode, cfg.choice("uv_labels.mode", {"blob", "centre_line"}));
    c.mode = mode == "blob" ? detect::UvLabelConfig::Mode::blob : detect::UvLabelConfig::Mode::centre_line;
    SB_READ(c.weight_r, cfg.real("uv_labels.weight_r", -4.0, 4.0));
    SB_READ(c.weight_g, cfg.real("uv_labels.weight_g", -4.0, 4.0));
    SB_READ(c.weight_b, cfg.real("uv_labels.weight_b", -4.0, 4.0));
    SB_READ(c.smoothing_sigma_px, cfg.real("uv_labels.smoothing_sigma_px", 0.0, 10.0));
    SB_READ(c.threshold, cfg.real("uv_labels.threshold", -1020.0, 1020.0));
    SB_READ(c.ridge_offset_px, cfg.real("uv_labels.ridge_offset_px", 0.05, 5.0));
    SB_READ(c.min_component_px, cfg.integer("uv_labels.min_component_px", 1, 1000000));
    if (auto v = c.validate(); !v) return load_fail(path, "uv_labels", v.error().reason);
    return c;
}

LoadResult<DetectorSettings> load_detector_settings(const std::string& path) {
    auto file = ConfigFile::open(path);
    if (!file) return Unexpected<LoadError>{file.error()};
    const ConfigFile& cfg = *file;
    DetectorSettings s;
    s.source_path = path;
    std::string model;
    SB_READ(model, cfg.text("network.model"));
    const std::filesystem::path model_path(model);
    s.model_path = model_path.is_absolute() ? model
                                            : (std::filesystem::path(path).parent_path() / model_path).lexically_normal().string();
    SB_READ(s.threads, cfg.integer("network.threads", 1, 64));
    SB_READ(s.tracking_tiles, cfg.integer("network.tracking_tiles", 1, 4096));
    SB_READ(s.full_pass_rows, cfg.integer("network.full_pass_rows", 0, 4096));
    detect::HsvRange& r = s.threshold;
    SB_READ(r.h_min, cfg.integer("threshold.h_min", 0, 179));
    SB_READ(r.h_max, cfg.integer("threshold.h_max", 0, 179));
    SB_READ(r.s_min, cfg.integer("threshold.s_min", 0, 255));
    SB_READ(r.s_max, cfg.integer("threshold.s_max", 0, 255));
    SB_READ(r.v_min, cfg.integer("threshold.v_min", 0, 255));
    SB_READ(r.v_max, cfg.integer("threshold.v_max", 0, 255));
    if (auto v = r.validate(); !v) return load_fail(path, "threshold", v.error().reason);
    return s;
}


} // namespace sb::app
