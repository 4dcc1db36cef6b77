%YAML:1.0
---
# A tracking.yml with an impossible loss.min_mask_support (the CLI tests expect it refused, naming the key).
correction:
  # full (mean of c_mask and c_trace), mask, trace, or none (a fresh 3D
  # tracing every frame). `suturebox track --mode` overrides it.
  mode: "full"
  # When the full update fails its checks: "mask" retries it from the same
  # start with the mask term alone (where strands lie closer than the trace
  # gate, the trace's point can sit on another strand in each image and fold
  # the model), held only when it passes the stricter retry.* bars, else a
  # fresh 3D tracing; "fresh": a fresh 3D tracing at once.
  when_full_fails: "mask"
  # Correction vectors per frame, at fixed spline parameters t_i = i/(N-1)
  # (the paper's 200).
  points: 200
  # Corrections + least-squares update per frame (a fixed number: every
  # frame costs the same).
  iterations: 5
  # A mask correction longer than this is ignored (it reaches another strand
  # or a false positive); likewise a trace correction.
  mask_gate_px: 15
  trace_gate_px: 40
  # Probability x 255 at or above which a pixel is thread (the tracer's 0.3).
  probability_threshold: 77
  # The distance transform covers the projected model's box plus this.
  roi_margin_px: 40
model:
  # Control points of the tracked model (the paper's 32) and the weight of
  # its second-difference smoothing (lambda, dimensionless).
  control_points: 32
  smoothing: 1.0e-5
loss:
  # Tracking is lost, and a fresh 3D tracing replaces the model, when after
  # the update: the mean distance of the projected model to the mask (both
  # images, each capped at mask_gate_px) exceeds this,
  max_mean_mask_distance_px: 3
  # or fewer of its points than this lie within support_radius_px of the
  # mask in both images,
  support_radius_px: 3
  min_mask_support: 1.5
  # or fewer of the trace's samples than this lie within
  # trace_agreement_px of the projected model (the trace shows thread the
  # model misses),
  trace_agreement_px: 4
  min_trace_agreement: 0.7
  # or the tracer has failed more frames running than this (meanwhile the
  # mask term alone holds the model).
  max_trace_failures: 3
  max_length_change: 0.15
retry:
  # The mask term's retry holds the model only when its projection lies on
  # the mask (support, as loss.min_mask_support), explains the traces (as
  # loss.min_trace_agreement: below it the thread grew into view, or the
  # model left a strand at a crossing) and keeps its length this well.
  min_mask_support: 0.97
  min_trace_agreement: 0.9
  max_length_change: 0.05
scale:
  reference_width_px: 1280
