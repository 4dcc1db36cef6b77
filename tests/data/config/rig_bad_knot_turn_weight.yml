%YAML:1.0
---
# rig.yml with a negative knot_turn_weight: must be refused naming the key (tests/cli).
# suturebox rig configuration. Every key is required and checked at boot.
# Lengths are in the unit of the data they apply to: a sequence's `units`
# (results are written in the same unit), so no key here fixes a unit.
stereo:
  # Module 3 matching tolerances (the paper's alpha and beta).
  match_alpha_px: 5.0
  match_beta: 0.05
  # Our additions (docs/reconstruction.md). 1: align the left spline's
  # parameters to the right one by rows before the paper's matching.
  align_parameters: 1
  # The alignment pairs samples at most this far apart in t ...
  max_alignment_shift: 0.2
  # ... and keeps disparities within this fraction of their median (the
  # thread's depth range: +-25% of the working distance; raise it for a
  # thread that spans more depth).
  disparity_band: 0.25
  # 1: left samples without a match (a stretch the traces order differently,
  # the ends) take the disparity of the right spline where it crosses their
  # row, followed from their matched neighbours (depth is continuous).
  complete_along_rows: 1
nurbs:
  # The paper's thread model: a cubic NURBS with 32 control points.
  control_points: 32
  # Weight of the second-difference smoothness term of the least-squares fit.
  smoothing: 1.0e-6
  # Knot placement of the 2D and 3D fits: 0 spreads the spans evenly over
  # the data (The NURBS Book, eq. 9.69); w > 0 counts a data point as
  # 1 + w x (the angle in radians the thread turns through around it)
  # points, so the spans crowd into small loops and sharp corners, which
  # even spans on a long thread smooth away. The control points stay 32.
  knot_turn_weight: -1
  # Samples of each 2D spline used for stereo matching.
  trace_samples: 200
  # Samples of the 3D spline written to result.yml (M of the format).
  result_samples: 200
reconstruction:
  # A reconstruction whose mean reprojection error exceeds this is rejected.
  max_reprojection_error_px: 2.0
  # ... as is one where fewer left samples than this fraction found a match
  # (with stereo.complete_along_rows: a depth from the disparity profile).
  min_match_fraction: 0.5
