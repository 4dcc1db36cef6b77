#!/usr/bin/env python3
"""Table II's reprojection figures over the frames whose thread is in sight
all along, and over the rest:

    python3 tools/eval/visible_frames.py TRUTH.json MODEL.json [--max-px X]

TRUTH.json is `suturebox eval reconstruction --json` of the true centre line
scored as the model (tools/eval/gt_curve_result.py; reconstruction-table.sh
writes it as OUT/truth.json), MODEL.json the same eval of a reconstruction
of the same sequences. A frame is "in sight" when the truth itself comes
within X px (default 15, issue 5's bound on the max) of the visible gt masks
all along: elsewhere the thread runs hidden (behind the pad, under the tool)
and a model that follows it scores what the truth scores there. For both
groups: frames, mean and max reprojection error, gt coverage, pooled as the
eval pools them (sums over the frames' points and pixels). What it is for:
the figures a protocol that scores only visible scenes would give, beside
the official ones; it does not replace them.
"""
import json
import sys


def frames(path):
    with open(path) as f:
        doc = json.load(f)
    pairs = doc["pairs"]
    out = {}
    for fr in doc["frames"]:
        pair = pairs[fr["pair"]]
        name = pair["sequence"] if isinstance(pair, dict) else pair
        # The sequence's own name: the modes score copies of it in other folders.
        out[(name.rstrip("/").split("/")[-1], fr["index"])] = fr
    return out


def pooled(group):
    scored = [f for f in group if f.get("status") == "scored"]
    points = sum(f["reprojection_points"] for f in scored)
    pixels = sum(f["gt_pixels"] for f in scored)
    mean = sum(f["reprojection_mean_px"] * f["reprojection_points"] for f in scored) / points if points else float("nan")
    worst = max((f["reprojection_max_px"] for f in scored), default=float("nan"))
    coverage = sum(f["gt_pixels_covered"] for f in scored) / pixels if pixels else float("nan")
    return len(group), len(scored), mean, worst, coverage


def main(argv):
    max_px = 15.0
    if "--max-px" in argv:
        i = argv.index("--max-px")
        try:
            max_px = float(argv[i + 1])
        except (IndexError, ValueError):
            print(__doc__, file=sys.stderr)
            return 2
        del argv[i : i + 2]
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        truth, model = frames(argv[1]), frames(argv[2])
    except (OSError, ValueError, KeyError) as e:
        print(f"visible_frames: {e}", file=sys.stderr)
        return 2
    if set(truth) != set(model):
        print("visible_frames: the two files do not score the same frames", file=sys.stderr)
        return 2
    for key, fr in truth.items():
        if fr.get("status") == "scored" and ("gt_pixels" not in fr or "gt_pixels" not in model[key]):
            print("visible_frames: a frame lacks gt_pixels (an eval older than this script)", file=sys.stderr)
            return 2
    in_sight = [k for k in truth if truth[k].get("status") == "scored" and truth[k]["reprojection_max_px"] <= max_px]
    hidden = [k for k in truth if k not in set(in_sight)]
    print(f"frames whose true centre line stays within {max_px:g} px of the visible gt masks, and the rest:")
    print("group      | frames | scored | mean px | max px | coverage %")
    for label, keys in (("in sight", in_sight), ("hidden", hidden)):
        n, scored, mean, worst, coverage = pooled([model[k] for k in keys])
        print(f"{label:<10} | {n:>6} | {scored:>6} | {mean:>7.3f} | {worst:>6.2f} | {100.0 * coverage:>10.1f}")
    names = sorted(f"{k[0]} f{k[1]}" for k in hidden)
    print("hidden: " + (", ".join(names) if names else "none"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
