#!/usr/bin/env python3
"""Cuts every model of a result file where it runs more than X px from
every thread pixel of the sequence's detection maps (det_left/det_right,
probability >= 0.3) in either image, keeping the longest piece:

    /usr/bin/python3 tools/eval/cut_hidden_result.py SEQ RESULT.yml OUT.yml [--max-px X]

X defaults to 15 (issue 5's bound on the reprojection error). What it is
for: to measure, after the fact, what a reconstruction that stopped at an
occluder instead of bridging it would score (`suturebox eval reconstruction
SEQ --result OUT.yml`); the product does not cut its models (the tracker
and the tail measurement need the thread beyond an occluder). The cut
models are written as degree-1 NURBS through 200 points, as
tools/eval/gt_curve_result.py writes the truth.
"""
import os
import sys

import cv2
import numpy as np

from gt_curve_result import SAMPLES, fail, longest_piece, projections, resample

THRESHOLD = 77  # the tracer's probability threshold (0.3 x 255)


def map_distance(seq, frame, key):
    name = frame.getNode(key).string()
    if not name:
        fail(f"{seq}: frame {int(frame.getNode('index').real())} has no {key}")
    det = cv2.imread(os.path.join(seq, name), cv2.IMREAD_GRAYSCALE)
    if det is None:
        fail(f"{seq}: cannot read {name}")
    return cv2.distanceTransform((det < THRESHOLD).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def main(argv):
    max_px = 15.0
    if len(argv) == 6 and argv[4] == "--max-px":
        try:
            max_px = float(argv[5])
        except ValueError:
            fail(f"--max-px needs a number, got {argv[5]!r}")
        argv = argv[:4]
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    seq, result, out = argv[1], argv[2], argv[3]
    fs = cv2.FileStorage(os.path.join(seq, "sequence.yml"), cv2.FILE_STORAGE_READ)
    if not fs.isOpened() or fs.getNode("format").string() != "suture-seq":
        fail(f"{seq}: no suture-seq sequence.yml")
    mats = projections(seq, fs)
    frames = fs.getNode("frames")
    by_index = {int(frames.at(i).getNode("index").real()): frames.at(i) for i in range(frames.size())}
    rs = cv2.FileStorage(result, cv2.FILE_STORAGE_READ)
    if not rs.isOpened() or rs.getNode("format").string() != "suture-result":
        fail(f"{result}: not a suture-result file")
    o = cv2.FileStorage(out, cv2.FILE_STORAGE_WRITE)
    if not o.isOpened():
        fail(f"cannot write {out}")
    o.write("format", "suture-result")
    o.write("version", 1)
    o.write("units", rs.getNode("units").string() or "mm")
    o.startWriteStruct("frames", cv2.FileNode_SEQ)
    rframes = rs.getNode("frames")
    cut = kept = 0
    for i in range(rframes.size()):
        rf = rframes.at(i)
        index = int(rf.getNode("index").real())
        o.startWriteStruct("", cv2.FileNode_MAP)
        o.write("index", index)
        curve = rf.getNode("curve").mat() if int(rf.getNode("ok").real()) else None
        if curve is not None and index not in by_index:
            fail(f"{result}: frame index {index} is not in {seq}")
        piece = None
        if curve is not None:
            dense, _ = resample(curve.astype(np.float64), 5 * SAMPLES)
            if dense is not None:
                far = np.zeros(len(dense), bool)
                for key, P in zip(("det_left", "det_right"), mats):
                    dt = map_distance(seq, by_index[index], key)
                    h = np.c_[dense, np.ones(len(dense))] @ P.T
                    uv = h[:, :2] / h[:, 2:3]
                    x = np.clip(np.round(uv[:, 0]).astype(int), 0, dt.shape[1] - 1)
                    y = np.clip(np.round(uv[:, 1]).astype(int), 0, dt.shape[0] - 1)
                    far |= dt[y, x] > max_px
                cut += int(far.any())
                piece = longest_piece(dense, far)
        if piece is None:
            o.write("ok", 0)
        else:
            pts, u = resample(piece, SAMPLES)
            o.write("ok", 1)
            o.write("curve", pts)
            o.write("degree", 1)
            o.write("control_points", pts)
            o.write("weights", np.ones((SAMPLES, 1)))
            o.write("knots", np.concatenate([[0.0, 0.0], u[1:-1], [1.0, 1.0]])[None, :])
            kept += 1
        o.endWriteStruct()
    o.endWriteStruct()
    o.release()
    print(f"cut_hidden_result: {out}: {kept} models, {cut} of them cut")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
