%YAML:1.0
---
# LUV label extraction (suturebox label): how a UV-light image becomes the
# training label of its visible image. Every key is required and checked.
# Tuned on the simulated rig (docs/detector.md gives the label quality each
# setting reaches against the simulator's exact masks).
uv_labels:
  # blob: the paper's rule (threshold + small-component removal), right for
  # threads several pixels wide; centre_line: the same thinned to the glow's
  # ridge, right for a thread about one pixel wide (our simulated rig).
  mode: centre_line
  # Glow feature = r*R + g*G + b*B of the UV image: the paint glows green.
  weight_r: 0.0
  weight_g: 1.0
  weight_b: 0.0
  # Gaussian smoothing of the feature before the threshold, px (0: none).
  smoothing_sigma_px: 0.7
  # Glow threshold on the smoothed feature (0..255 scale).
  threshold: 30.0
  # centre_line: the ridge test samples the glow this far on either side, px.
  ridge_offset_px: 0.7
  # Glow components smaller than this many pixels are removed.
  min_component_px: 4
