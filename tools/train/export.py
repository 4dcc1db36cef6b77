"""Export a trained thread-detector U-Net to ONNX for OpenCV 4.6 dnn.

    /usr/bin/python3 tools/train/export.py --checkpoint runs/r1/checkpoint.pt \
        --out models/thread-unet.onnx [--data DATA_ROOT]

Writes the ONNX file (fixed shape [batch,3,tile,tile] -> [batch,1,tile,tile],
input 'image', output 'prob', sigmoid probabilities) and the sidecar
models/thread-unet.yml (OpenCV FileStorage). Checks that cv2.dnn loads it and
matches PyTorch to <= --tolerance on a random batch and, with --data, on
real crops; exits non-zero otherwise. Prints OpenCV's forward time.
"""

import argparse
import hashlib
import io
import json
import os
import sys
import time

import cv2
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data as D  # noqa: E402
from unet import WithSigmoid, build_model, channels_str, tile_multiple  # noqa: E402

ALLOWED_OPS = {"Conv", "BatchNormalization", "Relu", "MaxPool", "ConvTranspose", "Concat", "Sigmoid"}
INPUT_NAME = "image"
OUTPUT_NAME = "prob"


# ---------------------------------------------- minimal ONNX protobuf view ----
# Enough of the protobuf wire format to list node op types and the graph's
# input/output shapes without the `onnx` package (not installed here).
def _varint(buf, pos):
    res = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        res |= (b & 0x7F) << shift
        if not b & 0x80:
            return res, pos
        shift += 7


def _fields(buf):
    pos, n = 0, len(buf)
    while pos < n:
        key, pos = _varint(buf, pos)
        fno, wt = key >> 3, key & 7
        if wt == 0:
            val, pos = _varint(buf, pos)
        elif wt == 1:
            val, pos = buf[pos:pos + 8], pos + 8
        elif wt == 2:
            ln, pos = _varint(buf, pos)
            val, pos = buf[pos:pos + ln], pos + ln
        elif wt == 5:
            val, pos = buf[pos:pos + 4], pos + 4
        else:
            raise ValueError(f"unsupported protobuf wire type {wt}")
        yield fno, val


def _value_info(buf):
    """ValueInfoProto -> (name, [dims]) ; dims None where symbolic/missing."""
    name, dims = None, None
    for f, v in _fields(buf):
        if f == 1:
            name = bytes(v).decode()
        elif f == 2:  # TypeProto
            for f2, v2 in _fields(v):
                if f2 == 1:  # tensor_type
                    for f3, v3 in _fields(v2):
                        if f3 == 2:  # shape
                            dims = []
                            for f4, v4 in _fields(v3):
                                if f4 == 1:  # dim
                                    dv = None
                                    for f5, v5 in _fields(v4):
                                        if f5 == 1:
                                            dv = v5
                                    dims.append(dv)
    return name, dims


def inspect_onnx(path):
    with open(path, "rb") as f:
        buf = memoryview(f.read())
    ops, inputs, outputs, opset = [], [], [], None
    for f, v in _fields(buf):
        if f == 8:  # opset_import
            for f2, v2 in _fields(v):
                if f2 == 2:
                    opset = v2
        if f == 7:  # graph
            for f2, v2 in _fields(v):
                if f2 == 1:  # node
                    for f3, v3 in _fields(v2):
                        if f3 == 4:
                            ops.append(bytes(v3).decode())
                elif f2 == 11:
                    inputs.append(_value_info(v2))
                elif f2 == 12:
                    outputs.append(_value_info(v2))
    return {"ops": ops, "inputs": inputs, "outputs": outputs, "opset": opset}


# ---------------------------------------------------------------- export ----
def onnx_bytes(model, batch, tile):
    """The ONNX file of an eval-mode model for a fixed [batch,3,tile,tile] input.

    torch 1.13 merges identical initializers (e.g. the zero biases of a
    freshly initialised net after Conv+BN folding) and references the
    survivors through Identity nodes, which OpenCV 4.6 cannot import with a
    constant input. The merge only saves bytes, so it is switched off here.
    """
    model = model.eval()
    dummy = torch.zeros(batch, 3, tile, tile)
    bio = io.BytesIO()
    orig = torch._C._jit_pass_onnx_deduplicate_initializers
    torch._C._jit_pass_onnx_deduplicate_initializers = lambda graph, params, training: params
    try:
        torch.onnx.export(model, dummy, bio, opset_version=11, do_constant_folding=True,
                          input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                          training=torch.onnx.TrainingMode.EVAL, dynamic_axes=None)
    finally:
        torch._C._jit_pass_onnx_deduplicate_initializers = orig
    return bio.getvalue()


