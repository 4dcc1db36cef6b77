#!/usr/bin/env python3
"""same-figures.py REC.json TRK.json: passes when `eval tracking`'s JSON is
`eval reconstruction`'s on the same input plus the `tracking` object (and its
own format name), and `eval reconstruction`'s has no `tracking` object."""
import json
import sys

rec = json.load(open(sys.argv[1]))
trk = json.load(open(sys.argv[2]))
if "tracking" in rec:
    sys.exit(f"{sys.argv[1]}: eval reconstruction's JSON has a tracking object")
if "tracking" not in trk:
    sys.exit(f"{sys.argv[2]}: eval tracking's JSON has no tracking object")
del trk["tracking"]
if rec.pop("format") != "suturebox-eval-reconstruction" or trk.pop("format") != "suturebox-eval-tracking":
    sys.exit("unexpected format names")
if rec != trk:
    sys.exit("the figures of eval tracking and eval reconstruction differ")
print("same figures")
