%YAML:1.0
---
uv_labels:
  mode: sharpen
  weight_r: 0.0
  weight_g: 1.0
  weight_b: 0.0
  smoothing_sigma_px: 0.7
  threshold: 30.0
  ridge_offset_px: 0.7
  min_component_px: 4
