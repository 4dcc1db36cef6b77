%YAML:1.0
---
# A result whose frames[1].tracking is an int: refused naming file and key.
format: suture-result
version: 1
units: mm
frames:
  - { index: 0, ok: 0, tracking: init }
  - { index: 1, ok: 0, tracking: 2 }
  - { index: 2, ok: 0 }
  - { index: 3, ok: 0 }
