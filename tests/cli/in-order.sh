#!/usr/bin/env bash
# in-order.sh RC STDIN REGEX [REGEX...] -- COMMAND...: runs COMMAND with the
# text STDIN on its standard input (printf %b: "\n" is a line break), passes
# when it exits with RC and its combined output has lines matching the
# extended regular expressions in the order given (each on a later line
# than the one before). expect.sh checks lines in any order; a script of
# operator commands must also show its transitions in order.
set -u
want_rc="$1"; shift
input="$1"; shift
regexes=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do regexes+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
if [ ${#regexes[@]} -eq 0 ] || [ $# -eq 0 ]; then echo "usage: in-order.sh RC STDIN REGEX [REGEX...] -- COMMAND..."; exit 2; fi
out="$(printf '%b' "$input" | "$@" 2>&1)"; rc=$?
printf '%s\n' "$out"
if [ "$rc" -ne "$want_rc" ]; then echo "in-order.sh: exit code $rc, wanted $want_rc"; exit 1; fi
line=0
for regex in "${regexes[@]}"; do
  found="$(printf '%s\n' "$out" | tail -n +$((line + 1)) | grep -En -m1 -- "$regex" | cut -d: -f1)"
  if [ -z "$found" ]; then echo "in-order.sh: no line after line $line matches /$regex/"; exit 1; fi
  line=$((line + found))
done
exit 0
