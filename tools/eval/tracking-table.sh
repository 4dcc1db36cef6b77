#!/usr/bin/env bash
# The tracker (issue 6) on the simulator's tracking scenarios, in the layout
# of the paper's Tables III and IV:
#
#   bash tools/eval/tracking-table.sh OUT [SUTUREBOX] [SEED...]
#
# For each scenario (tracking-noloop, tracking-oneloop) and seed (default
# 400001 400002 400003; never used by the detector's dataset, whose seeds
# are 100000-300019): `suturebox sim generate` records 30 frames, `suturebox
# detect` runs the committed U-Net on every full frame (det_left/det_right).
# Then, per scenario, over all its seeds:
#   Table III  track --mode full --detections network: the U-Net in the
#              loop as on the rig (the full frame to initialise, tiles along
#              the model while tracking);
#   Table IV   track --mode none|mask|trace|full --detections recorded: the
#              ablation, every mode on the same full-frame maps;
# each scored by one `suturebox eval tracking` (OUT/<scenario>-<run>.json,
# .txt). OUT/tables.txt holds both tables (tools/eval/tracking_tables.py).
set -euo pipefail
out="${1:?usage: tracking-table.sh OUT [SUTUREBOX] [SEED...]}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${2:-$here/build/release/firmware_like/suturebox}"
shift $(( $# >= 2 ? 2 : 1 ))
seeds=("$@")
[ "${#seeds[@]}" -gt 0 ] || seeds=(400001 400002 400003)
[ -x "$bin" ] || { echo "tracking-table: $bin is not built" >&2; exit 2; }
cd "$here" # the default config paths are relative to the repository
mkdir -p "$out"
for scenario in tracking-noloop tracking-oneloop; do
  for seed in "${seeds[@]}"; do
    seq="$out/seq/$scenario-$seed"
    if [ ! -f "$seq-det/sequence.yml" ]; then
      "$bin" sim generate --scenario "$scenario" --seed "$seed" --out "$seq" > /dev/null
      "$bin" detect "$seq" --out "$seq-det" > /dev/null
    fi
  done
  for run in network-full none mask trace full; do
    mode="${run#network-}"
    detections=recorded
    [ "$run" = network-full ] && detections=network
    pairs=()
    for seed in "${seeds[@]}"; do
      seq="$out/seq/$scenario-$seed-det"
      result="$out/results/$scenario-$seed-$run.yml"
      mkdir -p "$out/results"
      "$bin" track "$seq" --out "$result" --mode "$mode" --detections "$detections" > "${result%.yml}.txt"
      pairs+=("$seq" --result "$result")
    done
    "$bin" eval tracking "${pairs[@]}" --json "$out/$scenario-$run.json" > "$out/$scenario-$run.txt"
  done
done
python3 tools/eval/tracking_tables.py "$out" | tee "$out/tables.txt"
