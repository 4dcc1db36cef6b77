"""How close can LUV labels get to the exact masks? (issue 4, module 1)

    /usr/bin/python3 tools/eval/label_ceiling.py SEQ [SEQ ...] [--labels DIR ...]

SEQ: simulator sequences as `suturebox sim generate` writes them, with the
UV images (`uv_left`/`uv_right`), the exact masks (`gt_mask_*`) and the
thread's centre line (`gt_curve`, left-camera frame, rectified rig). For
every image it measures, against the exact masks and against the true
centre line projected into the image:

- `band`: the pixels whose centre lies within half a pixel of the projected
  centre line. This is the definition of the exact mask (the renderer marks
  a pixel when its centre is within max(radius, 0.5) px of the thread's
  axis); it differs from the mask only where the thread is hidden.
- `label`: the labels of `suturebox label` (read from the `label_*` images
  of the same sequence labelled into DIR, when --labels is given), with the
  distance of every label pixel to the true centre line.
- `subpixel`: the error of the glow ridge's sub-pixel position across the
  thread (a parabola through the smoothed glow at the pixel and its two
  neighbours along the image axis nearer the ridge normal), for pixels
  within 0.8 px of the true centre line: the UV image's own localisation
  limit, whatever rule turns the glow into a label.

Offline analysis (numpy, OpenCV's Python bindings); prints a JSON object.
"""

import argparse
import json
import os
import sys

import cv2
import numpy as np


