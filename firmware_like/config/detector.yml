%YAML:1.0
---
# Module 1's detectors (suturebox detect / eval detection, and the control
# loop). Every key is required and checked at start-up.
network:
  # The U-Net's sidecar file (tile size, batch, margin, ONNX file), relative
  # to this file. models/MODEL_CARD.md says how it was trained.
  model: "../../models/thread-unet.yml"
  # OpenCV's worker threads for the network (the rig computer's spare cores).
  threads: 2
  # Tracking mode: tiles per image along the predicted thread (a fixed cost
  # every cycle; rounded up to whole batches of the model).
  tracking_tiles: 32
# The paper's colour-threshold baseline: an HSV box (OpenCV's 8-bit HSV,
# H in [0, 180)). Tuned on the training set's labels by the oracle search
# of `suturebox eval detection` (its "best threshold box" line).
threshold:
  h_min: 0
  h_max: 40
  s_min: 0
  s_max: 90
  v_min: 150
  v_max: 255
