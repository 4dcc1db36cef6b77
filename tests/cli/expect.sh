#!/usr/bin/env bash
# expect.sh RC REGEX -- COMMAND...: runs COMMAND, passes when it exits with
# RC and its combined output matches the extended regular expression REGEX.
# (CTest's PASS_REGULAR_EXPRESSION ignores the exit code, and WILL_FAIL
# ignores the output; a bad-input test needs both.)
set -u
want_rc="$1"; regex="$2"; shift 2
[ "$1" = "--" ] && shift
out="$("$@" 2>&1)"; rc=$?
printf '%s\n' "$out"
if [ "$rc" -ne "$want_rc" ]; then echo "expect.sh: exit code $rc, wanted $want_rc"; exit 1; fi
if ! printf '%s\n' "$out" | grep -Eq -- "$regex"; then echo "expect.sh: output does not match /$regex/"; exit 1; fi
exit 0
