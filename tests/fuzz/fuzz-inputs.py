#!/usr/bin/env python3
"""Bad input never crashes, hangs or loses data (issue 23): the fuzz stage.

    python3 tests/fuzz/fuzz-inputs.py SUTUREBOX WORK_DIR [--seed N] [--jobs J]

From a small good recording that the binary itself makes (`suturebox demo`,
2 frames) and the project's configs and test model, it makes mutants of each
kind of file the binary reads: sequence.yml, the calibration, a frame image,
a detection map, result.yml, the rig, tracer, tracking and detector configs,
the model's sidecar and its ONNX file. The mutations are those a careless or
hostile user makes: truncation, bit flips, binary garbage, wrong types,
wrong `dt`, huge, 32-bit-wrapping and negative numbers, deep nesting, and
non-regular files (a named pipe, a folder, a link to /dev/zero). Each mutant
goes through every command that reads that kind of file, under a time limit.

A run passes when it ends by itself (no signal, no sanitizer report, no
hang) and either exits 0 (the mutant was still valid; counted as accepted)
or exits non-zero with a message that names the mutated file; and in every
case the inputs are byte for byte what they were. The counts are printed;
any failure is listed and makes the exit status 1.
"""
import argparse
import concurrent.futures as cf
import hashlib
import os
import random
import re
import shutil
import stat
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TIMEOUT_S = 60


def digest_tree(path):
    """SHA-256 of every regular file under `path` (a file or a folder), by
    relative name; non-regular entries by their type only (never opened)."""
    out = {}
    if not os.path.lexists(path):
        return out
    if not os.path.isdir(path) or os.path.islink(path):
        paths = [path]
        base = os.path.dirname(path)
    else:
        paths = []
        for d, _, files in os.walk(path):
            paths += [os.path.join(d, f) for f in files]
        base = path
    for p in paths:
        st = os.lstat(p)
        rel = os.path.relpath(p, base)
        if stat.S_ISREG(st.st_mode):
            with open(p, "rb") as f:
                out[rel] = hashlib.sha256(f.read()).hexdigest()
        else:
            out[rel] = "mode %o" % stat.S_IFMT(st.st_mode)
    return out


# --- mutations -------------------------------------------------------------
# Each takes the good bytes and a seeded Random and returns the mutant's
# bytes, or a string naming a non-regular file to make instead.

