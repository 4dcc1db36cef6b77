#!/usr/bin/env bash
# no-data-loss.sh CASE BIN SCRATCH DEMO_SEQ SIM_SEQ RIG TRACER DETECTOR_CONFIG
#
# The outputs of the binary never destroy what it did not write, never write
# onto its inputs, and a write error is an error (issue 23). Each CASE sets
# up the user's files in SCRATCH/CASE, runs the command as a careless user
# would, and checks both the exit code and that the user's files are intact.
# Every case failed on the code before: `sim generate --out` deleted the
# folder, `reconstruct --out SEQ/sequence.yml` replaced the recording,
# `--out /dev/full` and a full disk exited 0, and `detect` wrote the left and
# right maps of same-named images onto one file.
set -u
case_name="$1" bin="$2" scratch="$3" demo_seq="$4" sim_seq="$5" rig="$6" tracer="$7" det_config="$8"
dir="$scratch/$case_name"
rm -rf "$dir" # this script's own scratch folder
mkdir -p "$dir"
fail() { echo "no-data-loss $case_name: FAIL: $*"; exit 1; }
# run WANT_RC REGEX CMD...: the exit code and a line of the output.
run() {
  local want="$1" regex="$2"
  shift 2
  local out rc
  out="$("$@" 2>&1)"; rc=$?
  printf '%s\n' "$out" | tail -5
  [ "$rc" -eq "$want" ] || fail "exit $rc, wanted $want: $*"
  [ -z "$regex" ] || printf '%s\n' "$out" | grep -Eq -- "$regex" || fail "output does not match /$regex/"
}
same() { cmp -s "$1" "$2" || fail "$1 changed"; }

case "$case_name" in
sim_out_foreign_folder)
  # A home directory given as --out: refused, every file kept.
  mkdir -p "$dir/home/docs"
  echo "years of work" > "$dir/home/docs/thesis.tex"
  echo "mine" > "$dir/home/notes.txt"
  cp "$dir/home/docs/thesis.tex" "$dir/thesis.copy"
  run 2 "home: exists and holds .*did not write" "$bin" sim generate --scenario tiers --seed 2 --frames 1 --out "$dir/home"
  same "$dir/home/docs/thesis.tex" "$dir/thesis.copy"
  [ "$(cat "$dir/home/notes.txt")" = mine ] || fail "notes.txt changed"
  [ -z "$(ls -A "$dir" | grep '^\.')" ] || fail "a temporary was left: $(ls -A "$dir")"
  ;;
sim_out_existing_file)
  echo "data" > "$dir/results.csv"
  run 2 "results.csv: exists and is not a folder" "$bin" sim generate --scenario tiers --seed 2 --frames 1 --out "$dir/results.csv"
  [ "$(cat "$dir/results.csv")" = data ] || fail "results.csv changed"
  ;;
sim_out_rerun_replaces_its_own)
  # The same command twice: the second replaces the first (it is ours).
  run 0 "digest" "$bin" sim generate --scenario tiers --seed 2 --frames 1 --out "$dir/seq"
  run 0 "digest" "$bin" sim generate --scenario tiers --seed 3 --frames 1 --out "$dir/seq"
  run 0 "frames: 1" "$bin" check-seq "$dir/seq"
  # ... but not once a user's file is in it.
  echo "mine" > "$dir/seq/my-notes.txt"
  run 2 "my-notes.txt" "$bin" sim generate --scenario tiers --seed 2 --frames 1 --out "$dir/seq"
  [ "$(cat "$dir/seq/my-notes.txt")" = mine ] || fail "my-notes.txt changed"
  run 0 "frames: 1" "$bin" check-seq "$dir/seq"
  ;;
demo_out_foreign_folder)
  # demo deleted OUT/sequence whatever it held.
  mkdir -p "$dir/out/sequence"
  echo "mine" > "$dir/out/sequence/calibration-notes.txt"
  run 2 "sequence: exists and holds .*calibration-notes.txt" "$bin" demo --out "$dir/out" --frames 2 --seed 3 --config "$rig"
  [ "$(cat "$dir/out/sequence/calibration-notes.txt")" = mine ] || fail "calibration-notes.txt changed"
  ;;
eval_overlays_foreign_folder)
  # --overlays into a folder of someone's images: refused, images kept.
  mkdir -p "$dir/photos"
  cp "$demo_seq/000000_L.ppm" "$dir/photos/demo-000000_L.ppm"
  cp "$dir/photos/demo-000000_L.ppm" "$dir/photo.copy"
  run 2 "photos: exists and holds" "$bin" eval reconstruction "$demo_seq" --result "$(dirname "$demo_seq")/result.yml" \
    --json "$dir/e.json" --overlays "$dir/photos"
  same "$dir/photos/demo-000000_L.ppm" "$dir/photo.copy"
  ;;
