%YAML:1.0
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [700, 0, 640, 0, 700, 360, 0, 0, 1]
