#!/usr/bin/env bash
# Smoke test of the U-Net trainer and exporter (CI runs this).
#   bash tools/train/smoke.sh DATA_ROOT OUT_DIR
# Trains 5 steps (batch 4) on DATA_ROOT/train, validates on DATA_ROOT/val,
# exports OUT_DIR/thread-unet.onnx + thread-unet.yml and checks OpenCV dnn
# against PyTorch. SMOKE_LABEL_SOURCE=label|gt picks the training masks
# (default label; the simulator's raw sequences need gt); SMOKE_ARCH=unet|halfres
# the architecture (default unet). PYTHON overrides
# the interpreter (default /usr/bin/python3, which carries torch and cv2).
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: bash tools/train/smoke.sh DATA_ROOT OUT_DIR" >&2
  exit 2
fi
data=$1
out=$2
py=${PYTHON:-/usr/bin/python3}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
label_source=${SMOKE_LABEL_SOURCE:-label}
arch=${SMOKE_ARCH:-unet}
mkdir -p "$out"
"$py" "$here/train.py" --data "$data" --out "$out/run" --label-source "$label_source" \
  --arch "$arch" --steps 5 --batch 4 --log-every 1 --val-every 5 --val-crops 64 --threads 2
"$py" "$here/export.py" --checkpoint "$out/run/checkpoint.pt" --out "$out/thread-unet.onnx" \
  --data "$data" --label-source "$label_source" --threads 2
test -s "$out/thread-unet.onnx"
test -s "$out/thread-unet.yml"
echo "smoke OK: $out/thread-unet.onnx"
