#!/usr/bin/env python3
"""make-endoscope-sequence.py OUT_DIR: writes an "other people's recording"
test fixture in the recording format (../shared/spec/recording-format.md,
docs/recording-format.md): a rectified 640x480 stereo endoscope with a 6 mm
baseline (fx = fy = 520 px, units mm), three frames of a smooth suture
thread 60-90 mm long, 40-70 mm from the camera, with some depth variation and
one bend (a different seeded shape per frame, no self-crossing).

Per frame:
  000000_L.ppm / _R.ppm        P6, the thread drawn dark (3-5 px wide, its
                               width = 0.4 mm at its depth, anti-aliased by
                               distance) on a white background
  000000_det_L.pgm / _R.pgm    P5, the thread's mask: 255 on the thread, 0
                               elsewhere (how such datasets give their
                               segmentations); used by --detections recorded
  000000_gt_L.pgm / _R.pgm     P5, the same masks as the ground truth
  gt_curve                     the 3D centre line (Nx3, 1 mm spacing, left
                               rectified camera frame), head end first: the
                               end higher in the left image, the convention
                               the reconstruction uses when no world pose is
                               given
  tier 1

Python 3 standard library only; deterministic (fixed seed: the same bytes on
every run). Written at test time by tests/cli (not committed: about 5 MB).
"""
import math
import os
import random
import sys

WIDTH, HEIGHT = 640, 480
FX = FY = 520.0
CX, CY = 320.0, 240.0
BASELINE_MM = 6.0
THREAD_DIAMETER_MM = 0.4
MIN_WIDTH_PX, MAX_WIDTH_PX = 3.0, 5.0
FRAMES = 3
SEED = 20240505
MARGIN_PX = 24.0
DARK = (40, 32, 28)  # the thread's colour (dark suture on white)
STEP_MM = 0.05       # integration step of the centre line
GT_SPACING_MM = 1.0


def project(p, right):
    x, y, z = p
    if right:
        x -= BASELINE_MM
    return (FX * x / z + CX, FY * y / z + CY)


def smoothstep(a):
    a = min(1.0, max(0.0, a))
    return a * a * (3.0 - 2.0 * a)


def make_curve(rng):
    """One candidate centre line (list of 3D points, STEP_MM apart), or None
    where it does not fit the constraints."""
    length = rng.uniform(60.0, 90.0)
    heading0 = rng.uniform(0.0, 2.0 * math.pi)
    bend = rng.choice((-1.0, 1.0)) * rng.uniform(math.radians(60.0), math.radians(120.0))
    bend_at = rng.uniform(0.35, 0.65)       # where along the thread, fraction of its length
    bend_width = rng.uniform(0.15, 0.3)     # over how much of it the heading turns
    wave_amp = rng.uniform(0.0, math.radians(12.0))  # a slight waviness in the image plane
    wave_phase = rng.uniform(0.0, 2.0 * math.pi)
    elev0 = math.radians(rng.uniform(-25.0, 25.0))   # slope towards / away from the camera
    elev1 = math.radians(rng.uniform(-25.0, 25.0))
    n = int(round(length / STEP_MM))
    pts = [(0.0, 0.0, 0.0)]
    x = y = z = 0.0
    for i in range(n):
        s = (i + 0.5) / n
        heading = (heading0 + bend * smoothstep((s - bend_at) / bend_width + 0.5)
                   + wave_amp * math.sin(2.0 * math.pi * s + wave_phase))
        elev = elev0 + (elev1 - elev0) * smoothstep(s)
        c = math.cos(elev)
        x += STEP_MM * c * math.cos(heading)
        y += STEP_MM * c * math.sin(heading)
        z += STEP_MM * math.sin(elev)
        pts.append((x, y, z))
    # Centre it between the two cameras, at a random depth.
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    mz = sum(p[2] for p in pts) / len(pts)
    depth = rng.uniform(48.0, 62.0)
    pts = [(p[0] - mx + BASELINE_MM / 2.0, p[1] - my, p[2] - mz + depth) for p in pts]
    for p in pts:
        if not 40.0 <= p[2] <= 70.0:
            return None
        for right in (False, True):
            u, v = project(p, right)
            if not (MARGIN_PX <= u <= WIDTH - 1 - MARGIN_PX and MARGIN_PX <= v <= HEIGHT - 1 - MARGIN_PX):
                return None
    zs = [p[2] for p in pts]
    if max(zs) - min(zs) < 5.0:  # "some depth variation"
        return None
    return pts


