#include "tracer_config.hpp"

#include "config_read.hpp"
#include "suturebox/io/config_file.hpp"

namespace sb::app {

LoadResult<trace::TracerParams> load_tracer_params(const std::string& path) {
    auto file = ConfigFile::open(path);
    if (!file) return Unexpected<LoadError>{file.error()};
    const ConfigFile& cfg = *file;
    trace::TracerParams p;
    SB_READ(p.probability_threshold, cfg.integer("mask.probability_threshold", 1, 255));
    SB_READ(p.min_component_area_px, cfg.real("mask.min_component_area_px", 0.0, 1e6));
    SB_READ(p.min_remaining_px, cfg.real("mask.min_remaining_px", 0.0, 1e6));
    SB_READ(p.max_mask_pixels, cfg.integer("mask.max_mask_pixels", 16, 4'000'000));
    SB_READ(p.reference_width_px, cfg.real("scale.reference_width_px", 16.0, 20000.0));
    SB_READ(p.step_lengths_px[0], cfg.real("local.step_length_1_px", 1.0, 500.0));
    SB_READ(p.step_lengths_px[1], cfg.real("local.step_length_2_px", 0.0, 500.0));
    SB_READ(p.step_lengths_px[2], cfg.real("local.step_length_3_px", 0.0, 500.0));
    SB_READ(p.step_lengths_px[3], cfg.real("local.step_length_4_px", 0.0, 500.0));
    SB_READ(p.fan_half_angle_deg, cfg.real("local.fan_half_angle_deg", 1.0, 180.0));
    SB_READ(p.fan_step_deg, cfg.real("local.fan_step_deg", 1.0, 90.0));
    SB_READ(p.first_step_deg, cfg.real("local.first_step_deg", 1.0, 90.0));
    SB_READ(p.samples_per_step, cfg.integer("local.samples_per_step", 2, 64));
    SB_READ(p.max_off_mask_fraction, cfg.real("local.max_off_mask_fraction", 0.0, 0.99));
    SB_READ(p.support_radius_px, cfg.real("local.support_radius_px", 0.0, 3.0));
    SB_READ(p.explored_cell_px, cfg.real("local.explored_cell_px", 2.0, 1000.0));
    SB_READ(p.coverage_box_px, cfg.real("local.coverage_box_px", 2.0, 1000.0));
    SB_READ(p.turn_weight, cfg.real("local.turn_weight", 0.0, 1000.0));
    SB_READ(p.crossing_max_turn_deg, cfg.real("local.crossing_max_turn_deg", 0.0, 90.0));
    SB_READ(p.crossing_min_angle_deg, cfg.real("local.crossing_min_angle_deg", 0.0, 90.0));
    SB_READ(p.end_prune_px, cfg.real("local.end_prune_px", 0.0, 1000.0));
    SB_READ(p.beam_width, cfg.integer("local.beam_width", 1, trace::kMaxBeamWidth));
    SB_READ(p.branches_per_path, cfg.integer("local.branches_per_path", 1, trace::kMaxBeamWidth));
    SB_READ(p.branch_separation_deg, cfg.real("local.branch_separation_deg", 0.0, 180.0));
    SB_READ(p.erase_radius_px, cfg.real("local.erase_radius_px", 0.5, 100.0));
    SB_READ(p.max_gap_px, cfg.real("merge.max_gap_px", 0.0, 20000.0));
    SB_READ(p.max_merge_turn_deg, cfg.real("merge.max_turn_deg", 1.0, 180.0));
    SB_READ(p.merge_turn_weight, cfg.real("merge.turn_weight", 0.0, 1e6));
    SB_READ(p.end_direction_px, cfg.real("merge.end_direction_px", 1.0, 1000.0));
    SB_READ(p.rejoin_max_gap_px, cfg.real("merge.rejoin_max_gap_px", 0.0, 20000.0));
    SB_READ(p.rejoin_min_length_px, cfg.real("merge.rejoin_min_length_px", 0.0, 20000.0));
    SB_READ(p.stub_excursion_max_px, cfg.real("merge.stub_excursion_max_px", 0.0, 20000.0));
    SB_READ(p.trim_gap_ratio, cfg.real("merge.trim_gap_ratio", 0.0, 100.0));
    SB_READ(p.trim_min_turn_deg, cfg.real("merge.trim_min_turn_deg", 0.0, 180.0));
    SB_READ(p.output_spacing_px, cfg.real("output.spacing_px", 0.25, 16.0));
    SB_READ(p.centre_window_px, cfg.real("output.centre_window_px", 0.0, 16.0));
    SB_READ(p.max_segments, cfg.integer("caps.max_segments", 1, trace::kMaxSegments));
    SB_READ(p.max_steps_per_half, cfg.integer("caps.max_steps_per_half", 1, trace::kMaxStepsPerHalf));
    SB_READ(p.max_step_probes, cfg.integer("caps.max_step_probes", 1000, 100'000'000));
    if (Status s = trace::validate(p); !s) return load_fail(path, "", s.error().reason);
    return p;
}

} // namespace sb::app
