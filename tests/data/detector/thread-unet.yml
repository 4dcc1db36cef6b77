%YAML:1.0
---
format: suturebox-detector
version: 1
onnx: "tiny-unet.onnx"
onnx_sha256: "281a3c523a99b941b3df2d8d1bcb0fc092e751748b07a9a5d3b26945f18fca9a"
tile: 32
batch: 4
margin: 4
input_name: image
output_name: prob
input_scale: 0.00392156862745098
channel_order: RGB
# informational (the detector ignores these)
architecture: "tiny U-Net test fixture, 2 levels x 4 channels, untrained (make-fixture.py)"
threshold: 0.5
