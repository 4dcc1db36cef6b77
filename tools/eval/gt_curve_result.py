#!/usr/bin/env python3
"""Writes a sequence's ground truth as a result file, so that `suturebox eval
reconstruction` scores the true centre line the way it scores a model:

    /usr/bin/python3 tools/eval/gt_curve_result.py SEQ OUT.yml

Every frame's `gt_curve` becomes the frame's `curve`: resampled to 200
points at uniform arc length (head end first, as recorded), with the model
written as the degree-1 NURBS through those points (knots at their
normalised arc length), the result format of ../shared/spec/recording-
format.md. A frame without `gt_curve` gets `ok: 0`.

What it is for: the masks are pixel sets and leave out what an occluder
hides, so even the truth does not score 0 px or 100% coverage; its figures
are the floor a model's are read against (docs/reconstruction.md, "What a
perfect model scores").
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


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    seq, out = argv[1], argv[2]
    yml = os.path.join(seq, "sequence.yml")
    fs = cv2.FileStorage(yml, cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        fail(f"cannot open {yml}")
    if fs.getNode("format").string() != "suture-seq":
        fail(f"{yml}: format is not suture-seq")
    units = fs.getNode("units").string() or "mm"
    frames = fs.getNode("frames")
    if not frames.isSeq():
        fail(f"{yml}: 'frames' is not a sequence")
    o = cv2.FileStorage(out, cv2.FILE_STORAGE_WRITE)
    if not o.isOpened():
        fail(f"cannot write {out}")
    o.write("format", "suture-result")
    o.write("version", 1)
    o.write("units", units)
    o.startWriteStruct("frames", cv2.FileNode_SEQ)
    written = without = 0
    for i in range(frames.size()):
        fr = frames.at(i)
        index = int(fr.getNode("index").real())
        node = fr.getNode("gt_curve")
        curve = None if node.empty() or node.isNone() else node.mat()
        pts = knots = None
        if curve is not None and curve.ndim == 2 and curve.shape[1] == 3 and curve.shape[0] >= 2:
            pts, u = resample(curve.astype(np.float64), SAMPLES)
            if pts is not None:
                # Clamped degree 1: the curve passes through point k at u[k].
                knots = np.concatenate([[0.0, 0.0], u[1:-1], [1.0, 1.0]])[None, :]
        o.startWriteStruct("", cv2.FileNode_MAP)
        o.write("index", index)
        if pts is None:
            o.write("ok", 0)
            without += 1
        else:
            o.write("ok", 1)
            o.write("curve", pts)
            o.write("degree", 1)
            o.write("control_points", pts)
            o.write("weights", np.ones((SAMPLES, 1)))
            o.write("knots", knots)
            written += 1
        o.endWriteStruct()
    o.endWriteStruct()
    o.release()
    print(f"gt_curve_result: {out}: {written} frames with the true centre line, {without} without")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
