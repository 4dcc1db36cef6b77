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
import sys

import cv2
import numpy as np

from gt_curve_result import (SAMPLES, close_result, distance_to_thread, fail, longest_piece, open_result, open_sequence,
                             pixel_distance, projections, resample, take_max_px, write_frame)

THRESHOLD = 77  # the tracer's probability threshold (0.3 x 255)


def main(argv):
    argv, max_px = take_max_px(argv, 3, 15.0)
    if argv is None:
        print(__doc__, file=sys.stderr)
        return 2
    seq, result, out = argv[1], argv[2], argv[3]
    fs = open_sequence(seq)
    mats = projections(seq, fs)
    frames = fs.getNode("frames")
    by_index = {int(frames.at(i).getNode("index").real()): frames.at(i) for i in range(frames.size())}
    rs = cv2.FileStorage(result, cv2.FILE_STORAGE_READ)
    if not rs.isOpened() or rs.getNode("format").string() != "suture-result":
        fail(f"{result}: not a suture-result file")
    o = open_result(out, rs.getNode("units").string() or "mm")
    rframes = rs.getNode("frames")
    # Every model read is one of: kept whole (nowhere far), cut to its
    # longest piece, or dropped (no piece of two points or more is left).
    whole = cut = dropped = 0
    for i in range(rframes.size()):
        rf = rframes.at(i)
        index = int(rf.getNode("index").real())
        curve = rf.getNode("curve").mat() if int(rf.getNode("ok").real()) else None
        if curve is not None and index not in by_index:
            fail(f"{result}: frame index {index} is not in {seq}")
        piece = None
        if curve is not None:
            dense, _ = resample(curve.astype(np.float64), 5 * SAMPLES)
            if dense is not None:
                far = np.zeros(len(dense), bool)
                for key, P in zip(("det_left", "det_right"), mats):
                    far |= pixel_distance(distance_to_thread(seq, by_index[index], key, THRESHOLD), dense, P) > max_px
                piece = longest_piece(dense, far)
            if piece is None:
                dropped += 1
            elif far.any():
                cut += 1
            else:
                whole += 1
        write_frame(o, index, piece)
    close_result(o)
    print(f"cut_hidden_result: {out}: {whole + cut + dropped} models: {whole} whole, {cut} cut, {dropped} with no "
          f"piece left within {max_px:g} px; {whole + cut} written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