def seg_cross(a, b, c, d):
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return (orient(a, b, c) * orient(a, b, d) < 0.0) and (orient(c, d, a) * orient(c, d, b) < 0.0)


def self_crosses(poly2d):
    n = len(poly2d)
    for i in range(n - 1):
        for j in range(i + 2, n - 1):
            if seg_cross(poly2d[i], poly2d[i + 1], poly2d[j], poly2d[j + 1]):
                return True
    return False


def resample(pts, spacing):
    """Points every `spacing` of arc length (the last point included)."""
    out = [pts[0]]
    acc = 0.0
    next_at = spacing
    for a, b in zip(pts, pts[1:]):
        d = math.dist(a, b)
        while acc + d >= next_at and d > 0.0:
            f = (next_at - acc) / d
            out.append(tuple(a[k] + f * (b[k] - a[k]) for k in range(3)))
            next_at += spacing
        acc += d
    if math.dist(out[-1], pts[-1]) > 1e-9:
        out.append(pts[-1])
    return out


def render(pts, right):
    """(rgb bytes, mask bytes) of the thread through `pts` seen by one camera."""
    uv = [project(p, right) for p in pts]
    half = [0.5 * min(MAX_WIDTH_PX, max(MIN_WIDTH_PX, FX * THREAD_DIAMETER_MM / p[2])) for p in pts]
    big = 1e9
    # e = distance to the centre line minus the local half width (< 0 inside).
    e = [big] * (WIDTH * HEIGHT)
    for i in range(len(uv) - 1):
        (ax, ay), (bx, by) = uv[i], uv[i + 1]
        hw = 0.5 * (half[i] + half[i + 1])
        reach = hw + 1.0
        x0 = max(0, int(math.floor(min(ax, bx) - reach)))
        x1 = min(WIDTH - 1, int(math.ceil(max(ax, bx) + reach)))
        y0 = max(0, int(math.floor(min(ay, by) - reach)))
        y1 = min(HEIGHT - 1, int(math.ceil(max(ay, by) + reach)))
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        for y in range(y0, y1 + 1):
            row = y * WIDTH
            py = y - ay
            for x in range(x0, x1 + 1):
                px = x - ax
                t = (px * dx + py * dy) / ll if ll > 0.0 else 0.0
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                qx, qy = px - t * dx, py - t * dy
                v = math.sqrt(qx * qx + qy * qy) - hw
                if v < e[row + x]:
                    e[row + x] = v
    rgb = bytearray(b"\xff" * (3 * WIDTH * HEIGHT))
    mask = bytearray(WIDTH * HEIGHT)
    for k, v in enumerate(e):
        if v >= 0.5:
            continue
        cover = 1.0 if v <= -0.5 else 0.5 - v
        for c in range(3):
            rgb[3 * k + c] = int(round(255.0 - (255.0 - DARK[c]) * cover))
        if v <= 0.0:
            mask[k] = 255
    return bytes(rgb), bytes(mask)


def write_pnm(path, magic, data):
    with open(path, "wb") as f:
        f.write(b"%s\n%d %d\n255\n" % (magic, WIDTH, HEIGHT))
        f.write(data)


def num(v):
    s = "%.9g" % v
    if "e" not in s and "." not in s:
        s += "."
    return s


def matrix(name, rows, cols, data, indent=""):
    vals = ", ".join(num(v) for v in data)
    return (f"{indent}{name}: !!opencv-matrix\n{indent}   rows: {rows}\n{indent}   cols: {cols}\n"
            f"{indent}   dt: d\n{indent}   data: [ {vals} ]\n")


