%YAML:1.0
---
# Hand-converted recording from another lab: their own file names, unquoted,
# block style, comments and keys of their own (ignored by our reader).
format: suture-seq
version: 1
calibration: calib.yml
rectified: 0
units: mm
source: endoscope rig B, session 12
frames:
   -
      index: 0
      t_ns: 1712345678000000000
      left: frame0000_left.pgm
      right: frame0000_right.pgm
      det_left: frame0000_left_prob.pgm
      det_right: frame0000_right_prob.pgm
      exposure_us: 8000
   -
      index: 1
      t_ns: 1712345678033333333
      left: frame0001_left.pgm
      right: frame0001_right.pgm
      det_left: frame0001_left_prob.pgm
      det_right: frame0001_right_prob.pgm
      gt_curve: !!opencv-matrix
         rows: 4
         cols: 3
         dt: d
         data: [ -4., 0.5, 60., -1.5, 0.8, 60.5, 1., 0.2, 61., 3.5, -0.4, 61.2 ]
      gt_tail_length: 31.
      tier: 2
