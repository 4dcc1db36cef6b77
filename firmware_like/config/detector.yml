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
  tracking_tiles: 16
  # Initialisation (the full pass): 0 runs the model's tile grid; N > 0 runs
  # strips of the whole width and N rows, one per forward (a multiple of the
  # net's stride, 16; 192 is about 25% faster, docs/detector.md). Tiles stay
  # the default: with strips two test frames of the 3D tracing fail
  # (docs/reconstruction.md).
  full_pass_rows: 0
# The paper's colour-threshold baseline: an HSV box (OpenCV's 8-bit HSV,
# H in [0, 180)). The best box on 320 training images (the 40 tiers scenes
# of seeds 100000-100039, against their exact masks: generous to the
# baseline), from the oracle search of `suturebox eval detection`:
#   suturebox eval detection DATA/train/tiers-1000[0-3]? --json F
# ("best threshold box on these images").
threshold:
  h_min: 8
  h_max: 11
  s_min: 0
  s_max: 111
  v_min: 84
  v_max: 255
