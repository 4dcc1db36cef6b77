"""Dataset reading, crop sampling and mask metrics for the U-Net trainer.

Layout: ROOT/<split>/<sequence>/sequence.yml (sequence folders exactly one
below the split folder). Each frame of ``frames`` names ``left``/``right``
(P6 PPM RGB) and ``label_left``/``label_right`` (P5 PGM, >127 = thread, the
self-supervised UV labels) and ``gt_mask_left``/``gt_mask_right`` (P5, exact,
evaluation only). Paths are relative to the sequence folder. Left and right
are separate training images.
"""

import os
import sys

import cv2
import numpy as np


# ----------------------------------------------------------------- PNM ----
def read_pnm(path):
    """Binary P5/P6 with maxval 255 -> uint8 array (H, W) or (H, W, 3)."""
    with open(path, "rb") as f:
        buf = f.read()
    pos = 0
    tokens = []
    while len(tokens) < 4:
        # skip whitespace and comments
        while pos < len(buf) and (buf[pos:pos + 1].isspace() or buf[pos:pos + 1] == b"#"):
            if buf[pos:pos + 1] == b"#":
                nl = buf.find(b"\n", pos)
                pos = len(buf) if nl < 0 else nl + 1
            else:
                pos += 1
        start = pos
        while pos < len(buf) and not buf[pos:pos + 1].isspace() and buf[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise ValueError(f"{path}: truncated PNM header")
        tokens.append(buf[start:pos])
    pos += 1  # exactly one whitespace byte after maxval
    magic = tokens[0]
    if magic not in (b"P5", b"P6"):
        raise ValueError(f"{path}: not a binary PGM/PPM (magic {magic!r})")
    try:
        w, h, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    except ValueError:
        raise ValueError(f"{path}: bad PNM header {tokens!r}")
    if maxval != 255:
        raise ValueError(f"{path}: maxval {maxval}, only 255 is supported")
    ch = 3 if magic == b"P6" else 1
    n = w * h * ch
    if len(buf) - pos < n:
        raise ValueError(f"{path}: {len(buf) - pos} pixel bytes, expected {n}")
    arr = np.frombuffer(buf, dtype=np.uint8, count=n, offset=pos)
    return arr.reshape((h, w, 3) if ch == 3 else (h, w)).copy()


# ------------------------------------------------------------ sequences ----
LABEL_KEYS = {"label": ("label_left", "label_right"), "gt": ("gt_mask_left", "gt_mask_right")}
GT_KEYS = ("gt_mask_left", "gt_mask_right")
IMAGE_KEYS = ("left", "right")


def find_sequences(split_dir):
    """Sequence folders one level below split_dir that hold a sequence.yml."""
    if not os.path.isdir(split_dir):
        return []
    out = []
    for name in sorted(os.listdir(split_dir)):
        yml = os.path.join(split_dir, name, "sequence.yml")
        if os.path.isfile(yml):
            out.append(os.path.join(split_dir, name))
    return out


def _str_key(node, key):
    sub = node.getNode(key)
    if sub.empty() or sub.isNone():
        return None
    s = sub.string()
    return s if s else None


def list_images(split_dir, label_source):
    """[(image_path, label_path, gt_path_or_None, tier, tag)] for a split."""
    seqs = find_sequences(split_dir)
    items = []
    lkeys = LABEL_KEYS[label_source]
    for seq in seqs:
        yml = os.path.join(seq, "sequence.yml")
        fs = cv2.FileStorage(yml, cv2.FILE_STORAGE_READ)
        if not fs.isOpened():
            raise RuntimeError(f"cannot open {yml}")
        frames = fs.getNode("frames")
        if not frames.isSeq():
            raise RuntimeError(f"{yml}: 'frames' is not a sequence")
        for i in range(frames.size()):
            fr = frames.at(i)
            tnode = fr.getNode("tier")
            tier = int(tnode.real()) if not (tnode.empty() or tnode.isNone()) else 0
            for side in range(2):
                img = _str_key(fr, IMAGE_KEYS[side])
                lab = _str_key(fr, lkeys[side])
                gt = _str_key(fr, GT_KEYS[side])
                if img is None:
                    raise RuntimeError(f"{yml}: frame {i} has no '{IMAGE_KEYS[side]}'")
                if lab is None:
                    hint = " (use --label-source gt for data without self-supervised labels)" \
                        if label_source == "label" else ""
                    raise RuntimeError(f"{yml}: frame {i} has no '{lkeys[side]}'{hint}")
                items.append((os.path.join(seq, img), os.path.join(seq, lab),
                              os.path.join(seq, gt) if gt else None, tier,
                              f"{os.path.basename(seq)}#{i}{'LR'[side]}"))
        fs.release()
    return items


class ImageSet:
    """All images of one split preloaded as uint8 (RGB HxWx3, masks HxW 0/1)."""

    def __init__(self, split_dir, label_source, need_gt=False, log=print, max_images=0):
        items = list_images(split_dir, label_source)
        if max_images > 0:
            items = items[:max_images]
        if not items:
            raise RuntimeError(f"no sequences with frames under {split_dir}")
        self.images, self.labels, self.gts, self.tiers, self.tags = [], [], [], [], []
        self.pos = []  # flat indices of label-thread pixels per image
        self.has_gt = all(it[2] is not None for it in items)
        nbytes = 0
        for img_p, lab_p, gt_p, tier, tag in items:
            img = read_pnm(img_p)
            if img.ndim != 3:
                raise RuntimeError(f"{img_p}: expected a P6 RGB image")
            lab = read_pnm(lab_p)
            if lab.ndim != 2 or lab.shape != img.shape[:2]:
                raise RuntimeError(f"{lab_p}: expected a P5 mask of size {img.shape[1]}x{img.shape[0]}")
            lab = (lab > 127).astype(np.uint8)
            self.images.append(img)
            self.labels.append(lab)
            if self.has_gt:
                gt = read_pnm(gt_p)
                if gt.shape != img.shape[:2]:
                    raise RuntimeError(f"{gt_p}: mask size differs from the image")
                self.gts.append((gt > 127).astype(np.uint8))
                nbytes += gt.nbytes
            self.pos.append(np.flatnonzero(lab).astype(np.int64))
            self.tiers.append(tier)
            self.tags.append(tag)
            nbytes += img.nbytes + lab.nbytes
        if need_gt and not self.has_gt:
            log(f"note: {split_dir} lacks gt masks on some frames; gt metrics are skipped")
        self.with_pos = [i for i, p in enumerate(self.pos) if p.size > 0]
        log(f"loaded {len(self.images)} images from {split_dir} "
            f"({nbytes / 2**20:.0f} MiB, {len(self.with_pos)} with thread pixels, "
            f"label fraction {self.label_fraction():.4f})")

    def __len__(self):
        return len(self.images)

    def label_fraction(self):
        tot = sum(l.size for l in self.labels)
        return sum(int(p.size) for p in self.pos) / max(tot, 1)


def sample_origin(rng, ds, tile, p_thread=0.75):
    """(image index, y0, x0) of one crop under the sampling rule."""
    if ds.with_pos and rng.random() < p_thread:
        k = ds.with_pos[int(rng.integers(len(ds.with_pos)))]
        h, w = ds.labels[k].shape
        flat = ds.pos[k][int(rng.integers(ds.pos[k].size))]
        py, px = divmod(int(flat), w)
        # the thread pixel lands uniformly anywhere inside the crop
        y0 = py - int(rng.integers(tile))
        x0 = px - int(rng.integers(tile))
        y0 = min(max(y0, 0), h - tile)
        x0 = min(max(x0, 0), w - tile)
    else:
        k = int(rng.integers(len(ds.images)))
        h, w = ds.labels[k].shape
        y0 = int(rng.integers(h - tile + 1))
        x0 = int(rng.integers(w - tile + 1))
    return k, y0, x0


def crop(ds, k, y0, x0, tile):
    img = ds.images[k][y0:y0 + tile, x0:x0 + tile]
    lab = ds.labels[k][y0:y0 + tile, x0:x0 + tile]
    gt = ds.gts[k][y0:y0 + tile, x0:x0 + tile] if ds.has_gt else None
    return img, lab, gt


def augment(rng, img, lab):
    """Random h/v flips and 90-degree rotations (the dihedral group)."""
    if rng.random() < 0.5:
        img, lab = img[:, ::-1], lab[:, ::-1]
    if rng.random() < 0.5:
        img, lab = img[::-1], lab[::-1]
    r = int(rng.integers(4))
    if r:
        img, lab = np.rot90(img, r, axes=(0, 1)), np.rot90(lab, r, axes=(0, 1))
    return img, lab


def train_batch(rng, ds, batch, tile, p_thread=0.75):
    """float32 NCHW RGB in [0,1], float32 N1HW 0/1 targets."""
    x = np.empty((batch, tile, tile, 3), np.uint8)
    y = np.empty((batch, tile, tile), np.uint8)
    for b in range(batch):
        k, y0, x0 = sample_origin(rng, ds, tile, p_thread)
        img, lab, _ = crop(ds, k, y0, x0, tile)
        img, lab = augment(rng, img, lab)
        x[b] = img
        y[b] = lab
    return to_input(x), y[:, None].astype(np.float32)


def to_input(x_nhwc_u8):
    return np.ascontiguousarray(x_nhwc_u8.transpose(0, 3, 1, 2)).astype(np.float32) / 255.0


def fixed_crops(ds, n, tile, seed, p_thread=0.75):
    """A seeded, fixed set of n crops (no augmentation): x, labels, gt-or-None."""
    rng = np.random.default_rng(seed)
    x = np.empty((n, tile, tile, 3), np.uint8)
    y = np.empty((n, tile, tile), np.uint8)
    g = np.empty((n, tile, tile), np.uint8) if ds.has_gt else None
    for b in range(n):
        k, y0, x0 = sample_origin(rng, ds, tile, p_thread)
        img, lab, gt = crop(ds, k, y0, x0, tile)
        x[b], y[b] = img, lab
        if g is not None:
            g[b] = gt
    return x, y, g


# -------------------------------------------------------------- metrics ----
def mask_counts(pred, target, margin=0):
    """tp, fp, fn of boolean arrays [..., H, W], ignoring `margin` px at edges."""
    if margin > 0:
        pred = pred[..., margin:-margin, margin:-margin]
        target = target[..., margin:-margin, margin:-margin]
    pred = pred.astype(bool)
    target = target.astype(bool)
    tp = int(np.count_nonzero(pred & target))
    fp = int(np.count_nonzero(pred & ~target))
    fn = int(np.count_nonzero(~pred & target))
    return tp, fp, fn


def metrics_from_counts(tp, fp, fn):
    iou = tp / (tp + fp + fn) if tp + fp + fn else 1.0
    prec = tp / (tp + fp) if tp + fp else 1.0
    rec = tp / (tp + fn) if tp + fn else 1.0
    return {"iou": iou, "precision": prec, "recall": rec, "tp": tp, "fp": fp, "fn": fn}


def eprint(*a):
    print(*a, file=sys.stderr, flush=True)
