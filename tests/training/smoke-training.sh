#!/usr/bin/env bash
# CI's smoke training of the detector (issue 4): the whole chain on a
# handful of images, so a change that breaks any link of it fails CI:
#   simulator -> LUV labels -> PyTorch training (5 steps) -> ONNX export
#   (checked against OpenCV dnn) -> the C++ NetworkDetector loading it in
#   `suturebox detect` and `suturebox eval detection`.
# It does not train the real model (models/MODEL_CARD.md says how).
#
#   bash tests/training/smoke-training.sh SUTUREBOX OUT_DIR
set -euo pipefail
bin="$(realpath "${1:?usage: smoke-training.sh SUTUREBOX OUT_DIR}")"
out="${2:?usage: smoke-training.sh SUTUREBOX OUT_DIR}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
rm -rf "$out"
mkdir -p "$out"
out="$(realpath "$out")"

SCALE=smoke JOBS=2 bash "$here/tools/dataset/make-detector-dataset.sh" "$out/data" "$bin"
bash "$here/tools/train/smoke.sh" "$out/data" "$out/model"

# A detector config like firmware_like/config/detector.yml, on the smoke model.
sed 's|model: "../../models/thread-unet.yml"|model: "model/thread-unet.yml"|' \
  "$here/firmware_like/config/detector.yml" > "$out/detector.yml"
grep -q 'model: "model/thread-unet.yml"' "$out/detector.yml"

seq="$out/data/test/tiers-300000"
"$bin" detect "$seq" --out "$out/detected" --config "$out/detector.yml"
"$bin" check-seq "$out/detected" | grep -q "recorded detections: 4 frames"
"$bin" eval detection "$seq" --json "$out/eval.json" --config "$out/detector.yml"
grep -q '"network"' "$out/eval.json"

# The half-resolution architecture (tools/train/unet.py, --arch halfres):
# trained, exported, checked against OpenCV dnn and run by the C++ detector.
SMOKE_ARCH=halfres bash "$here/tools/train/smoke.sh" "$out/data" "$out/model-halfres"
grep -q '^arch: halfres' "$out/model-halfres/thread-unet.yml"
sed 's|model/thread-unet.yml|model-halfres/thread-unet.yml|' "$out/detector.yml" > "$out/detector-halfres.yml"
"$bin" detect "$seq" --out "$out/detected-halfres" --config "$out/detector-halfres.yml"
"$bin" check-seq "$out/detected-halfres" | grep -q "recorded detections: 4 frames"
echo "smoke-training: OK ($out)"