# ------------------------------------------------------------------ main ----
def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint.pt from train.py")
    p.add_argument("--out", default="models/thread-unet.onnx", help="ONNX path (default %(default)s)")
    p.add_argument("--sidecar", default="", help="sidecar yml path (default: --out with .yml)")
    p.add_argument("--tile", type=int, default=64, help="tile side of the fixed input shape (default 64)")
    p.add_argument("--batch", type=int, default=16, help="tiles per forward, fixed (default 16)")
    p.add_argument("--margin", type=int, default=4, help="px per tile edge the product discards (default 4)")
    p.add_argument("--data", default="", help="dataset root: also compare on real crops (val/, else train/, test/)")
    p.add_argument("--label-source", choices=["label", "gt"], default="",
                   help="mask keys used to centre the real crops (default: the checkpoint's)")
    p.add_argument("--tolerance", type=float, default=1e-4, help="max abs diff OpenCV vs PyTorch (default 1e-4)")
    p.add_argument("--threads", type=int, default=2, help="cv2/torch threads for the timing (default 2)")
    p.add_argument("--seed", type=int, default=7, help="seed of the check inputs")
    return p.parse_args(argv)


def fail(msg):
    D.eprint(f"export FAILED: {msg}")
    sys.exit(1)


def cv_forward(net, x):
    net.setInput(x, INPUT_NAME)
    return net.forward(OUTPUT_NAME)


