#!/usr/bin/env python3
"""Tables III and IV of the tracker (issue 6) from tools/eval/tracking-table.sh's
OUT/<scenario>-<run>.json files (suturebox eval tracking's JSON).

usage: tracking_tables.py OUT
"""
import json
import os
import sys

SCENARIOS = [("tracking-noloop", "no loop"), ("tracking-oneloop", "one loop")]
HEADER = (f"{'trajectory':<10} | {'frames':>6} | {'mean px':>7} | {'max px':>7} | {'coverage %':>10} | "
          f"{'3D mean mm':>10} | {'length err %':>12} | states")


def row(out, scenario, run):
    with open(os.path.join(out, f"{scenario}-{run}.json")) as f:
        d = json.load(f)
    g = d["groups"]["overall"]
    states = d.get("tracking", {}).get("states", {})
    return {
        "frames": g["frames"],
        "mean": g["reprojection"]["mean_px"],
        "max": g["reprojection"]["max_px"],
        "coverage": 100.0 * g["coverage"]["fraction"],
        "mm": g["centre_line"]["model_to_gt_mean_mm"],
        "length": 100.0 * g["length"]["rel_error_mean"],
        "states": ", ".join(f"{k} {v}" for k, v in states.items() if v),
    }


def line(label, r):
    return (f"{label:<10} | {r['frames']:>6} | {r['mean']:>7.3f} | {r['max']:>7.2f} | {r['coverage']:>10.1f} | "
            f"{r['mm']:>10.3f} | {r['length']:>12.2f} | {r['states']}")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    print("Table III: full tracking, the U-Net in the loop (full frame to initialise, tiles along the model while tracking)")
    print(HEADER)
    for scenario, label in SCENARIOS:
        print(line(label, row(out, scenario, "network-full")))
    for scenario, label in SCENARIOS:
        print()
        print(f"Table IV ({label}): ablation on the same full-frame U-Net maps (recorded detections)")
        print(HEADER.replace("trajectory", "mode      "))
        for run in ["none", "mask", "trace", "full"]:
            print(line(run, row(out, scenario, run)))


if __name__ == "__main__":
    main()
