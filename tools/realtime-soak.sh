#!/usr/bin/env bash
# Real-time soak: simulated tail-shortening trials in real time
# (`suturebox run --realtime --start`), back to back, for at least MINUTES
# of wall time, perception and the simulated world loading both cores as in
# any real-time trial. Counts the safety stops (a real-time trial on the
# simulated rig has no fault of its own: every stop is a false one) and
# prints each trial's start-up calibration and fast-group wake-up figures.
#
#   tools/realtime-soak.sh [MINUTES (10)] [FIRST_SEED (12001)] [BINARY]
set -euo pipefail
minutes="${1:-10}"
seed="${2:-12001}"
bin="${3:-build/release/firmware_like/suturebox}"
[ -x "$bin" ] || { echo "realtime-soak: $bin is not built" >&2; exit 2; }
end=$(( $(date +%s) + 60 * minutes ))
trials=0 successes=0 stops=0 refused=0
while [ "$(date +%s)" -lt "$end" ]; do
  out="$("$bin" run --realtime --start --seed "$seed" < /dev/null 2>&1 || true)"
  trials=$((trials + 1))
  grep -q "^trial seed $seed: SUCCESS" <<< "$out" && successes=$((successes + 1))
  safety="$(grep -o 'safety: [^;]*' <<< "$out" | head -1)"
  if grep -q "real time refused" <<< "$out"; then refused=$((refused + 1)); safety="refused"; fi
  [ "$safety" != "safety: none" ] && [ "$safety" != "refused" ] && stops=$((stops + 1))
  cal="$(grep -o 'woke up to [0-9.]* ms late (p99 [0-9.]* ms' <<< "$out" | head -1)"
  fast="$(grep -o 'fast group: .*' <<< "$out" | head -1)"
  wall="$(grep -o 'threads ran [0-9.]* s' <<< "$out" | head -1)"
  echo "seed $seed: ${safety:-no safety line}; ${wall}; calibration ${cal}; ${fast}"
  seed=$((seed + 1))
done
echo "realtime-soak: $trials trials in $minutes+ min, $successes succeeded, $stops safety stops, $refused refused at start-up"
[ "$stops" -eq 0 ] && [ "$refused" -eq 0 ]
