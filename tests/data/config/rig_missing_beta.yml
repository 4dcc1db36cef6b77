%YAML:1.0
---
# suturebox rig configuration. Every key is required and checked at boot.
rig:
  # Unit of every 3D quantity the rig writes (results, logs): m, cm or mm.
  units: mm
stereo:
  # Module 3 matching tolerances (the paper's alpha and beta).
  match_alpha_px: 5.0
nurbs:
  # The paper's thread model: a cubic NURBS with 32 control points.
  control_points: 32
  # Weight of the second-difference smoothness term of the least-squares fit.
  smoothing: 1.0e-6
  knot_turn_weight: 8.0
  # Samples of each 2D spline used for stereo matching.
  trace_samples: 200
  # Samples of the 3D spline written to result.yml (M of the format).
  result_samples: 200
reconstruction:
  # A reconstruction whose mean reprojection error exceeds this is rejected.
  max_reprojection_error_px: 2.0
  # ... as is one where fewer left samples than this fraction found a match.
  min_match_fraction: 0.5