def main(argv=None):
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    ck = torch.load(args.checkpoint, map_location="cpu")
    targs = ck["args"]
    chans, levels = targs["channels_list"], targs["levels"]
    arch = targs.get("arch", "unet")  # checkpoints from before --arch are unet
    if args.tile % tile_multiple(arch, levels):
        fail(f"--tile {args.tile} is not a multiple of {tile_multiple(arch, levels)} for arch {arch}")
    net = build_model(arch, chans, levels)
    net.load_state_dict(ck["state_dict"])
    model = WithSigmoid(net).eval()

    out_dir = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(out_dir, exist_ok=True)
    sidecar = args.sidecar or os.path.splitext(args.out)[0] + ".yml"

    onnx_data = onnx_bytes(model, args.batch, args.tile)
    with open(args.out, "wb") as f:
        f.write(onnx_data)
    # The sidecar carries the file's digest; suturebox refuses an ONNX whose
    # digest differs (a changed or swapped file), see network_detector.cpp.
    onnx_sha256 = hashlib.sha256(onnx_data).hexdigest()

    info = inspect_onnx(args.out)
    bad = sorted(set(info["ops"]) - ALLOWED_OPS)
    if bad:
        fail(f"graph uses operators OpenCV 4.6 is not meant to get: {bad}")
    want_in = [args.batch, 3, args.tile, args.tile]
    want_out = [args.batch, 1, args.tile, args.tile]
    if info["inputs"] != [(INPUT_NAME, want_in)]:
        fail(f"graph inputs {info['inputs']}, expected [('{INPUT_NAME}', {want_in})]")
    if info["outputs"] != [(OUTPUT_NAME, want_out)]:
        fail(f"graph outputs {info['outputs']} lack the static shape {want_out}")
    op_hist = {o: info["ops"].count(o) for o in sorted(set(info["ops"]))}
    print(f"wrote {args.out} ({os.path.getsize(args.out)} bytes), opset {info['opset']}, ops {op_hist}")

    try:
        cvnet = cv2.dnn.readNetFromONNX(args.out)
    except cv2.error as e:
        fail(f"cv2.dnn.readNetFromONNX cannot load {args.out}: {e}")
    cvnet.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
    cvnet.setPreferableTarget(cv2.dnn.DNN_TARGET_CPU)

    rng = np.random.default_rng(args.seed)
    checks = [("random", rng.random((args.batch, 3, args.tile, args.tile), dtype=np.float32))]
    if args.data:
        src = args.label_source or targs.get("label_source", "label")
        split = next((s for s in ("val", "train", "test")
                      if D.find_sequences(os.path.join(args.data, s))), None)
        if split is None:
            fail(f"--data {args.data}: no sequences under val/, train/ or test/")
        ds = D.ImageSet(os.path.join(args.data, split), src, max_images=8)
        x_u8, _, _ = D.fixed_crops(ds, args.batch, args.tile, args.seed)
        checks.append((f"real crops ({split})", D.to_input(x_u8)))

    max_diff = 0.0
    for name, x in checks:
        with torch.no_grad():
            ref = model(torch.from_numpy(x)).numpy()
        got = cv_forward(cvnet, x)
        if got.shape != ref.shape:
            fail(f"{name}: OpenCV output shape {got.shape} != PyTorch {ref.shape}")
        d = float(np.abs(got - ref).max())
        print(f"check {name}: max |OpenCV - PyTorch| = {d:.3g} "
              f"(prob range {ref.min():.3f}..{ref.max():.3f}, {(ref > 0.5).mean() * 100:.2f}% > 0.5)")
        if not np.isfinite(d) or d > args.tolerance:
            fail(f"{name}: OpenCV output differs from PyTorch by {d:.3g} > {args.tolerance}")
        max_diff = max(max_diff, d)

    # OpenCV forward timing: median of 10 after warm-up
    x = checks[-1][1]
    for _ in range(3):
        cv_forward(cvnet, x)
    times = []
    for _ in range(10):
        t = time.perf_counter()
        cv_forward(cvnet, x)
        times.append(time.perf_counter() - t)
    fwd_ms = float(np.median(times) * 1000)
    us_px = fwd_ms * 1000 / (args.batch * args.tile * args.tile)
    print(f"OpenCV dnn forward ({args.threads} threads): {fwd_ms:.2f} ms per batch of "
          f"{args.batch}x3x{args.tile}x{args.tile}, {us_px:.4f} us/pixel")

    # sidecar
    fs = cv2.FileStorage(sidecar, cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        fail(f"cannot write {sidecar}")
    fs.write("format", "suturebox-detector")
    fs.write("version", 1)
    fs.write("onnx", os.path.relpath(os.path.abspath(args.out), os.path.dirname(os.path.abspath(sidecar))))
    fs.write("onnx_sha256", onnx_sha256)
    fs.write("tile", int(args.tile))
    fs.write("batch", int(args.batch))
    fs.write("margin", int(args.margin))
    fs.write("input_name", INPUT_NAME)
    fs.write("output_name", OUTPUT_NAME)
    fs.write("input_scale", 1.0 / 255.0)
    fs.write("channel_order", "RGB")
    fs.write("arch", arch)
    fs.write("channels", channels_str(chans))
    fs.write("levels", int(levels))
    fs.write("max_abs_diff_opencv", max_diff)
    fs.write("opencv_forward_ms", fwd_ms)
    fs.write("opencv_forward_threads", int(args.threads))
    fs.write("train_checkpoint_step", int(ck.get("step", -1)))
    fs.write("train_label_source", str(targs.get("label_source", "")))
    fs.write("train_seed", int(targs.get("seed", -1)))
    if targs.get("init"):  # trained on from another checkpoint (train.py --init)
        fs.write("train_init", str(targs["init"]))
    tlog = os.path.join(os.path.dirname(os.path.abspath(args.checkpoint)), "train-log.json")
    if os.path.isfile(tlog):
        with open(tlog) as f:
            tl = json.load(f)
        fs.write("train_steps", int(tl.get("steps_done", -1)))
        fs.write("train_wall_seconds", float(tl.get("wall_seconds", -1.0)))
        m = ck.get("val_metrics") or tl.get("best_metrics") or tl.get("final_metrics")
        if m:
            for ref in ("vs_label", "vs_gt"):
                if ref in m:
                    for k in ("iou", "precision", "recall"):
                        fs.write(f"val_{k}_{ref}", float(m[ref][k]))
    fs.release()
    print(f"wrote {sidecar}")
    print(f"export OK: max abs diff {max_diff:.3g} <= {args.tolerance}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except RuntimeError as e:  # data errors: one clear line, no traceback
        fail(str(e))
