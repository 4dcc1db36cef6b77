%YAML:1.0
---
# The detector config of the CLI tests: the tiny U-Net test fixture
# (tests/data/detector/make-fixture.py), not a trained model.
network:
  model: "../detector/thread-unet.yml"
  threads: 1
  tracking_tiles: 8
  # The full pass in strips, as the product's config has it.
  full_pass_rows: 96
threshold:
  h_min: 0
  h_max: 40
  s_min: 0
  s_max: 90
  v_min: 150
  v_max: 255