reconstruct_onto_its_recording | track_onto_its_recording)
  cp -r "$demo_seq" "$dir/seq"
  cp "$dir/seq/sequence.yml" "$dir/sequence.copy"
  cmd=reconstruct extra=()
  [ "$case_name" = track_onto_its_recording ] && cmd=track extra=(--tracking "$(dirname "$rig")/tracking.yml")
  run 2 "sequence.yml.*(is the command's input|not a file of the kind)" \
    "$bin" $cmd "$dir/seq" --out "$dir/seq/sequence.yml" --detections recorded --config "$rig" --tracer "$tracer" "${extra[@]}"
  same "$dir/seq/sequence.yml" "$dir/sequence.copy"
  # Another spelling of the same file, and a frame image.
  run 2 "" "$bin" $cmd "$dir/seq" --out "$dir/seq/../seq/./sequence.yml" --detections recorded --config "$rig" --tracer "$tracer" "${extra[@]}"
  same "$dir/seq/sequence.yml" "$dir/sequence.copy"
  cp "$dir/seq/000000_L.ppm" "$dir/image.copy"
  run 2 "000000_L.ppm.*not a file of the kind" \
    "$bin" $cmd "$dir/seq" --out "$dir/seq/000000_L.ppm" --detections recorded --config "$rig" --tracer "$tracer" "${extra[@]}"
  same "$dir/seq/000000_L.ppm" "$dir/image.copy"
  run 0 "frames: 4" "$bin" check-seq "$dir/seq"
  ;;
reconstruct_to_dev_full)
  run 2 "/dev/full.*character device" \
    "$bin" reconstruct "$demo_seq" --out /dev/full --detections recorded --config "$rig" --tracer "$tracer"
  ;;
reconstruct_write_error)
  # A file size limit fails the write as a full disk does (EFBIG for
  # ENOSPC); SIGXFSZ ignored so that write() returns the error. The old
  # result stays whole and no cut file or temporary is left.
  echo "%YAML:1.0" > "$dir/result.yml"
  printf -- '---\nformat: suture-result\n' >> "$dir/result.yml"
  cp "$dir/result.yml" "$dir/result.copy"
  run 1 "result.yml: write error" bash -c 'trap "" XFSZ; ulimit -f 8; exec "$@"' _ \
    "$bin" reconstruct "$demo_seq" --out "$dir/result.yml" --detections recorded --config "$rig" --tracer "$tracer"
  same "$dir/result.yml" "$dir/result.copy"
  [ -z "$(ls -A "$dir" | grep '^\.')" ] || fail "a temporary was left: $(ls -A "$dir")"
  ;;
detect_same_name_in_two_folders)
  # Left and right images of one name in two folders, named by paths that
  # climb out of the sequence: the derived copy keeps both.
  mkdir -p "$dir/L" "$dir/R"
  cp -r "$sim_seq" "$dir/seq"
  for k in $(seq 0 3); do
    f=$(printf '%06d' "$k")
    mv "$dir/seq/${f}_L.ppm" "$dir/L/$f.ppm"
    mv "$dir/seq/${f}_R.ppm" "$dir/R/$f.ppm"
  done
  sed -i -E 's|left: "([0-9]{6})_L\.ppm"|left: "../L/\1.ppm"|; s|right: "([0-9]{6})_R\.ppm"|right: "../R/\1.ppm"|' "$dir/seq/sequence.yml"
  grep -q '"../L/000000.ppm"' "$dir/seq/sequence.yml" || fail "the fixture was not rewritten"
  run 0 "detect: 4 frames" "$bin" detect "$dir/seq" --out "$dir/det" --detector threshold --config "$det_config"
  left=$(grep -m1 -E '^ +left:' "$dir/det/sequence.yml" | sed -E 's/.*"(.*)"/\1/')
  right=$(grep -m1 -E '^ +right:' "$dir/det/sequence.yml" | sed -E 's/.*"(.*)"/\1/')
  [ "$left" != "$right" ] || fail "left and right share the name $left"
  same "$dir/det/$left" "$dir/L/000000.ppm"
  same "$dir/det/$right" "$dir/R/000000.ppm"
  run 0 "frames: 4" "$bin" check-seq "$dir/det"
  ;;
*)
  fail "unknown case" ;;
esac
echo "no-data-loss $case_name: ok"
