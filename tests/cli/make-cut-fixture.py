#!/usr/bin/env python3
"""make-cut-fixture.py SEQ OUT.yml: a result file whose models are the true
centre lines of SEQ's first three frames (tests/data/endoscope's recording),
moved by hand so that what tools/eval/cut_hidden_result.py must do with them
is known without running it:

    frame 0  the true centre line as it is: kept whole
    frame 1  its second half (by point count) moved 200 mm along x, out of
             both images (the thread keeps 24 px from their edges): cut,
             and the first half kept (a little more: the jump's first 15 px)
    frame 2  all of it moved 200 mm along x: no piece left, written ok: 0

Needs OpenCV's Python module (/usr/bin/python3 on Debian 12).
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "eval"))
from gt_curve_result import close_result, open_result, open_sequence, write_frame  # noqa: E402

SHIFT_MM = np.array([200.0, 0.0, 0.0])


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    fs = open_sequence(argv[1])
    frames = fs.getNode("frames")
    if frames.size() < 3:
        print(f"make-cut-fixture: {argv[1]} has {frames.size()} frames, 3 are needed", file=sys.stderr)
        return 2
    o = open_result(argv[2], fs.getNode("units").string() or "mm")
    for i in range(3):
        fr = frames.at(i)
        curve = fr.getNode("gt_curve").mat().astype(np.float64)
        if i == 1:
            curve[len(curve) // 2:] += SHIFT_MM
        elif i == 2:
            curve += SHIFT_MM
        write_frame(o, int(fr.getNode("index").real()), curve)
    close_result(o)
    print(f"make-cut-fixture: {argv[2]}: 3 models")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
