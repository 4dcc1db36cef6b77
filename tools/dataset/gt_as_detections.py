#!/usr/bin/env python3
"""Makes a copy of recorded sequences whose recorded detections are their
ground-truth masks (det_left/det_right := gt_mask_left/gt_mask_right), to
measure the tracer and the reconstruction without the detector's errors:

    python3 tools/dataset/gt_as_detections.py OUT_ROOT SEQ...

OUT_ROOT/<name of SEQ>/ holds symbolic links to SEQ's files and a rewritten
sequence.yml. Standard library only; sequence.yml is edited as text (the
project's writers put one key per line), so nothing else in it changes.
"""
import os
import re
import sys


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    root = argv[1]
    for seq in argv[2:]:
        seq = os.path.abspath(seq.rstrip("/"))
        yml = os.path.join(seq, "sequence.yml")
        if not os.path.isfile(yml):
            print(f"gt_as_detections: {yml}: no such file", file=sys.stderr)
            return 2
        out = os.path.join(root, os.path.basename(seq))
        os.makedirs(out, exist_ok=True)
        for name in os.listdir(seq):
            if name == "sequence.yml":
                continue
            link = os.path.join(out, name)
            if not os.path.lexists(link):
                os.symlink(os.path.join(seq, name), link)
        lines = []
        masks = 0
        for line in open(yml, encoding="utf-8"):
            if re.match(r"^\s*det_(left|right):", line):
                continue  # replaced by the masks below
            lines.append(line)
            m = re.match(r"^(\s*)gt_mask_(left|right):\s*(.*)$", line)
            if m:
                lines.append(f"{m.group(1)}det_{m.group(2)}: {m.group(3)}\n")
                masks += 1
        if masks == 0:
            print(f"gt_as_detections: {yml}: no gt_mask_left/right", file=sys.stderr)
            return 1
        with open(os.path.join(out, "sequence.yml"), "w", encoding="utf-8") as f:
            f.writelines(lines)
        print(f"{out}: {masks} masks as detections")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
