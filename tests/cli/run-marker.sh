#!/usr/bin/env bash
# run-marker.sh CASE BIN SCRATCH RUN_ARGS...
#
# `suturebox run --start --run-marker PATH`, as the rig's systemd unit runs
# it (stdin not a terminal: /dev/null unless a case gives a script): a run
# that ends through its own code removes its marker; a run killed mid-task
# leaves it; and a run that finds a marker in place (a restart after the
# crash) is held whatever --start or the operator's stdin says: the arm
# stays disabled, the task idle, nothing is commanded, the exit code is 4,
# and the marker stays for a person to remove. RUN_ARGS are the config
# options every run gets.
set -u
case_name="$1" bin="$2" scratch="$3"
shift 3
run_args=("$@")
dir="$scratch/$case_name"
rm -rf "$dir" # this script's own scratch folder
mkdir -p "$dir"
marker="$dir/run-active"
fail() { echo "run-marker $case_name: FAIL: $*"; exit 1; }
# expect WANT_RC REGEX... -- CMD...: the exit code and a line of the output
# per regex; CMD's stdin is $stdin_text (printf %b), nothing when empty.
stdin_text=""
expect() {
  local want="$1" regexes=() out rc
  shift
  while [ "$1" != "--" ]; do regexes+=("$1"); shift; done
  shift
  out="$(printf '%b' "$stdin_text" | "$@" 2>&1)"; rc=$?
  printf '%s\n' "$out" | tail -8
  [ "$rc" -eq "$want" ] || fail "exit $rc, wanted $want: $*"
  for r in "${regexes[@]}"; do printf '%s\n' "$out" | grep -Eq -- "$r" || fail "output does not match /$r/"; done
}
# The held run's figures: the machine never left idle, the arm never enabled, no goal sent.
held_regexes=("held: the arm disabled, no operator start is taken"
              "^trial seed 4: HELD\. final state idle"
              "cause: not started: held by its run marker, no operator start was taken"
              "safety: none; commands sent 0, refused 0"
              "^  held: the arm DISABLED, the task idle$")

case "$case_name" in
held_by_stale_marker)
  printf 'suturebox run\npid 99999\nstarted 2026-01-01T00:00:00Z\n' > "$marker"
  cp "$marker" "$dir/marker.copy"
  expect 4 "held: a run marker is in place at $marker \(suturebox run, pid 99999, started 2026-01-01T00:00:00Z\)" \
         "remove $marker to allow a start" "${held_regexes[@]}" -- \
         "$bin" run --start --seed 4 --seconds 2 --run-marker "$marker" "${run_args[@]}"
  cmp -s "$marker" "$dir/marker.copy" || fail "the stale marker changed or went away"
  ;;
held_whatever_the_operator_says)
  # --start, and an operator script that starts, resets and starts again:
  # every command but the quit is refused, and the quit ends the held run.
  printf 'suturebox run\npid 99999\nstarted 2026-01-01T00:00:00Z\n' > "$marker"
  stdin_text='start\n@0.3 reset\n@0.5 s\n@1 quit\n'
  expect 4 "^operator: held: the run marker is in place, so no start is taken" \
         "^ +0\.00 s  operator: start refused: the run is held" \
         "^ +0\.50 s  operator: start refused: the run is held" \
         "^ +0\.30 s  operator: reset refused: the run is held" \
         "^ +[0-9.]+ s  held, no start taken " "${held_regexes[@]}" -- \
         "$bin" run --start --seed 4 --seconds 5 --run-marker "$marker" "${run_args[@]}"
  stdin_text=""
  [ -f "$marker" ] || fail "the held run removed the marker"
  ;;
clean_end_removes_marker)
  # 2 simulated seconds end before the task is done (exit 1): an end through the run's own code.
  expect 1 "the operator's start at 0 s \(--start\)" "cause: not finished within the time limit, in [a-z_]+$" -- \
         "$bin" run --start --seed 4 --seconds 2 --run-marker "$marker" "${run_args[@]}"
  [ ! -e "$marker" ] || fail "the marker is still there after a clean end"
  ;;
killed_run_holds_the_restart)
  # A run killed with SIGKILL while the arm lifts (the progress shows lift):
  # no code of its own runs, so the marker stays, naming it; the restart is held.
  "$bin" run --start --seed 4 --seconds 90 --run-marker "$marker" "${run_args[@]}" < /dev/null > "$dir/first.out" 2>&1 &
  pid=$!
  for _ in $(seq 1 1200); do
    grep -Eq '^ +[0-9.]+ s  lift ' "$dir/first.out" && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  grep -Eq '^ +[0-9.]+ s  lift ' "$dir/first.out" || { kill -KILL "$pid" 2>/dev/null; cat "$dir/first.out"; fail "the first run never lifted"; }
  echo "killing pid $pid at: $(grep -E '^ +[0-9.]+ s  ' "$dir/first.out" | tail -1)"
  kill -KILL "$pid"
  wait "$pid"
  [ -f "$marker" ] || fail "the killed run left no marker"
  grep -qx "pid $pid" "$marker" || fail "the marker does not name the killed run (pid $pid): $(cat "$marker")"
  expect 4 "held: a run marker is in place at $marker \(suturebox run, pid $pid, started " "${held_regexes[@]}" -- \
         "$bin" run --start --seed 4 --seconds 2 --run-marker "$marker" "${run_args[@]}"
  [ -f "$marker" ] || fail "the held run removed the marker"
  # A person removes it: the next run starts.
  rm "$marker"
  expect 1 "the operator's start at 0 s \(--start\)" -- "$bin" run --start --seed 4 --seconds 1 --run-marker "$marker" "${run_args[@]}"
  [ ! -e "$marker" ] || fail "the marker is still there after a clean end"
  ;;
marker_not_a_file)
  mkdir "$marker"
  expect 2 "--run-marker $marker: is not a regular file" -- \
         "$bin" run --start --seed 4 --seconds 1 --run-marker "$marker" "${run_args[@]}"
  ;;
replay_held_by_stale_marker)
  # A replay (the dry-run arm) is held the same way: no start, no servo
  # command computed; once the marker is removed it starts and runs to its end.
  "$bin" sim generate --scenario trial --seed 5 --frames 6 --no-uv --out "$dir/recording" > "$dir/generate.out" 2>&1 \
    || { cat "$dir/generate.out"; fail "sim generate failed"; }
  printf 'suturebox run\npid 99999\nstarted 2026-01-01T00:00:00Z\n' > "$marker"
  cp "$marker" "$dir/marker.copy"
  expect 4 "held: a run marker is in place at $marker" "HELD: no operator start is taken" \
         "^replay: .* final state idle \(HELD: no start taken\)$" \
         "arm \(dry run\): 0 servo commands computed \(0 goals, 0 holds; the supervisor refused 0\), [0-9]+ heartbeats; sent to an arm: 0$" \
         "^  held: the arm DISABLED, the task idle$" -- \
         "$bin" run --replay "$dir/recording" --start --run-marker "$marker" "${run_args[@]}"
  cmp -s "$marker" "$dir/marker.copy" || fail "the stale marker changed or went away"
  rm "$marker"
  expect 0 "the operator's start at 0 s \(--start\)" "idle -> wait_arm: the operator's start" -- \
         "$bin" run --replay "$dir/recording" --start --run-marker "$marker" "${run_args[@]}"
  [ ! -e "$marker" ] || fail "the marker is still there after the replay's clean end"
  ;;
*)
  fail "unknown case"
  ;;
esac
echo "run-marker $case_name: ok"
