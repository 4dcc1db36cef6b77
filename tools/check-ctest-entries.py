#!/usr/bin/env python3
"""Checks that every CTest entry of a Catch2 test binary runs the one test
case it names, and that every test case has such an entry:

    python3 tools/check-ctest-entries.py BUILD_DIR

Why: catch_discover_tests turns each TEST_CASE name into a CTest name and a
Catch2 filter. A name that CMake splits (a `;` makes it a list) or that
Catch2 reads as a pattern becomes an entry whose filter matches nothing, and
Catch2 v2 then prints "No test cases matched" and exits 0: the test never
runs and CTest reports it passed. Eleven test cases were lost that way.

For every entry named `<binary>:<case>` whose command runs `<binary>` (under
the cross-compiling emulator, if any), it checks that
  - the filter, given to the binary with --list-test-names-only, selects
    exactly one test case, and that it is `<case>`;
  - the entry passes `-w NoTests` (a filter that matches nothing fails);
  - the entry has a TIMEOUT;
and, for every binary, that each of its test cases has exactly one entry.
Exits 1 naming every problem, 0 when there is none.
"""
import json
import os
import subprocess
import sys


def listed(command):
    """The test case names `command` (a Catch2 binary and its arguments)
    lists with --list-test-names-only."""
    out = subprocess.run(command + ["--list-test-names-only"], capture_output=True, text=True, timeout=120).stdout
    return [line for line in out.split("\n") if line.strip()]


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    build = argv[1]
    shown = subprocess.run(["ctest", "--test-dir", build, "--show-only=json-v1"], capture_output=True, text=True)
    if shown.returncode != 0:
        print(f"check-ctest-entries: ctest --show-only failed in {build}:\n{shown.stderr}", file=sys.stderr)
        return 2
    problems = []
    binaries = {}  # executable -> (the command that runs it, without arguments; [entry case names])
    for test in json.loads(shown.stdout)["tests"]:
        name, command = test["name"], test.get("command", [])
        for i, part in enumerate(command):
            binary = os.path.basename(part)
            if name.startswith(binary + ":") and i + 1 < len(command):
                break
        else:
            continue  # not a Catch2 binary's entry (a CLI test)
        case = name[len(binary) + 1:]
        runner, test_filter, extra = command[:i + 1], command[i + 1], command[i + 2:]
        binaries.setdefault(part, (runner, []))[1].append(case)
        selected = listed(runner + [test_filter])
        if selected != [case]:
            problems.append(f"{name}: its filter {test_filter!r} selects {len(selected)} test cases {selected[:3]}, "
                            f"not the one it names")
        if "-w" not in extra or extra[extra.index("-w") + 1:extra.index("-w") + 2] != ["NoTests"]:
            problems.append(f"{name}: runs without -w NoTests (a filter that matches nothing would pass)")
        if not any(p["name"] == "TIMEOUT" and float(p["value"]) > 0 for p in test.get("properties", [])):
            problems.append(f"{name}: has no TIMEOUT")
    cases_seen = 0
    for exe, (runner, entries) in sorted(binaries.items()):
        cases = listed(runner)
        cases_seen += len(cases)
        for case in cases:
            n = entries.count(case)
            if n != 1:
                problems.append(f"{os.path.basename(exe)}: test case {case!r} has {n} CTest entries, not 1")
    for p in problems:
        print(f"check-ctest-entries: {p}", file=sys.stderr)
    print(f"check-ctest-entries: {build}: {sum(len(e) for _, e in binaries.values())} entries of {len(binaries)} "
          f"Catch2 binaries, {cases_seen} test cases, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
