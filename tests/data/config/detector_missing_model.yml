%YAML:1.0
---
network:
  model: "no-such-model.yml"
  threads: 1
  tracking_tiles: 8
  full_pass_rows: 0
threshold:
  h_min: 0
  h_max: 40
  s_min: 0
  s_max: 90
  v_min: 150
  v_max: 255
