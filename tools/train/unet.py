"""U-Net for the suturebox thread detector (module 1).

Run every tool in this folder with the system interpreter, e.g.
``/usr/bin/python3 tools/train/train.py ...`` (it carries torch and cv2).

The graph uses only operators OpenCV 4.6 dnn imports from ONNX:
Conv, BatchNormalization, Relu, MaxPool, ConvTranspose, Concat, Sigmoid.
No normalisation layer other than BatchNorm is needed: the input is RGB
pixel/255 in [0, 1] and the first Conv + BatchNorm absorb any scale/offset.

Two architectures (``--arch``):

- ``unet``: the U-Net at full resolution (``UNet``).
- ``halfres``: the same U-Net run at half resolution (``HalfResUNet``): a
  2x2 stride-2 convolution takes each 2x2 block of pixels into
  ``channels[0]`` features (learned space-to-depth: nothing is thrown away
  when ``channels[0]`` >= 12), the U-Net works on those, a 2x2 stride-2
  transposed convolution brings ``FINE`` features back to full resolution,
  and one 3x3 convolution over them and the input image, then a 1x1 head,
  give the full-resolution logits. On the rig's CPU the full-resolution
  levels cost most of the time; at half resolution the same time buys about
  three times the parameters and one more level of context.

Shape convention: ``channels`` has ``levels + 1`` entries. ``channels[i]``
is the width of resolution level i (i = 0 full resolution); the last entry
is the bottleneck after ``levels`` MaxPool(2) steps. The tile side must be a
multiple of ``2 ** levels`` (``unet``) or ``2 ** (levels + 1)`` (``halfres``).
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


class HalfResUNet(nn.Module):
    """The U-Net at half resolution; see the module docstring (``halfres``)."""

    FINE = 4

    def __init__(self, channels=(12, 16, 32, 32), levels=None, in_channels=3, prior=0.01):
        super().__init__()
        chans, levels = resolve_arch(channels, levels)
        self.channels = chans
        self.levels = levels
        c0 = chans[0]
        self.stem = nn.Sequential(nn.Conv2d(in_channels, c0, 2, stride=2, bias=False), nn.BatchNorm2d(c0),
                                  nn.ReLU(inplace=True))
        self.body = UNet(chans, levels, in_channels=c0, prior=0)
        self.body.head = nn.Identity()  # the body's last features, not logits
        self.up = nn.ConvTranspose2d(c0, self.FINE, kernel_size=2, stride=2)
        self.fine = nn.Sequential(nn.Conv2d(self.FINE + in_channels, self.FINE, 3, padding=1, bias=False),
                                  nn.BatchNorm2d(self.FINE), nn.ReLU(inplace=True))
        self.head = nn.Conv2d(self.FINE, 1, kernel_size=1)
        if prior:
            nn.init.constant_(self.head.bias, math.log(prior / (1.0 - prior)))

    def forward(self, x):
        y = self.up(self.body(self.stem(x)))
        return self.head(self.fine(torch.cat([y, x], dim=1)))


ARCHS = ("unet", "halfres")


def build_model(arch, channels, levels):
    """The network of ``arch`` (one of ARCHS) with these widths."""
    if arch == "unet":
        return UNet(channels, levels)
    if arch == "halfres":
        return HalfResUNet(channels, levels)
    raise ValueError(f"unknown architecture {arch!r} (one of {', '.join(ARCHS)})")


def tile_multiple(arch, levels):
    """The tile side must be a multiple of this."""
    return 2 ** (levels + 1) if arch == "halfres" else 2 ** levels


class WithSigmoid(nn.Module):
    """The exported graph: probabilities instead of logits."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return torch.sigmoid(self.net(x))


def count_params(model):
    return sum(p.numel() for p in model.parameters())
