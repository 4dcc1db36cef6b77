#!/usr/bin/env python3
"""Writes a sequence's ground truth as a result file, so that `suturebox eval
reconstruction` scores the true centre line the way it scores a model:

    /usr/bin/python3 tools/eval/gt_curve_result.py SEQ OUT.yml [--max-px X]

Every frame's `gt_curve` becomes the frame's `curve`: resampled to 200
points at uniform arc length (head end first, as recorded), with the model
written as the degree-1 NURBS through those points (knots at their
normalised arc length), the result format of ../shared/spec/recording-
format.md. A frame without `gt_curve` gets `ok: 0`.

What it is for: the masks are pixel sets and leave out what an occluder
hides, so even the truth does not score 0 px or 100% coverage; its figures
are the floor a model's are read against (docs/reconstruction.md, "What a
perfect model scores").

--max-px X: the truth cut where it runs more than X px from every visible
gt pixel in either image (a stretch hidden behind an occluder), keeping the
longest piece: what a single curve that never strays X px from the masks
can cover at best (the rectified sequence's P1/P2 and gt masks are needed).
"""
import os
import sys

import cv2
import numpy as np

SAMPLES = 200


def fail(msg):
    print(f"gt_curve_result: {msg}", file=sys.stderr)
    sys.exit(2)


def resample(curve, n):
    """n points at uniform arc length along the polyline `curve` (Mx3), and
    their normalised arc length."""
    step = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    if s[-1] <= 0.0:
        return None, None
    t = np.linspace(0.0, s[-1], n)
    pts = np.stack([np.interp(t, s, curve[:, k]) for k in range(3)], axis=1)
    return pts, t / s[-1]


def projections(seq, fs):
    """P1, P2 of the sequence's rectified calibration."""
    if int(fs.getNode("rectified").real()) != 1:
        fail(f"{seq}: needs a rectified sequence")
    calib = os.path.join(seq, fs.getNode("calibration").string())
    cfs = cv2.FileStorage(calib, cv2.FILE_STORAGE_READ)
    if not cfs.isOpened():
        fail(f"cannot open {calib}")
    mats = [cfs.getNode(k).mat() for k in ("P1", "P2")]
    if any(m is None or m.shape != (3, 4) for m in mats):
        fail(f"{calib}: needs the rectification's P1 and P2 (3x4)")
    return mats


def hidden_mask(seq, frame, curve, mats):
    """Per point of `curve`: True where it is more than max px from every
    visible gt pixel in either image (the distances, per image)."""
    dists = [pixel_distance(distance_to_thread(seq, frame, key, 128), curve, P)
             for key, P in zip(("gt_mask_left", "gt_mask_right"), mats)]
    return np.maximum(dists[0], dists[1])