def write_calib(path):
    tx = -FX * BASELINE_MM
    k = [FX, 0.0, CX, 0.0, FY, CY, 0.0, 0.0, 1.0]
    eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    p1 = [FX, 0.0, CX, 0.0, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0]
    p2 = [FX, 0.0, CX, tx, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0]
    # Q as cv::stereoRectify writes it: Q(3,2) = -1 / Tx, Tx = P2(0,3) / fx.
    q = [1.0, 0.0, 0.0, -CX, 0.0, 1.0, 0.0, -CY, 0.0, 0.0, 0.0, FX, 0.0, 0.0, 1.0 / BASELINE_MM, 0.0]
    text = "%YAML:1.0\n---\n"
    text += "# Synthetic 640x480 stereo endoscope, already rectified; T in mm.\n"
    text += matrix("K1", 3, 3, k) + matrix("D1", 1, 5, [0.0] * 5)
    text += matrix("K2", 3, 3, k) + matrix("D2", 1, 5, [0.0] * 5)
    text += matrix("R", 3, 3, eye) + matrix("T", 3, 1, [-BASELINE_MM, 0.0, 0.0])
    text += matrix("ImageSize", 1, 2, [HEIGHT, WIDTH]).replace("dt: d", "dt: i").replace("480., 640.", "480, 640")
    text += matrix("R1", 3, 3, eye) + matrix("R2", 3, 3, eye)
    text += matrix("P1", 3, 4, p1) + matrix("P2", 3, 4, p2) + matrix("Q", 4, 4, q)
    with open(path, "w", newline="\n") as f:
        f.write(text)


def main():
    if len(sys.argv) != 2:
        sys.stderr.write("usage: make-endoscope-sequence.py OUT_DIR\n")
        return 2
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = random.Random(SEED)
    write_calib(os.path.join(out, "calib.yml"))
    seq = ("%YAML:1.0\n---\n# Synthetic stereo endoscope recording (tests/data/endoscope/make-endoscope-sequence.py).\n"
           "format: suture-seq\nversion: 1\ncalibration: \"calib.yml\"\nrectified: 1\nunits: mm\nframes:\n")
    lengths = []
    for i in range(FRAMES):
        while True:
            pts = make_curve(rng)
            if pts is None:
                continue
            coarse = resample(pts, GT_SPACING_MM)
            if not self_crosses([project(p, False) for p in coarse]) and \
               not self_crosses([project(p, True) for p in coarse]):
                break
        # Head end first: the end higher in the left image (smaller row).
        if pts[-1][1] / pts[-1][2] < pts[0][1] / pts[0][2]:
            pts.reverse()
        gt = resample(pts, GT_SPACING_MM)
        lengths.append(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))
        names = {}
        for right in (False, True):
            side = "R" if right else "L"
            rgb, mask = render(pts[::4], right)  # the rendered line every 0.2 mm (about 2 px)
            names["img" + side] = "%06d_%s.ppm" % (i, side)
            names["det" + side] = "%06d_det_%s.pgm" % (i, side)
            names["gt" + side] = "%06d_gt_%s.pgm" % (i, side)
            write_pnm(os.path.join(out, names["img" + side]), b"P6", rgb)
            write_pnm(os.path.join(out, names["det" + side]), b"P5", mask)
            write_pnm(os.path.join(out, names["gt" + side]), b"P5", mask)
        seq += "   -\n"
        seq += "      index: %d\n      t_ns: %d\n" % (i, 1000000000 + i * 33333333)
        seq += "      left: \"%s\"\n      right: \"%s\"\n" % (names["imgL"], names["imgR"])
        seq += "      det_left: \"%s\"\n      det_right: \"%s\"\n" % (names["detL"], names["detR"])
        seq += "      gt_mask_left: \"%s\"\n      gt_mask_right: \"%s\"\n" % (names["gtL"], names["gtR"])
        flat = [c for p in gt for c in (round(p[0], 6), round(p[1], 6), round(p[2], 6))]
        seq += matrix("gt_curve", len(gt), 3, flat, indent="      ")
        seq += "      tier: 1\n"
    with open(os.path.join(out, "sequence.yml"), "w", newline="\n") as f:
        f.write(seq)
    print("make-endoscope-sequence: %s: %d frames %dx%d, baseline %g mm, thread lengths %s mm"
          % (out, FRAMES, WIDTH, HEIGHT, BASELINE_MM, ", ".join("%.1f" % n for n in lengths)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
