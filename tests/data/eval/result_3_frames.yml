%YAML:1.0
---
# A valid result with 3 frames (indices 0-2, all rejected): one short of a
# 4-frame sequence such as `suturebox demo --frames 4`.
format: suture-result
version: 1
units: mm
frames:
  - { index: 0, ok: 0 }
  - { index: 1, ok: 0 }
  - { index: 2, ok: 0 }
