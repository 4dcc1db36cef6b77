"""U-Net for the suturebox thread detector (module 1).

Run every tool in this folder with the system interpreter, e.g.
``/usr/bin/python3 tools/train/train.py ...`` (it carries torch and cv2).

The graph uses only operators OpenCV 4.6 dnn imports from ONNX:
Conv, BatchNormalization, Relu, MaxPool, ConvTranspose, Concat, Sigmoid.
No normalisation layer other than BatchNorm is needed: the input is RGB
pixel/255 in [0, 1] and the first Conv + BatchNorm absorb any scale/offset.

Shape convention: ``channels`` has ``levels + 1`` entries. ``channels[i]``
is the width of resolution level i (i = 0 full resolution); the last entry
is the bottleneck after ``levels`` MaxPool(2) steps. The tile side must be a
multiple of ``2 ** levels``.
"""

import math

import torch
import torch.nn as nn


def parse_channels(text):
    """'8,16,16,16' -> [8, 16, 16, 16] (raises ValueError on bad input)."""
    try:
        chans = [int(c) for c in str(text).split(",") if c.strip() != ""]
    except ValueError:
        raise ValueError(f"--channels must be comma-separated integers, got {text!r}")
    if len(chans) < 2 or any(c <= 0 for c in chans):
        raise ValueError(f"--channels needs at least 2 positive entries, got {text!r}")
    return chans


def resolve_arch(channels, levels=None):
    """Return (channels list, levels); levels defaults to len(channels) - 1."""
    chans = parse_channels(channels) if isinstance(channels, str) else list(channels)
    if levels is None or levels <= 0:
        levels = len(chans) - 1
    if len(chans) != levels + 1:
        raise ValueError(
            f"{levels} pooling levels need {levels + 1} channel entries "
            f"(one per resolution level plus the bottleneck), got {len(chans)}: {chans}")
    return chans, levels


def channels_str(chans):
    return ",".join(str(c) for c in chans)


class DoubleConv(nn.Sequential):
    def __init__(self, cin, cout):
        super().__init__(
            nn.Conv2d(cin, cout, 3, padding=1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
            nn.Conv2d(cout, cout, 3, padding=1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class UNet(nn.Module):
    """Returns logits [N, 1, H, W]; wrap with ``WithSigmoid`` for export."""

    def __init__(self, channels=(4, 8, 16, 32), levels=None, in_channels=3, prior=0.01):
        super().__init__()
        chans, levels = resolve_arch(channels, levels)
        self.channels = chans
        self.levels = levels
        self.enc = nn.ModuleList()
        cin = in_channels
        for i in range(levels + 1):
            self.enc.append(DoubleConv(cin, chans[i]))
            cin = chans[i]
        self.pool = nn.MaxPool2d(2)
        self.up = nn.ModuleList()
        self.dec = nn.ModuleList()
        for i in reversed(range(levels)):
            self.up.append(nn.ConvTranspose2d(chans[i + 1], chans[i], kernel_size=2, stride=2))
            self.dec.append(DoubleConv(2 * chans[i], chans[i]))
        self.head = nn.Conv2d(chans[0], 1, kernel_size=1)
        # Start at the thread prior instead of p = 0.5: thread pixels are ~1%
        # of a crop, so otherwise the first hundreds of steps only learn the
        # bias. (An initialisation, not a class weighting: the loss is plain BCE.)
        if prior:
            nn.init.constant_(self.head.bias, math.log(prior / (1.0 - prior)))

    def forward(self, x):
        skips = []
        for i, block in enumerate(self.enc):
            if i > 0:
                x = self.pool(x)
            x = block(x)
            if i < self.levels:
                skips.append(x)
        for up, dec in zip(self.up, self.dec):
            x = up(x)
            x = torch.cat([x, skips.pop()], dim=1)
            x = dec(x)
        return self.head(x)


class WithSigmoid(nn.Module):
    """The exported graph: probabilities instead of logits."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return torch.sigmoid(self.net(x))


def count_params(model):
    return sum(p.numel() for p in model.parameters())
