#!/usr/bin/env bash
# The tracer and the 3D reconstruction (issue 5) on the detector's test set,
# in the layout of the paper's Table II, with both detection modes:
#
#   bash tools/eval/reconstruction-table.sh TEST_ROOT OUT [SUTUREBOX]
#
# TEST_ROOT holds the test split of tools/dataset/make-detector-dataset.sh
# (tiers-300000 .. tiers-300019: 20 scenes of 4 frames, one per tier). For
# every sequence:
#   network:  suturebox detect (the committed U-Net, full frames) writes the
#             probability maps as det_left/det_right, then
#             suturebox reconstruct --detections recorded;
#   gt:       tools/dataset/gt_as_detections.py makes the exact masks the
#             recorded detections, then the same reconstruct;
# and one suturebox eval reconstruction per mode over all sequences:
# OUT/{network,gt}.txt (the tables) and OUT/{network,gt}.json. The 2D traces
# are kept under OUT/<mode>/<seq>.traces/ for inspection. Last, the truth:
# tools/eval/gt_curve_result.py writes every frame's gt_curve as a result
# and the same eval scores it (OUT/truth.txt, OUT/truth.json): the floor a
# model's figures are read against; and the truth cut where it is hidden
# (OUT/truth15.txt, .json); last, both modes split into the frames whose
# truth stays in sight and the rest (OUT/{network,gt}-visible.txt).
set -euo pipefail
root="${1:?usage: reconstruction-table.sh TEST_ROOT OUT [SUTUREBOX]}"
out="${2:?usage: reconstruction-table.sh TEST_ROOT OUT [SUTUREBOX]}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${3:-$here/build/release/firmware_like/suturebox}"
[ -x "$bin" ] || { echo "reconstruction-table: $bin is not built" >&2; exit 2; }
cd "$here" # the default config paths are relative to the repository
seqs=()
for s in "$root"/tiers-3*/; do seqs+=("${s%/}"); done
[ "${#seqs[@]}" -gt 0 ] || { echo "reconstruction-table: no tiers-3* sequences in $root" >&2; exit 2; }
mkdir -p "$out/network-maps" "$out/gt-maps"
python3 tools/dataset/gt_as_detections.py "$out/gt-maps" "${seqs[@]}" > /dev/null
for s in "${seqs[@]}"; do
  n="$(basename "$s")"
  [ -f "$out/network-maps/$n/sequence.yml" ] || "$bin" detect "$s" --out "$out/network-maps/$n" > /dev/null
done
for mode in network gt; do
  mkdir -p "$out/$mode"
  pairs=()
  for s in "${seqs[@]}"; do
    n="$(basename "$s")"
    "$bin" reconstruct "$out/$mode-maps/$n" --detections recorded --out "$out/$mode/$n.yml" \
      --traces "$out/$mode/$n.traces" > "$out/$mode/$n.log"
    pairs+=("$out/$mode-maps/$n" --result "$out/$mode/$n.yml")
  done
  "$bin" eval reconstruction "${pairs[@]}" --json "$out/$mode.json" | tail -n 12 > "$out/$mode.txt"
  echo "== detections: $mode"
  cat "$out/$mode.txt"
done
mkdir -p "$out/truth"
pairs=()
for s in "${seqs[@]}"; do
  n="$(basename "$s")"
  /usr/bin/python3 tools/eval/gt_curve_result.py "$out/gt-maps/$n" "$out/truth/$n.yml" > /dev/null
  pairs+=("$out/gt-maps/$n" --result "$out/truth/$n.yml")
done
"$bin" eval reconstruction "${pairs[@]}" --json "$out/truth.json" | tail -n 12 > "$out/truth.txt"
echo "== the true centre line (gt_curve) scored as the model"
cat "$out/truth.txt"
# The truth cut where it is hidden (> 15 px from every visible gt pixel in
# either image), longest piece kept: what one curve that never strays more
# than the issue's 15 px can reach.
mkdir -p "$out/truth15"
pairs=()
for s in "${seqs[@]}"; do
  n="$(basename "$s")"
  /usr/bin/python3 tools/eval/gt_curve_result.py "$out/gt-maps/$n" "$out/truth15/$n.yml" --max-px 15 > /dev/null
  pairs+=("$out/gt-maps/$n" --result "$out/truth15/$n.yml")
done
"$bin" eval reconstruction "${pairs[@]}" --json "$out/truth15.json" | tail -n 12 > "$out/truth15.txt"
echo "== the true centre line cut where it is more than 15 px from the visible masks"
cat "$out/truth15.txt"
# Both detection modes again, split by whether the truth itself stays within
# 15 px of the visible masks (tools/eval/visible_frames.py): what a protocol
# scoring only scenes with the thread in sight all along would give.
for mode in network gt; do
  python3 tools/eval/visible_frames.py "$out/truth.json" "$out/$mode.json" > "$out/$mode-visible.txt"
  echo "== detections: $mode, frames in sight and the rest"
  cat "$out/$mode-visible.txt"
done
