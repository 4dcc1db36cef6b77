#!/usr/bin/env bash
# installed-files.sh files|verify PREFIX
#
# files: what `cmake --install --prefix PREFIX` must put in place for the
# rig: the binary, the model and its card, the example configs, and the
# service (the systemd unit naming PREFIX's binary and share folder, its
# sysusers.d user, its udev rule, the example /etc/default/suturebox).
# verify: `systemd-analyze verify` on the installed unit, and
# systemd-sysusers making its user in an empty root (exit 77, skipped, where
# systemd-analyze is not installed).
set -u
what="$1" prefix="$2"
unit="$prefix/lib/systemd/system/suturebox.service"
fail() { echo "installed-files $what: FAIL: $*"; exit 1; }
case "$what" in
files)
  [ -x "$prefix/bin/suturebox" ] || fail "no executable $prefix/bin/suturebox"
  for f in share/suturebox/models/thread-unet.onnx share/suturebox/models/thread-unet.yml share/suturebox/models/MODEL_CARD.md \
           share/suturebox/firmware_like/config/rig.yml share/suturebox/firmware_like/config/tracer.yml \
           share/suturebox/firmware_like/config/tracking.yml share/suturebox/firmware_like/config/detector.yml \
           share/suturebox/firmware_like/config/uv-labels.yml \
           lib/systemd/system/suturebox.service lib/sysusers.d/suturebox.conf lib/udev/rules.d/60-suturebox.rules \
           share/suturebox/systemd/suturebox.default; do
    [ -f "$prefix/$f" ] || fail "missing $prefix/$f"
  done
  grep -qx "ExecStart=$prefix/bin/suturebox run --start --run-marker %S/suturebox/run-active \$SUTUREBOX_RUN_ARGS" "$unit" \
    || fail "the unit's ExecStart does not run $prefix/bin/suturebox run with the start and its marker: $(grep '^ExecStart' "$unit")"
  # The example environment file leaves --start and --run-marker to the unit.
  if grep -E '^SUTUREBOX_RUN_ARGS=.*--(start|run-marker)' "$prefix/share/suturebox/systemd/suturebox.default"; then
    fail "the example /etc/default/suturebox repeats the unit's own --start or --run-marker"
  fi
  grep -qx "WorkingDirectory=$prefix/share/suturebox" "$unit" || fail "the unit's WorkingDirectory is not $prefix/share/suturebox"
  if grep -n '@[A-Z_]*@' "$unit"; then fail "the unit has an unreplaced @VARIABLE@"; fi
  ;;
verify)
  command -v systemd-analyze > /dev/null || { echo "installed-files verify: systemd-analyze is not installed: skipped"; exit 77; }
  out="$(systemd-analyze verify "$unit" 2>&1)"; rc=$?
  printf '%s\n' "$out"
  [ "$rc" -eq 0 ] || fail "systemd-analyze verify exited $rc"
  # verify reports some problems as warnings only, with exit 0.
  if printf '%s\n' "$out" | grep -F "suturebox.service"; then fail "systemd-analyze verify warns about the unit"; fi
  # The unit's user, made by systemd-sysusers into an empty root.
  if command -v systemd-sysusers > /dev/null; then
    root="$(mktemp -d)"
    trap 'rm -rf "$root"' EXIT
    mkdir -p "$root/etc"
    systemd-sysusers --root="$root" "$prefix/lib/sysusers.d/suturebox.conf" || fail "systemd-sysusers refused the user"
    grep -Eq '^suturebox:x:[0-9]+:[0-9]+:suturebox rig control:/var/lib/suturebox:' "$root/etc/passwd" || fail "no suturebox user"
    grep -Eq '^suturebox:x:[0-9]+:' "$root/etc/group" || fail "no suturebox group"
  fi
  ;;
*)
  fail "unknown check"
  ;;
esac
echo "installed-files $what: ok"
