#!/usr/bin/env bash
# expect.sh RC REGEX [REGEX...] -- COMMAND...: runs COMMAND, passes when it
# exits with RC and its combined output has a line matching each extended
# regular expression REGEX. (CTest's PASS_REGULAR_EXPRESSION ignores the exit
# code, and WILL_FAIL ignores the output; a bad-input test needs both.)
# COMMAND reads nothing: its stdin is /dev/null, never the terminal CTest
# was started from (CTest passes its own stdin on, and `suturebox run`
# takes operator keys from a terminal).
set -u
want_rc="$1"; shift
regexes=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do regexes+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
if [ ${#regexes[@]} -eq 0 ] || [ $# -eq 0 ]; then echo "usage: expect.sh RC REGEX [REGEX...] -- COMMAND..."; exit 2; fi
out="$("$@" 2>&1 < /dev/null)"; rc=$?
printf '%s\n' "$out"
if [ "$rc" -ne "$want_rc" ]; then echo "expect.sh: exit code $rc, wanted $want_rc"; exit 1; fi
for regex in "${regexes[@]}"; do
  if ! printf '%s\n' "$out" | grep -Eq -- "$regex"; then echo "expect.sh: output does not match /$regex/"; exit 1; fi
done
exit 0
