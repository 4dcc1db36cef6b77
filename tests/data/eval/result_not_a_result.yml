%YAML:1.0
---
# Not a result file: eval reconstruction must refuse it, naming the key.
format: suture-seq
version: 1
units: mm
frames:
  - { index: 0, ok: 0 }