def text_mutations(data):
    m = {}
    m["empty"] = b""
    m["one-byte"] = data[:1]
    m["truncated-half"] = data[: len(data) // 2]
    m["truncated-last-line"] = data[: data.rstrip(b"\n").rfind(b"\n") + 1]
    for k in range(3):
        m["bit-flips-%d" % k] = ("flip", 3 + 5 * k)
    m["binary-garbage"] = ("garbage", 1024)
    m["deep-flow-nesting"] = data + b"\nzz_deep: " + b"[" * 40000 + b"]" * 40000 + b"\n"
    m["deep-block-nesting"] = data + b"\nzz_deep:\n" + b"- " * 40000 + b"x\n"
    if b"dt: d" in data:
        m["dt-u-for-reals"] = data.replace(b"dt: d", b"dt: u")
        m["dt-i-for-reals"] = data.replace(b"dt: d", b"dt: i")
    ints = list(re.finditer(rb"(?m)^(\s*[A-Za-z_][A-Za-z0-9_]*:\s*)(-?\d+)\s*$", data))
    reals = list(re.finditer(rb"(?m)^(\s*[A-Za-z_][A-Za-z0-9_]*:\s*)(-?\d+\.\d*(?:[eE][-+]?\d+)?)\s*$", data))
    for name, matches in (("int", ints), ("real", reals)):
        for j, mt in enumerate(matches[:4]):
            for label, value in (("wrap32", b"%d" % (4294967296 + int(float(mt.group(2))))),
                                 ("huge", b"1e308"), ("negative", b"-1"), ("nan", b".nan"),
                                 ("string", b"text"), ("map", b"{ a: 1 }"), ("seq", b"[ 1, 2 ]")):
                m["%s%d-%s" % (name, j, label)] = data[: mt.start(2)] + value + data[mt.end(2):]
    rows = list(re.finditer(rb"rows: (\d+)", data))
    if rows:
        mt = rows[0]
        m["rows-wrap32"] = data[: mt.start(1)] + b"%d" % (4294967296 + int(mt.group(1))) + data[mt.end(1):]
        m["rows-huge"] = data[: mt.start(1)] + b"2000000000" + data[mt.end(1):]
    m["fifo"] = "fifo"
    m["directory"] = "directory"
    m["link-to-dev-zero"] = "devzero"
    return m


def image_mutations(data):
    m = {}
    m["empty"] = b""
    m["truncated-header"] = data[:7]
    m["truncated-half"] = data[: len(data) // 2]
    m["trailing-bytes"] = data + b"\0" * 100
    m["magic-P9"] = b"P9" + data[2:]
    m["width-huge"] = re.sub(rb"^(P\d\s+)\d+", rb"\g<1>99999999", data, count=1)
    m["height-zero"] = re.sub(rb"^(P\d\s+\d+\s+)\d+", rb"\g<1>0", data, count=1)
    m["maxval-65535"] = re.sub(rb"^(P\d\s+\d+\s+\d+\s+)255", rb"\g<1>65535", data, count=1)
    m["header-bit-flips"] = ("flip-head", 3)
    m["fifo"] = "fifo"
    m["directory"] = "directory"
    m["link-to-dev-zero"] = "devzero"
    return m


def onnx_mutations(data):
    m = {}
    m["empty"] = b""
    m["truncated-half"] = data[: len(data) // 2]
    m["weights-8-bytes-changed"] = ("flip-tail", 8)
    m["binary-garbage"] = ("garbage", 4096)
    m["fifo"] = "fifo"
    m["directory"] = "directory"
    return m


def realise(spec, data, rng):
    if isinstance(spec, (bytes, bytearray)):
        return bytes(spec)
    if isinstance(spec, tuple):
        kind, n = spec
        b = bytearray(data)
        if kind == "garbage":
            return bytes(rng.getrandbits(8) for _ in range(n))
        if not b:
            return bytes(b)
        for _ in range(n):
            if kind == "flip":
                i = rng.randrange(len(b))
            elif kind == "flip-head":
                i = rng.randrange(min(len(b), 15))
            else:  # flip-tail: in the weights, away from the graph's header
                i = len(b) - 1 - rng.randrange(min(len(b) // 2, 4096))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b)
    return spec  # a non-regular file kind


def place(path, content):
    """Writes the mutant at `path`: unlinks first, so a hard link to the good
    file is never written through."""
    if os.path.lexists(path):
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.unlink(path)
    if content == "fifo":
        os.mkfifo(path)
    elif content == "directory":
        os.mkdir(path)
    elif content == "devzero":
        os.symlink("/dev/zero", path)
    else:
        with open(path, "wb") as f:
            f.write(content)


def link_tree(src, dst):
    """A copy of the folder whose files are hard links (cheap), so that only
    the mutated file is new."""
    shutil.copytree(src, dst, copy_function=os.link)


# --- the plan ----------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("suturebox")
    ap.add_argument("work")
    ap.add_argument("--seed", type=int, default=23)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    exe = os.path.abspath(a.suturebox)
    work = os.path.abspath(a.work)
    if os.path.exists(work):
        shutil.rmtree(work)  # this script's own scratch folder
    os.makedirs(work)
    rng = random.Random(a.seed)
    cfg = os.path.join(ROOT, "firmware_like", "config")
    rig, tracer, tracking = (os.path.join(cfg, n) for n in ("rig.yml", "tracer.yml", "tracking.yml"))
    det_data = os.path.join(ROOT, "tests", "data", "detector")

    # The good inputs, made by the binary itself.
    good = os.path.join(work, "good")
    r = subprocess.run([exe, "demo", "--out", good, "--frames", "2", "--seed", "3", "--config", rig],
                       capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        sys.exit("fuzz-inputs: the good recording could not be made:\n" + r.stdout + r.stderr)
    good_seq, good_result = os.path.join(good, "sequence"), os.path.join(good, "result.yml")
    good_model = os.path.join(work, "good-model")
    os.makedirs(good_model)
    for n in ("thread-unet.yml", "tiny-unet.onnx"):
        shutil.copy(os.path.join(det_data, n), good_model)
    with open(os.path.join(ROOT, "tests", "data", "config", "detector_fixture.yml"), "rb") as f:
        det_cfg_text = f.read().replace(b'"../detector/thread-unet.yml"', b'"thread-unet.yml"')
    with open(os.path.join(good_model, "detector.yml"), "wb") as f:
        f.write(det_cfg_text)
    good_digest = {p: digest_tree(p) for p in (good, good_model, cfg)}

    def seq_commands(seq, out):
        return [
            ["check-seq", seq],
            ["reconstruct", seq, "--out", out + "/r.yml", "--detections", "recorded", "--config", rig, "--tracer", tracer],
            ["track", seq, "--out", out + "/t.yml", "--detections", "recorded", "--config", rig, "--tracer", tracer,
             "--tracking", tracking],
            ["detect", seq, "--out", out + "/det", "--detector", "threshold", "--config",
             os.path.join(good_model, "detector.yml")],
            ["eval", "reconstruction", seq, "--result", good_result, "--json", out + "/e.json"],
        ]

    # (kind, good file, mutations, how to build a mutant's inputs and commands)
    jobs = []

    def add_seq_file(kind, rel, mutations):
        data = open(os.path.join(good_seq, rel), "rb").read()
        for name, spec in mutations(data).items():
            jobs.append((kind, name, spec, data, "seq", rel))

    add_seq_file("sequence.yml", "sequence.yml", text_mutations)
    add_seq_file("calibration", "calib.yml", text_mutations)
    add_seq_file("frame image", "000000_L.ppm", image_mutations)
    add_seq_file("detection map", "000001_det_R.pgm", image_mutations)
    result_data = open(good_result, "rb").read()
    for name, spec in text_mutations(result_data).items():
        jobs.append(("result.yml", name, spec, result_data, "result", None))
    for kind, path in (("rig config", rig), ("tracer config", tracer), ("tracking config", tracking)):
        data = open(path, "rb").read()
        for name, spec in text_mutations(data).items():
            jobs.append((kind, name, spec, data, "config", path))
    for name, spec in text_mutations(det_cfg_text).items():
        jobs.append(("detector config", name, spec, det_cfg_text, "model", "detector.yml"))
    side = open(os.path.join(good_model, "thread-unet.yml"), "rb").read()
    for name, spec in text_mutations(side).items():
        jobs.append(("model sidecar", name, spec, side, "model", "thread-unet.yml"))
    onnx = open(os.path.join(good_model, "tiny-unet.onnx"), "rb").read()
    for name, spec in onnx_mutations(onnx).items():
        jobs.append(("model onnx", name, spec, onnx, "model", "tiny-unet.onnx"))
    # Command lines: options out of range or of the wrong type.
    argv_mutants = [
        ["sim", "generate", "--scenario", "tiers", "--seed", "1e999", "--out", "OUT/s"],
        ["sim", "generate", "--scenario", "tiers", "--seed", "1", "--frames", "-5", "--out", "OUT/s"],
        ["sim", "generate", "--scenario", "tiers", "--seed", "1", "--fps", "1e-300", "--out", "OUT/s"],
        ["sim", "generate", "--scenario", "tiers", "--seed", "1", "--fps", "nan", "--out", "OUT/s"],
        ["run", "--seed", "-1"], ["run", "--trials", "0"], ["run", "--seconds", "99999999999999999999"],
        ["run", "--period-ms", "abc"], ["run", "--fault", "meteor"], ["demo", "--frames", "4294967297", "--out", "OUT/d"],
        ["reconstruct", good_seq, "--out", "/dev/full", "--detections", "recorded", "--config", rig, "--tracer", tracer],
        ["calib", "/dev/zero"], ["check-seq", "/dev/null"], ["eval", "reconstruction"], ["track"],
    ]

    results = []

    def run_one(job_id, kind, name, spec, data, where, rel):
        jr = random.Random(a.seed * 1000003 + job_id)
        d = os.path.join(work, "m%04d" % job_id)
        out = os.path.join(d, "out")
        os.makedirs(out)
        content = realise(spec, data, jr)
        if where == "seq":
            seq = os.path.join(d, "seq")
            link_tree(good_seq, seq)
            target = os.path.join(seq, rel)
            place(target, content)
            commands = seq_commands(seq, out)
            watched = [seq]
        elif where == "result":
            target = os.path.join(d, "result.yml")
            place(target, content)
            commands = [["eval", "reconstruction", good_seq, "--result", target, "--json", out + "/e.json"],
                        ["eval", "tracking", good_seq, "--result", target, "--json", out + "/e.json"]]
            watched = [target, good_seq]
        elif where == "config":
            target = os.path.join(d, os.path.basename(rel))
            place(target, content)
            base = ["--config", rig, "--tracer", tracer]
            if rel == rig:
                base[1] = target
            if rel == tracer:
                base[3] = target
            commands = [["reconstruct", good_seq, "--out", out + "/r.yml", "--detections", "recorded"] + base]
            if rel == tracking:
                commands = [["track", good_seq, "--out", out + "/t.yml", "--detections", "recorded"] + base +
                            ["--tracking", target]]
            watched = [target, good_seq]
        else:  # the model folder: detector config, sidecar, onnx
            model = os.path.join(d, "model")
            link_tree(good_model, model)
            target = os.path.join(model, rel)
            place(target, content)
            commands = [["detect", good_seq, "--out", out + "/det", "--config", os.path.join(model, "detector.yml")]]
            watched = [model, good_seq]
        before = {w: digest_tree(w) for w in watched}
        named = os.path.basename(target)
        for cmd in commands:
            t0 = time.monotonic()
            verdict, detail, rc = "error", "", None
            try:
                p = subprocess.run([exe] + cmd, capture_output=True, text=True, errors="replace", timeout=TIMEOUT_S,
                                   cwd=ROOT, stdin=subprocess.DEVNULL)
                rc = p.returncode
                text = p.stdout + p.stderr
                if rc < 0:
                    verdict, detail = "FAIL", "killed by signal %d" % -rc
                elif "Sanitizer" in text or "runtime error:" in text:
                    verdict, detail = "FAIL", "sanitizer report: " + text[-400:]
                elif rc == 0:
                    verdict = "accepted"
                elif named not in text:
                    verdict, detail = "FAIL", "exit %d without naming %s: %s" % (rc, named, text.strip()[-300:])
            except subprocess.TimeoutExpired:
                verdict, detail = "FAIL", "no answer in %d s (a hang)" % TIMEOUT_S
            after = {w: digest_tree(w) for w in watched}
            if after != before and verdict != "FAIL":
                changed = [w for w in watched if after[w] != before[w]]
                verdict, detail = "FAIL", "an input changed: " + ", ".join(changed)
            results.append((kind, name, cmd[0] + (" " + cmd[1] if cmd[0] in ("eval", "sim") else ""), verdict,
                            detail, rc, time.monotonic() - t0))
        shutil.rmtree(d, ignore_errors=True)

    def run_argv(job_id, argv):
        d = os.path.join(work, "a%04d" % job_id)
        os.makedirs(d)
        cmd = [x.replace("OUT", d) for x in argv]
        try:
            p = subprocess.run([exe] + cmd, capture_output=True, text=True, errors="replace", timeout=TIMEOUT_S,
                               cwd=ROOT, stdin=subprocess.DEVNULL)
            text = p.stdout + p.stderr
            if p.returncode < 0:
                v, detail = "FAIL", "killed by signal %d" % -p.returncode
            elif "Sanitizer" in text or "runtime error:" in text:
                v, detail = "FAIL", "sanitizer report"
            elif p.returncode == 0:
                v, detail = "FAIL", "accepted a bad command line"
            elif not text.strip():
                v, detail = "FAIL", "exit %d without a message" % p.returncode
            else:
                v, detail = "error", ""
            rc = p.returncode
        except subprocess.TimeoutExpired:
            v, detail, rc = "FAIL", "no answer in %d s (a hang)" % TIMEOUT_S, None
        results.append(("command line", " ".join(argv), argv[0], v, detail, rc, 0.0))
        shutil.rmtree(d, ignore_errors=True)

    # Controls: the good bytes through the same plan must pass every command
    # with exit 0, or the fuzz could not tell a refusal from a broken setup.
    controls = []
    for where, kind, data, rel in (("seq", "sequence.yml", open(os.path.join(good_seq, "sequence.yml"), "rb").read(),
                                    "sequence.yml"),
                                   ("result", "result.yml", result_data, None),
                                   ("config", "rig config", open(rig, "rb").read(), rig),
                                   ("config", "tracking config", open(tracking, "rb").read(), tracking),
                                   ("model", "model sidecar", side, "thread-unet.yml")):
        controls.append((kind, "control (unchanged)", data, data, where, rel))
    for i, c in enumerate(controls):
        run_one(100000 + i, *c)
    bad_controls = [r for r in results if r[3] != "accepted"]
    if bad_controls:
        for r in bad_controls:
            print("fuzz-inputs: control %s / %s failed (exit %s): %s" % (r[0], r[2], r[5], r[4]))
        sys.exit("fuzz-inputs: the good inputs do not pass; the fuzz would measure nothing")
    control_runs = len(results)
    results.clear()

    t0 = time.monotonic()
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as pool:
        futures = [pool.submit(run_one, i, *j) for i, j in enumerate(jobs)]
        futures += [pool.submit(run_argv, i, argv) for i, argv in enumerate(argv_mutants)]
        for f in futures:
            f.result()
    wall = time.monotonic() - t0

    for p, dg in good_digest.items():
        if digest_tree(p) != dg:
            results.append(("good inputs", p, "-", "FAIL", "a good input changed", None, 0.0))

    kinds = sorted({r[0] for r in results})
    fails = [r for r in results if r[3] == "FAIL"]
    print("fuzz-inputs: %d controls passed (%d runs of the good inputs, exit 0)" % (len(controls), control_runs))
    print("fuzz-inputs: %d mutants (%d of files, %d command lines), %d runs in %.0f s" %
          (len(jobs) + len(argv_mutants), len(jobs), len(argv_mutants), len(results), wall))
    print("  %-16s %8s %6s %13s %9s %6s" % ("file kind", "mutants", "runs", "clear errors", "accepted", "FAIL"))
    for k in kinds:
        rs = [r for r in results if r[0] == k]
        print("  %-16s %8d %6d %13d %9d %6d" % (k, len({r[1] for r in rs}), len(rs),
                                               sum(r[3] == "error" for r in rs), sum(r[3] == "accepted" for r in rs),
                                               sum(r[3] == "FAIL" for r in rs)))
    print("  %-16s %8d %6d %13d %9d %6d" % ("all", len(jobs) + len(argv_mutants), len(results),
                                           sum(r[3] == "error" for r in results),
                                           sum(r[3] == "accepted" for r in results), len(fails)))
    commands = sorted({r[2] for r in results})
    print("  commands: " + ", ".join(commands))
    for r in fails:
        print("  FAIL %s / %s / %s: %s" % (r[0], r[1], r[2], r[4]))
    shutil.rmtree(work, ignore_errors=True)
    sys.exit(1 if fails else 0)


if __name__ == "__main__":
    main()
