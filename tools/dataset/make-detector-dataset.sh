#!/usr/bin/env bash
# Generates the detector's dataset from the simulated rig (issue 4): every
# sequence is rendered by `suturebox sim generate`, labelled from its UV
# images by `suturebox label` (LUV), and kept without the UV images.
#
#   bash tools/dataset/make-detector-dataset.sh OUT_ROOT [SUTUREBOX]
#
# OUT_ROOT/{train,val,test}/<scenario>-<seed>/ are ordinary sequences with
# left/right, label_left/right (training labels), gt_mask_left/right (exact
# masks: validation and evaluation only) and tier. Splits never share a seed
# or a scene: train seeds start at 100000, val at 200000, test at 300000.
#
#   train: tiers 120 x 4 frames (120 scenes per tier) and 15 x 4 frames of
#          each of tracking-noloop, tracking-oneloop, tailshorten (one frame a
#          second): 660 stereo frames = 1320 images, the paper's count.
#   val:   tiers 10 x 4, and 3 x 4 of each of the other three: 76 frames.
#   test:  tiers 20 x 4: 20 stereo scenes per tier, for `suturebox eval detection`.
#
# Environment: JOBS (parallel generators, default 2); SCALE=smoke makes a
# handful of frames per split (CI's smoke training). The dataset is
# regenerated, never committed; the same command gives the same files.
set -euo pipefail
root="${1:?usage: make-detector-dataset.sh OUT_ROOT [SUTUREBOX]}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${2:-$here/build/release/firmware_like/suturebox}"
jobs="${JOBS:-2}"
[ -x "$bin" ] || { echo "make-detector-dataset: $bin is not built" >&2; exit 2; }
# A private copy of the binary: a rebuild during the run cannot swap it.
mkdir -p "$root/.bin"
cp "$bin" "$root/.bin/suturebox"
bin="$root/.bin/suturebox"

# split scenario count frames fps seed0
if [ "${SCALE:-full}" = smoke ]; then
  plan=("train tiers 1 4 0 100000" "val tiers 1 2 0 200000" "test tiers 1 4 0 300000")
else
  plan=("train tiers 120 4 0 100000"
        "train tracking-noloop 15 4 1 110000"
        "train tracking-oneloop 15 4 1 120000"
        "train tailshorten 15 4 1 130000"
        "val tiers 10 4 0 200000"
        "val tracking-noloop 3 4 1 210000"
        "val tracking-oneloop 3 4 1 220000"
        "val tailshorten 3 4 1 230000"
        "test tiers 20 4 0 300000")
fi

mkdir -p "$root/.raw"
tasks="$root/.tasks"
: > "$tasks"
for line in "${plan[@]}"; do
  read -r split scenario count frames fps seed0 <<< "$line"
  for ((k = 0; k < count; ++k)); do
    echo "$split $scenario $frames $fps $((seed0 + k))" >> "$tasks"
  done
done

one() {
  set -euo pipefail
  local split="$1" scenario="$2" frames="$3" fps="$4" seed="$5"
  local name="$scenario-$seed" raw="$root/.raw/$scenario-$seed" out="$root/$split/$scenario-$seed"
  [ -f "$out/sequence.yml" ] && return 0   # resumable: finished sequences are kept
  local fps_arg=()
  [ "$fps" != 0 ] && fps_arg=(--fps "$fps")
  rm -rf "$raw" "$out"
  "$bin" sim generate --scenario "$scenario" --seed "$seed" --frames "$frames" "${fps_arg[@]}" --out "$raw" > "$raw.log"
  "$bin" label "$raw" --out "$out" --no-uv --json "$out.label.json" > "$raw.label.log"
  rm -rf "$raw" "$raw.log" "$raw.label.log"
  echo "$split/$name"
}
export -f one
export root bin
if ! xargs -P "$jobs" -L 1 bash -c 'one "$@"' _ < "$tasks"; then
  echo "make-detector-dataset: some sequences failed (see above); run the same command again to finish them" >&2
  exit 1
fi
rm -rf "$root/.raw" "$root/.bin" "$tasks"
echo "make-detector-dataset: $(find "$root" -name sequence.yml | wc -l) sequences in $root"
