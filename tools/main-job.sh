#!/usr/bin/env bash
# The README's main-job command: installs what is needed on a fresh Debian 12
# machine, builds the release binary and runs the main job.
#
# The main job is the tail-shortening task (module 5) on the simulated rig:
# `suturebox run --start --seed 4` (--start: the operator's start is given
# on the command line; without it the task waits for the operator), one trial in lockstep with the U-Net, the
# tracker and the state machine in the loop, its progress and its outcome
# (seed 4 is one the machine succeeds on; `run --trials N` gives the
# success rate). Then the perception pipeline on its own, as before:
# `suturebox demo`, which writes a
# synthetic recorded sequence, reconstructs the thread from it through
# rectified stereo geometry and NURBS fitting, writes result.yml and checks it
# against the ground truth; then the simulated rig records the start of a
# tail-shortening trial (`suturebox sim generate --scenario tailshorten`) and
# the learned detector runs on it (`suturebox detect`, `suturebox eval detection`)
# and the thread is reconstructed from its maps (`suturebox reconstruct`,
# `suturebox eval reconstruction`) and tracked with the detector in the loop
# (`suturebox track`, `suturebox eval tracking`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash tools/setup-debian.sh
cmake --preset release
cmake --build --preset release --target suturebox
out="${1:-out}"
mkdir -p "$out"
rm -f "$out/trial-run-log.csv"
build/release/firmware_like/suturebox run --start --seed 4 --log "$out/trial-run-log.csv" --report "$out/trial.json"
build/release/firmware_like/suturebox demo --out "$out/demo"
build/release/firmware_like/suturebox sim generate --scenario tailshorten --seed 1 --out "$out/sim-tailshorten"
# Module 1 on that recording: the committed U-Net's probability maps
# (det_left/det_right), scored against the simulator's exact masks.
build/release/firmware_like/suturebox detect "$out/sim-tailshorten" --out "$out/sim-tailshorten-detected"
build/release/firmware_like/suturebox eval detection "$out/sim-tailshorten" --json "$out/sim-tailshorten-detection.json"
# Modules 2-3 on the detector's maps: the 2D tracer and the 3D thread model of
# every frame on its own (result.yml), scored against the simulator's ground
# truth, with overlays of the reprojected model for a person to look at.
build/release/firmware_like/suturebox reconstruct "$out/sim-tailshorten-detected" --detections recorded \
  --out "$out/sim-tailshorten-result.yml"
build/release/firmware_like/suturebox eval reconstruction "$out/sim-tailshorten-detected" \
  --result "$out/sim-tailshorten-result.yml" --json "$out/sim-tailshorten-reconstruction.json" \
  --overlays "$out/sim-tailshorten-overlays"
# Module 4: the thread tracked through the recording with the U-Net in the
# loop, as on the rig (the full frame to initialise, tiles along the model
# while tracking), scored the same way and with the tracker's states.
build/release/firmware_like/suturebox track "$out/sim-tailshorten-detected" --detections network \
  --out "$out/sim-tailshorten-tracked.yml"
build/release/firmware_like/suturebox eval tracking "$out/sim-tailshorten-detected" \
  --result "$out/sim-tailshorten-tracked.yml" --json "$out/sim-tailshorten-tracking.json" \
  --overlays "$out/sim-tailshorten-tracking-overlays"
