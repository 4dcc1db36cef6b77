#!/usr/bin/env bash
# The README's test command: installs what is needed on a fresh Debian 12
# machine, then builds and runs every test the way CI does:
#   1. debug build with AddressSanitizer + UndefinedBehaviorSanitizer and
#      EIGEN_RUNTIME_NO_MALLOC, all tests;
#   2. release build (what the rig runs), all tests, a quick benchmark run,
#      and the detector's smoke training (tests/training/smoke-training.sh);
#   3. aarch64 cross build of the OpenCV-free libraries and their tests, run
#      under qemu-user;
#   4. the drivers (SocketCAN, /dev/watchdog, V4L2) against Debian's real
#      kernel in a qemu VM (tools/vm/kernel-tests.sh: vcan, softdog, vivid).
# Exits non-zero when anything fails.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash tools/setup-debian.sh

echo "== debug (ASan + UBSan) =="
cmake --workflow --preset debug

echo "== release =="
cmake --workflow --preset release
build/release/firmware_like/suturebox bench --ci > build/release/bench.json

echo "== detector smoke training (simulator -> labels -> PyTorch -> ONNX -> C++ detector) =="
bash tests/training/smoke-training.sh build/release/firmware_like/suturebox build/release/smoke-training

echo "== aarch64 cross build (OpenCV-free libraries), tests under qemu-user =="
cmake --workflow --preset aarch64

echo "== drivers against a real kernel (qemu VM: vcan, softdog, vivid) =="
bash tools/vm/kernel-tests.sh build/release

echo "tools/test.sh: all stages passed"