def read_frames(seq):
    fs = cv2.FileStorage(os.path.join(seq, "sequence.yml"), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        sys.exit(f"label_ceiling: {seq}: no sequence.yml")
    calib = cv2.FileStorage(os.path.join(seq, fs.getNode("calibration").string()), cv2.FILE_STORAGE_READ)
    P1, P2 = calib.getNode("P1").mat(), calib.getNode("P2").mat()
    if P1 is None or P2 is None:
        sys.exit(f"label_ceiling: {seq}: the calibration has no P1/P2 (a rectified rig is needed)")
    frames = []
    node = fs.getNode("frames")
    for i in range(node.size()):
        f = node.at(i)
        curve = f.getNode("gt_curve").mat()
        names = {k: f.getNode(k).string() for k in ("uv_left", "uv_right", "gt_mask_left", "gt_mask_right")}
        if curve is None or any(not v for v in names.values()):
            sys.exit(f"label_ceiling: {seq} frame {i}: needs gt_curve, uv_* and gt_mask_* (sim generate output)")
        frames.append((i, curve, names))
    return frames, (P1, P2)


def distance_to_curve(curve, P, height, width, reach=3.0):
    """Distance of every pixel centre within `reach` px to the projected polyline (99 elsewhere)."""
    X = np.hstack([curve, np.ones((len(curve), 1))]) @ P.T
    u, v = X[:, 0] / X[:, 2], X[:, 1] / X[:, 2]
    D = np.full((height, width), 99.0)
    for k in range(len(u) - 1):
        x0, y0, x1, y1 = u[k], v[k], u[k + 1], v[k + 1]
        xa, xb = int(max(0, np.floor(min(x0, x1) - reach))), int(min(width - 1, np.ceil(max(x0, x1) + reach)))
        ya, yb = int(max(0, np.floor(min(y0, y1) - reach))), int(min(height - 1, np.ceil(max(y0, y1) + reach)))
        if xa > xb or ya > yb:
            continue
        yy, xx = np.mgrid[ya:yb + 1, xa:xb + 1]
        ex, ey = x1 - x0, y1 - y0
        t = np.clip(((xx - x0) * ex + (yy - y0) * ey) / max(ex * ex + ey * ey, 1e-12), 0.0, 1.0)
        d = np.hypot(xx - x0 - t * ex, yy - y0 - t * ey)
        D[ya:yb + 1, xa:xb + 1] = np.minimum(D[ya:yb + 1, xa:xb + 1], d)
    return D


def ridge_offset(uv_rgb, sigma=0.7):
    """Sub-pixel distance of each pixel to the glow ridge, along the nearer image axis."""
    g = cv2.GaussianBlur(uv_rgb[:, :, 1].astype(np.float32), (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    dxx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    dyy = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3, borderType=cv2.BORDER_REPLICATE)
    dxy = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    half_trace = 0.5 * (dxx + dyy)
    l1 = half_trace - np.sqrt(np.maximum(0.0, half_trace ** 2 - (dxx * dyy - dxy ** 2)))
    nx, ny = dxy, l1 - dxx
    ax, ay = l1 - dyy, dxy
    swap = ax * ax + ay * ay > nx * nx + ny * ny
    nx, ny = np.where(swap, ax, nx), np.where(swap, ay, ny)
    norm = np.hypot(nx, ny) + 1e-12
    nx, ny = nx / norm, ny / norm
    gp = np.pad(g, 1, mode="edge")
    horizontal = np.abs(nx) >= np.abs(ny)
    a = np.where(horizontal, gp[1:-1, :-2], gp[:-2, 1:-1])
    b = np.where(horizontal, gp[1:-1, 2:], gp[2:, 1:-1])
    curvature = a - 2.0 * g + b
    t = 0.5 * (a - b) / np.where(curvature < 0, curvature, -1e-9)
    across = np.abs(t) * np.where(horizontal, np.abs(nx), np.abs(ny))
    return across, (curvature < 0) & (l1 < 0) & (np.abs(t) <= 1.0)


def scores(counts):
    tp, fp, fn = counts
    return {"iou": tp / max(tp + fp + fn, 1), "precision": tp / max(tp + fp, 1), "recall": tp / max(tp + fn, 1),
            "true_positive": int(tp), "false_positive": int(fp), "false_negative": int(fn)}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequences", nargs="+")
    p.add_argument("--labels", nargs="*", default=[],
                   help="the same sequences labelled by `suturebox label` (one DIR per SEQ, same order)")
    args = p.parse_args()
    if args.labels and len(args.labels) != len(args.sequences):
        sys.exit("label_ceiling: give one --labels DIR per SEQ")
    bins = [0.0, 0.5, 0.6, 1.0, 1.5, 3.0, 1e9]
    band, label = [0, 0, 0], [0, 0, 0]
    label_hist = np.zeros(len(bins) - 1, np.int64)
    errors = []
    images = 0
    for k, seq in enumerate(args.sequences):
        frames, (P1, P2) = read_frames(seq)
        labelled = {}
        if args.labels:
            lf = cv2.FileStorage(os.path.join(args.labels[k], "sequence.yml"), cv2.FILE_STORAGE_READ)
            node = lf.getNode("frames")
            for i in range(node.size()):
                f = node.at(i)
                labelled[int(f.getNode("index").real())] = (f.getNode("label_left").string(), f.getNode("label_right").string())
        for index, curve, names in frames:
            for side, P in (("left", P1), ("right", P2)):
                uv = cv2.imread(os.path.join(seq, names["uv_" + side]), cv2.IMREAD_COLOR)
                gt = cv2.imread(os.path.join(seq, names["gt_mask_" + side]), cv2.IMREAD_GRAYSCALE)
                if uv is None or gt is None:
                    sys.exit(f"label_ceiling: {seq} frame {index}: cannot read the {side} images")
                uv = cv2.cvtColor(uv, cv2.COLOR_BGR2RGB)
                gt = gt > 0
                D = distance_to_curve(curve, P, gt.shape[0], gt.shape[1])
                m = D <= 0.5
                band[0] += np.sum(m & gt); band[1] += np.sum(m & ~gt); band[2] += np.sum(~m & gt)
                if index in labelled:
                    name = labelled[index][0 if side == "left" else 1]
                    lab = cv2.imread(os.path.join(args.labels[k], name), cv2.IMREAD_GRAYSCALE) > 0
                    label[0] += np.sum(lab & gt); label[1] += np.sum(lab & ~gt); label[2] += np.sum(~lab & gt)
                    label_hist += np.histogram(D[lab], bins)[0]
                across, ok = ridge_offset(uv)
                near = ok & (D < 0.8)
                errors.append(across[near] - D[near])
                images += 1
    e = np.concatenate(errors) if errors else np.zeros(1)
    out = {"images": images, "band_vs_mask": scores(band),
           "subpixel_error_px": {"samples": int(e.size), "mean": float(e.mean()), "std": float(e.std()),
                                 "median_abs": float(np.median(np.abs(e))), "p90_abs": float(np.percentile(np.abs(e), 90))}}
    if args.labels:
        out["label_vs_mask"] = scores(label)
        out["label_pixels_by_distance_px"] = {f"{bins[i]}-{bins[i + 1] if bins[i + 1] < 1e8 else 'inf'}": int(label_hist[i])
                                              for i in range(len(bins) - 1)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
