#!/usr/bin/env python3
"""The mutation check: every hand-written mutant of the safety-critical code
(tests/mutation/mutants.py) must make CTest fail.

    python3 tests/mutation/check-mutants.py [--work DIR] [--only TEXT] [--keep]

It copies the working tree (tracked files and untracked ones git does not
ignore) to DIR/src (default build/mutation), configures a release build in
DIR/build and builds the test binaries the mutants need. The unmutated copy
must pass those tests first. Then, one mutant at a time: the mutant's text
replaced in the copy, its test binaries rebuilt, its CTest entries run
(stopping at the first failure), the file restored. A mutant is killed when
CTest fails; one that survives, does not apply (its text is not in the file
exactly once) or does not build fails the check. --only runs the mutants
whose name contains TEXT. DIR is removed at the end unless --keep.
Exits 0 when every mutant was killed.
"""
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
from mutants import MUTANTS  # noqa: E402

BUILD_TIMEOUT_S = 600
CTEST_TIMEOUT_S = 120  # per test: a mutant may make a test hang


def run(cmd, cwd=None, timeout=None):
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def copy_tree(dest):
    files = run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT).stdout.split("\0")
    for rel in filter(None, files):
        src = os.path.join(ROOT, rel)
        if not os.path.isfile(src):
            continue  # deleted in the working tree
        os.makedirs(os.path.dirname(os.path.join(dest, rel)), exist_ok=True)
        shutil.copy2(src, os.path.join(dest, rel))


def failed_tests(output):
    """The CTest entries named under "The following tests FAILED:"."""
    lines = output.split("\n")
    if "The following tests FAILED:" not in lines:
        return []
    names = []
    for line in lines[lines.index("The following tests FAILED:") + 1:]:
        if " - " not in line:
            break
        names.append(line.split(" - ", 1)[1].strip())
    return names


def ctest(build, regex):
    """(passed, output) of the CTest entries matching `regex`."""
    r = run(["ctest", "--test-dir", build, "-R", regex, "--stop-on-failure", "--timeout", str(CTEST_TIMEOUT_S),
             "-j", "2"], timeout=CTEST_TIMEOUT_S * 4)
    return r.returncode == 0, r.stdout + r.stderr


def main(argv):
    work, only, keep = os.path.join(ROOT, "build", "mutation"), None, False
    args = argv[1:]
    while args:
        a = args.pop(0)
        if a == "--work" and args:
            work = os.path.abspath(args.pop(0))
        elif a == "--only" and args:
            only = args.pop(0)
        elif a == "--keep":
            keep = True
        else:
            print(__doc__, file=sys.stderr)
            return 2
    mutants = [m for m in MUTANTS if only is None or only in m["name"]]
    if not mutants:
        print(f"check-mutants: no mutant's name contains {only!r}", file=sys.stderr)
        return 2
    started = time.monotonic()
    src, build = os.path.join(work, "src"), os.path.join(work, "build")
    shutil.rmtree(work, ignore_errors=True)
    copy_tree(src)
    r = run(["cmake", "-G", "Ninja", "-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release"])
    if r.returncode != 0:
        print(f"check-mutants: configuring the scratch copy failed:\n{r.stdout}{r.stderr}", file=sys.stderr)
        return 1
    targets = sorted({t for m in mutants for t in m["targets"]})
    regex = "|".join(sorted({m["tests"] for m in mutants}))
    r = run(["ninja", "-C", build] + targets, timeout=BUILD_TIMEOUT_S * 3)
    if r.returncode != 0:
        print(f"check-mutants: building the unmutated copy failed:\n{r.stdout[-4000:]}", file=sys.stderr)
        return 1
    ok, out = ctest(build, regex)
    if not ok:
        print(f"check-mutants: the unmutated copy fails its tests, so no mutant can be judged:\n{out[-4000:]}",
              file=sys.stderr)
        return 1
    print(f"check-mutants: the unmutated copy passes ({', '.join(targets)}), "
          f"{time.monotonic() - started:.0f} s; {len(mutants)} mutants:")

    problems = []
    for i, m in enumerate(mutants, 1):
        path = os.path.join(src, m["file"])
        with open(path) as f:
            pristine = f.read()
        t0 = time.monotonic()
        count = pristine.count(m["find"])
        if count != 1:
            verdict, detail = "DOES NOT APPLY", f"its text occurs {count} times in {m['file']}"
        else:
            with open(path, "w") as f:
                f.write(pristine.replace(m["find"], m["replace"]))
            try:
                r = run(["ninja", "-C", build] + m["targets"], timeout=BUILD_TIMEOUT_S)
                if r.returncode != 0:
                    verdict, detail = "DOES NOT BUILD", r.stdout[-2000:]
                else:
                    ok, out = ctest(build, m["tests"])
                    failed = failed_tests(out)
                    if ok:
                        verdict, detail = "SURVIVED", f"every test of {m['tests']} passed"
                    else:
                        verdict, detail = "killed", f"by {failed[0] if failed else 'ctest (no entry named)'}"
            finally:
                with open(path, "w") as f:
                    f.write(pristine)
        print(f"  {i:2}. {verdict:<14} {m['name']} ({m['file']}), {time.monotonic() - t0:.0f} s: {detail}")
        if verdict != "killed":
            problems.append(m["name"])
    # The restored files rebuild to the unmutated binaries for whoever keeps the tree.
    killed = len(mutants) - len(problems)
    print(f"check-mutants: {killed} of {len(mutants)} mutants killed in {time.monotonic() - started:.0f} s")
    if not keep:
        shutil.rmtree(work, ignore_errors=True)
    for name in problems:
        print(f"check-mutants: not killed: {name}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
