%YAML:1.0
---
# A valid result with 4 frames whose last index (5) is not the sequence's
# fourth frame (index 3 in `suturebox demo --frames 4`).
format: suture-result
version: 1
units: mm
frames:
  - { index: 0, ok: 0 }
  - { index: 1, ok: 0 }
  - { index: 2, ok: 0 }
  - { index: 5, ok: 0 }
