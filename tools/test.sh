#!/usr/bin/env bash
# The README's test command: installs what is needed on a fresh Debian 12
# machine, then builds and runs every test the way CI does:
#   1. debug build with AddressSanitizer + UndefinedBehaviorSanitizer and
#      EIGEN_RUNTIME_NO_MALLOC, all tests (the tree is removed afterwards:
#      it is the largest; SB_KEEP_DEBUG_BUILD=1 keeps it);
#   2. release build (what the rig runs), all tests, a quick benchmark run,
#      the mutation check (tests/mutation: each hand-written mutant of the
#      safety-critical code, built in a scratch copy, must make CTest fail)
#      and the detector's smoke training (tests/training/smoke-training.sh);
#   3. aarch64 cross build of the OpenCV-free libraries and their tests, run
#      under qemu-user;
#   4. the drivers (SocketCAN, /dev/watchdog, V4L2) against Debian's real
#      kernel in a qemu VM (tools/vm/kernel-tests.sh: vcan, softdog, vivid).
# After each CTest run, tools/check-ctest-entries.py checks that every CTest
# entry of a Catch2 binary runs exactly the test case it names (an entry
# whose filter matches nothing would otherwise pass without running).
# Exits non-zero when anything fails.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash tools/setup-debian.sh

# Disk: the debug tree takes about 2.1 GB once its tests have run (ASan
# test binaries with compressed debug information, and the tests' output;
# 2.8 GB without the compression), the release tree about 1.1 GB. A CI run
# once failed half-way with "No space left on device", so every stage
# prints what is free, and the debug tree is removed once its tests have
# passed (SB_KEEP_DEBUG_BUILD=1 keeps it, for a developer who wants to
# rerun it).
free_mb() { df -Pm . | awk 'NR == 2 {print $4}'; }
disk_free() { echo "disk: $(free_mb) MB free under $(pwd)"; }
need_mb=3000 # the debug tree at its largest, with room to spare
if [ "$(free_mb)" -lt "$need_mb" ]; then
  echo "tools/test.sh: warning: $(free_mb) MB free under $(pwd), the stages need about ${need_mb} MB;" \
       "a stage may fail with 'No space left on device'" >&2
fi

echo "== debug (ASan + UBSan) =="
disk_free
cmake --workflow --preset debug
python3 tools/check-ctest-entries.py build/debug
# The input fuzz under the sanitizers too: a heap overflow on a bad file that
# does not crash the release binary is a report here.
python3 tests/fuzz/fuzz-inputs.py build/debug/firmware_like/suturebox build/debug/fuzz-inputs
if [ "${SB_KEEP_DEBUG_BUILD:-0}" != 1 ]; then
  echo "removing build/debug ($(du -sm build/debug | cut -f1) MB; SB_KEEP_DEBUG_BUILD=1 keeps it)"
  rm -rf build/debug
fi

echo "== release =="
disk_free
cmake --workflow --preset release
python3 tools/check-ctest-entries.py build/release
build/release/firmware_like/suturebox bench --ci > build/release/bench.json

echo "== fuzz: mutants of every file kind through every command that reads it (no signal, no hang, no data lost) =="
disk_free
python3 tests/fuzz/fuzz-inputs.py build/release/firmware_like/suturebox build/release/fuzz-inputs

echo "== mutation check (hand-written mutants of the safety-critical code must fail CTest) =="
disk_free
python3 tests/mutation/check-mutants.py

echo "== detector smoke training (simulator -> labels -> PyTorch -> ONNX -> C++ detector) =="
disk_free
bash tests/training/smoke-training.sh build/release/firmware_like/suturebox build/release/smoke-training

echo "== aarch64 cross build (OpenCV-free libraries), tests under qemu-user =="
disk_free
cmake --workflow --preset aarch64
python3 tools/check-ctest-entries.py build/aarch64

echo "== drivers against a real kernel (qemu VM: vcan, softdog, vivid) =="
disk_free
bash tools/vm/kernel-tests.sh build/release

echo "tools/test.sh: all stages passed"