def distance_to_thread(seq, frame, key, threshold):
    """Distance transform to the thread pixels (value >= threshold) of the
    frame's 8-bit image under `key` (a mask or a detection map)."""
    name = frame.getNode(key).string()
    if not name:
        fail(f"{seq}: frame {int(frame.getNode('index').real())} has no {key}")
    img = cv2.imread(os.path.join(seq, name), cv2.IMREAD_GRAYSCALE)
    if img is None:
        fail(f"{seq}: cannot read {name}")
    return cv2.distanceTransform((img < threshold).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def pixel_distance(dt, curve, P):
    """The distance transform `dt` read at the pixel nearest each point of
    `curve` (Mx3) projected by P (3x4)."""
    h = np.c_[curve, np.ones(len(curve))] @ P.T
    uv = h[:, :2] / h[:, 2:3]
    x = np.clip(np.round(uv[:, 0]).astype(int), 0, dt.shape[1] - 1)
    y = np.clip(np.round(uv[:, 1]).astype(int), 0, dt.shape[0] - 1)
    return dt[y, x]


def open_result(out, units):
    """A result file with its header written and `frames` open."""
    o = cv2.FileStorage(out, cv2.FILE_STORAGE_WRITE)
    if not o.isOpened():
        fail(f"cannot write {out}")
    o.write("format", "suture-result")
    o.write("version", 1)
    o.write("units", units)
    o.startWriteStruct("frames", cv2.FileNode_SEQ)
    return o


def write_frame(o, index, curve):
    """One frame of the result: `curve` (Mx3 polyline, or None) resampled to
    SAMPLES points at uniform arc length and written with its model, the
    clamped degree-1 NURBS through those points (knots at their normalised
    arc length); ok 0 without a curve. Returns whether a curve was written."""
    pts, u = resample(curve, SAMPLES) if curve is not None else (None, None)
    o.startWriteStruct("", cv2.FileNode_MAP)
    o.write("index", index)
    o.write("ok", 0 if pts is None else 1)
    if pts is not None:
        o.write("curve", pts)
        o.write("degree", 1)
        o.write("control_points", pts)
        o.write("weights", np.ones((SAMPLES, 1)))
        o.write("knots", np.concatenate([[0.0, 0.0], u[1:-1], [1.0, 1.0]])[None, :])
    o.endWriteStruct()
    return pts is not None


def close_result(o):
    o.endWriteStruct()
    o.release()


def longest_piece(curve, far):
    """The longest (3D arc length) run of points of `curve` where `far` is
    False; None if there is none."""
    best, best_len, start = None, 0.0, None
    for j, bad in enumerate(list(far) + [True]):
        if not bad and start is None:
            start = j
        if bad and start is not None:
            if j - start >= 2:
                piece = curve[start:j]
                length = float(np.linalg.norm(np.diff(piece, axis=0), axis=1).sum())
                if length > best_len:
                    best, best_len = piece, length
            start = None
    return best


def take_max_px(argv, positional, default):
    """(argv without a trailing `--max-px X`, X or `default`); None for argv
    when the positional arguments' count is wrong."""
    max_px = default
    if len(argv) == positional + 3 and argv[-2] == "--max-px":
        try:
            max_px = float(argv[-1])
        except ValueError:
            fail(f"--max-px needs a number, got {argv[-1]!r}")
        argv = argv[:-2]
    return (argv if len(argv) == positional + 1 else None), max_px


def open_sequence(seq):
    """The FileStorage of SEQ/sequence.yml, checked to be a suture-seq."""
    yml = os.path.join(seq, "sequence.yml")
    fs = cv2.FileStorage(yml, cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        fail(f"cannot open {yml}")
    if fs.getNode("format").string() != "suture-seq":
        fail(f"{yml}: format is not suture-seq")
    return fs


def main(argv):
    argv, max_px = take_max_px(argv, 2, None)
    if argv is None:
        print(__doc__, file=sys.stderr)
        return 2
    seq, out = argv[1], argv[2]
    yml = os.path.join(seq, "sequence.yml")  # for messages
    fs = open_sequence(seq)
    units = fs.getNode("units").string() or "mm"
    frames = fs.getNode("frames")
    if not frames.isSeq():
        fail(f"{yml}: 'frames' is not a sequence")
    mats = projections(seq, fs) if max_px is not None else None
    o = open_result(out, units)
    written = without = 0
    for i in range(frames.size()):
        fr = frames.at(i)
        node = fr.getNode("gt_curve")
        curve = None if node.empty() or node.isNone() else node.mat()
        if curve is None or curve.ndim != 2 or curve.shape[1] != 3 or curve.shape[0] < 2:
            curve = None
        else:
            curve = curve.astype(np.float64)
            if max_px is not None:
                dense, _ = resample(curve, 5 * SAMPLES)
                curve = None if dense is None else longest_piece(dense, hidden_mask(seq, fr, dense, mats) > max_px)
        if write_frame(o, int(fr.getNode("index").real()), curve):
            written += 1
        else:
            without += 1
    close_result(o)
    print(f"gt_curve_result: {out}: {written} frames with the true centre line, {without} without")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
