%YAML:1.0
---
# A hand-written result with tracking states (the project keys `tracking` and
# `tracking_reason`, docs/recording-format.md) for a 4-frame sequence such as
# `suturebox demo --frames 4`: init, tracked, lost (ok: 0, with a reason),
# reinit. The models are short straight segments 28 cm in front of the camera,
# not the thread: the CLI tests check the state counts and the events, and
# that the figures are computed as for any result.
format: suture-result
version: 1
units: mm
frames:
  - { index: 0, ok: 1, tracking: init,
      curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] },
      degree: 1, control_points: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] },
      weights: !!opencv-matrix { rows: 2, cols: 1, dt: d, data: [1, 1] },
      knots: !!opencv-matrix { rows: 1, cols: 4, dt: d, data: [0, 0, 1, 1] } }
  - { index: 1, ok: 1, tracking: tracked,
      curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] },
      degree: 1, control_points: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] },
      weights: !!opencv-matrix { rows: 2, cols: 1, dt: d, data: [1, 1] },
      knots: !!opencv-matrix { rows: 1, cols: 4, dt: d, data: [0, 0, 1, 1] } }
  - { index: 2, ok: 0, tracking: lost, tracking_reason: "mask support 0.42 < 0.70" }
  -
    index: 3
    ok: 1
    tracking: reinit
    tracking_reason: 1 frame lost; re-initialised from a full detection
    curve: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] }
    degree: 1
    control_points: !!opencv-matrix { rows: 2, cols: 3, dt: d, data: [-70, -13, 280, -40, -10, 281] }
    weights: !!opencv-matrix { rows: 2, cols: 1, dt: d, data: [1, 1] }
    knots: !!opencv-matrix { rows: 1, cols: 4, dt: d, data: [0, 0, 1, 1] }
