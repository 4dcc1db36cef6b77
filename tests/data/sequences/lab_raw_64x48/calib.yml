%YAML:1.0
---
# Converted from another lab's stereo endoscope calibration: M1/M2 naming,
# ImageSize as a map, no rectification (the reader computes it). T in mm.
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 58., 0., 31.5, 0., 58.2, 23.6, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.08, 0.012, 0., 0., 0. ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 57.8, 0., 32.1, 0., 57.9, 23.2, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.075, 0.011, 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -6., 0.05, 0.1 ]
ImageSize:
   width: 64
   height: 48
