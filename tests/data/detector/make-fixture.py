#!/usr/bin/python3
"""Builds the detector test fixture: a tiny, deterministic U-Net-shaped net
exported to ONNX with the model contract of tools/train (one fixed input
`image` [B,3,T,T] float32 RGB in [0,1], one output `prob` [B,1,T,T] sigmoid
probabilities) and its sidecar thread-unet.yml, plus two broken models for the
error tests:

  tiny-unet.onnx         the fixture (B=4, T=32), referenced by thread-unet.yml
  tiny-unet-gray.onnx    the same net with a 1-channel input [B,1,T,T]: it
                         cannot run on the [B,3,T,T] blob the yml implies
                         (OpenCV throws in forward)
  tiny-unet-t48.onnx     the same net exported for 48x48 tiles, for a yml that
                         says 32: the graph is fully convolutional, so OpenCV
                         runs it on 32x32; the detector must still refuse it
                         (see network_detector.cpp: the declared input shape)

Two levels, four channels: Conv-BN-ReLU, MaxPool, Conv-BN-ReLU,
ConvTranspose, Concat with the skip, Conv-BN-ReLU, 1x1 Conv, Sigmoid. Weights
come from a fixed seed; the first conv's channel 0 is set by hand to respond
to bright pixels (mean of R, G, B above 0.5) so the output follows the input.

Run with /usr/bin/python3 (torch 1.13): `/usr/bin/python3 make-fixture.py`
in this folder. The outputs are committed; re-running reproduces them.
"""
import os

import torch
import torch.nn as nn

B, T = 4, 32
HERE = os.path.dirname(os.path.abspath(__file__))


def block(cin, cout):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.ReLU())


class TinyUNet(nn.Module):
    def __init__(self, in_channels=3, c=4):
        super().__init__()
        self.enc1 = block(in_channels, c)
        self.pool = nn.MaxPool2d(2)
        self.enc2 = block(c, c)
        self.up = nn.ConvTranspose2d(c, c, 2, stride=2)
        self.dec = block(2 * c, c)
        self.head = nn.Conv2d(c, 1, 1)

    def forward(self, x):
        e1 = self.enc1(x)
        e2 = self.enc2(self.pool(e1))
        d = self.dec(torch.cat([e1, self.up(e2)], dim=1))
        return torch.sigmoid(self.head(d))


def make_net(in_channels):
    torch.manual_seed(20240611)
    net = TinyUNet(in_channels)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                # Non-trivial running statistics, so the BN nodes do something.
                m.running_mean.uniform_(-0.1, 0.1)
                m.running_var.uniform_(0.5, 1.5)
                m.weight.uniform_(0.8, 1.2)
                m.bias.uniform_(-0.1, 0.1)
        conv = net.enc1[0]
        conv.weight[0].zero_()
        conv.weight[0, :, 1, 1] = 8.0 / in_channels  # bright-pixel detector
        conv.bias[0] = -4.0
        net.head.weight[0, :, 0, 0] = torch.tensor([2.0, -0.5, 0.5, -0.5])
        net.head.bias[0] = -1.0
    return net.eval()


def export(net, in_channels, tile, name):
    x = torch.rand(B, in_channels, tile, tile)
    torch.onnx.export(net, x, os.path.join(HERE, name), opset_version=11, input_names=["image"],
                      output_names=["prob"], do_constant_folding=False,
                      training=torch.onnx.TrainingMode.PRESERVE)  # keeps the BatchNormalization nodes


YML = """%YAML:1.0
---
format: suturebox-detector
version: 1
onnx: "tiny-unet.onnx"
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
"""

if __name__ == "__main__":
    export(make_net(3), 3, T, "tiny-unet.onnx")
    export(make_net(1), 1, T, "tiny-unet-gray.onnx")
    export(make_net(3), 3, 48, "tiny-unet-t48.onnx")
    with open(os.path.join(HERE, "thread-unet.yml"), "w") as f:
        f.write(YML)
