"""Time U-Net candidates: OpenCV dnn forward of one product batch and a torch
training step.

    /usr/bin/python3 tools/train/bench_arch.py [--candidates "8,16,16,16;4,8,16,16"]

For each candidate (channels per resolution level incl. bottleneck; levels =
entries - 1) it exports a randomly initialised net (eval mode, as export.py
does) to a temporary ONNX file, times cv2.dnn forward of [batch,3,tile,tile]
with cv2.setNumThreads(threads) (median of --reps after warm-up) and a torch
training step (Adam, BCE) of --train-batch crops with torch.set_num_threads.
Prints a Markdown table.
"""

import argparse
import os
import sys
import tempfile
import time

import cv2
import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from unet import HalfResUNet, WithSigmoid, build_model, count_params  # noqa: E402
from export import onnx_bytes  # noqa: E402

DEFAULT_CANDIDATES = ("halfres:12,16,32,32;halfres:8,16,32,32;8,16,32,64,128;8,16,32,64;8,16,16,16;8,12,16,24;6,12,16,16;6,8,16,32;"
                      "4,8,16,32;4,8,16,32,32;4,8,16,16;4,8,8,16")


def macs_per_pixel(chans, levels, cin=3):
    """Multiply-accumulates per full-resolution pixel (convs + up-convs)."""
    total = 0.0
    c = cin
    for i in range(levels + 1):
        total += 9 * (c * chans[i] + chans[i] * chans[i]) / 4 ** i
        c = chans[i]
    for i in reversed(range(levels)):
        total += 4 * chans[i + 1] * chans[i] / 4 ** (i + 1)  # ConvTranspose 2x2 s2
        total += 9 * (2 * chans[i] * chans[i] + chans[i] * chans[i]) / 4 ** i
    return total + chans[0]


def macs_per_pixel_arch(arch, chans, levels):
    if arch != "halfres":
        return macs_per_pixel(chans, levels)
    fine = HalfResUNet.FINE
    body = macs_per_pixel(chans, levels, cin=chans[0]) - chans[0]  # no 1x1 head in the body
    return (4 * 3 * chans[0] + body) / 4 + chans[0] * fine + 9 * (fine + 3) * fine + fine


def time_opencv(model, batch, tile, reps):
    with tempfile.NamedTemporaryFile(suffix=".onnx", delete=False) as f:
        f.write(onnx_bytes(WithSigmoid(model), batch, tile))
        path = f.name
    try:
        net = cv2.dnn.readNetFromONNX(path)
    finally:
        os.unlink(path)
    inp = np.random.default_rng(0).random((batch, 3, tile, tile), dtype=np.float32)
    for _ in range(3):
        net.setInput(inp)
        net.forward()
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        net.setInput(inp)
        net.forward()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1000)


def time_train_step(model, batch, tile, reps):
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    loss_fn = nn.BCEWithLogitsLoss()
    g = torch.Generator().manual_seed(0)
    x = torch.rand(batch, 3, tile, tile, generator=g)
    y = (torch.rand(batch, 1, tile, tile, generator=g) > 0.98).float()
    ts = []
    for i in range(reps + 2):
        t = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss = loss_fn(model(x), y)
        loss.backward()
        opt.step()
        if i >= 2:
            ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1000)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--candidates", default=DEFAULT_CANDIDATES,
                   help="';'-separated [arch:]channel lists, e.g. 'unet:4,8,16,32;halfres:12,16,32,32'")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--tile", type=int, default=64)
    p.add_argument("--batch", type=int, default=16, help="OpenCV forward batch (product: 16)")
    p.add_argument("--train-batch", type=int, default=32)
    p.add_argument("--reps", type=int, default=10)
    p.add_argument("--train-reps", type=int, default=5)
    p.add_argument("--rounds", type=int, default=3, help="interleaved repetitions of the whole set")
    p.add_argument("--budget-ms", type=float, default=10.0, help="per-batch OpenCV budget")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    torch.manual_seed(0)
    px = args.batch * args.tile * args.tile
    print(f"torch {torch.__version__}, OpenCV {cv2.__version__}, {args.threads} threads, "
          f"OpenCV batch {args.batch}x3x{args.tile}x{args.tile}, train batch {args.train_batch}")
    archs, cands = [], []
    for cand in args.candidates.split(";"):  # "[arch:]w0,w1,..."
        arch, _, widths = cand.rpartition(":")
        archs.append(arch or "unet")
        cands.append([int(c) for c in widths.split(",")])
    nets = [build_model(a, ch, len(ch) - 1) for a, ch in zip(archs, cands)]
    cv_ms = [[] for _ in cands]
    tr_ms = [[] for _ in cands]
    for r in range(args.rounds):  # interleaved rounds; the minimum resists load spikes
        for i, model in enumerate(nets):
            cv_ms[i].append(time_opencv(model, args.batch, args.tile, args.reps))
            tr_ms[i].append(time_train_step(model, args.train_batch, args.tile, args.train_reps))
        print(f"round {r + 1}/{args.rounds} done, load average {os.getloadavg()[0]:.2f}", flush=True)
    print("| arch | channels | levels | params | MAC/px | OpenCV ms/batch (min / median of rounds) | us/px "
          "| frame ms (300 tiles) | <= budget | train ms/step (min / median) | steps/h |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for arch, ch, model, cvs, trs in zip(archs, cands, nets, cv_ms, tr_ms):
        levels = len(ch) - 1
        cv_min, tr_min = min(cvs), min(trs)
        print(f"| {arch} | {','.join(map(str, ch))} | {levels} | {count_params(model)} "
              f"| {macs_per_pixel_arch(arch, ch, levels):.0f} | {cv_min:.2f} / {np.median(cvs):.2f} "
              f"| {cv_min * 1000 / px:.3f} | {cv_min * 300 / args.batch:.0f} "
              f"| {'yes' if cv_min <= args.budget_ms else 'NO'} "
              f"| {tr_min:.0f} / {np.median(trs):.0f} | {3600e3 / tr_min:.0f} |", flush=True)

if __name__ == "__main__":
    main()
