"""Train the suturebox thread-detector U-Net.

Run with the system interpreter (it has torch and cv2):

    /usr/bin/python3 tools/train/train.py --data DATA_ROOT --out runs/r1 --steps 20000

DATA_ROOT/train and DATA_ROOT/val hold sequence folders with sequence.yml.
See tools/train/README.md for every option.
"""

import argparse
import json
import math
import os
import random
import sys
import time

import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import data as D  # noqa: E402
from unet import ARCHS, build_model, resolve_arch, channels_str, count_params, tile_multiple  # noqa: E402

DEFAULT_CHANNELS = "4,8,16,32"


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="dataset root holding train/ and val/")
    p.add_argument("--out", required=True, help="output folder (checkpoint.pt, train-log.json, train.log)")
    p.add_argument("--label-source", choices=["label", "gt"], default="label",
                   help="training targets: self-supervised label_* masks (default) or exact gt_mask_*")
    p.add_argument("--arch", choices=ARCHS, default="unet",
                   help="unet (full resolution, default) or halfres (the U-Net at half resolution; unet.py)")
    p.add_argument("--channels", default=DEFAULT_CHANNELS,
                   help="widths per resolution level incl. bottleneck (default %(default)s)")
    p.add_argument("--levels", type=int, default=0,
                   help="pooling levels; 0 = len(channels)-1 (must equal that if given)")
    p.add_argument("--tile", type=int, default=64, help="training crop side in px (default 64)")
    p.add_argument("--batch", type=int, default=32, help="crops per step (default 32)")
    p.add_argument("--steps", type=int, default=2000, help="total optimiser steps; the LR schedule spans them")
    p.add_argument("--max-minutes", type=float, default=0.0,
                   help="wall-clock cap on training in minutes (0 = none); stops cleanly")
    p.add_argument("--lr", type=float, default=2e-3, help="Adam peak LR, cosine decay to 5%% (default 2e-3)")
    p.add_argument("--p-thread", type=float, default=0.75,
                   help="probability a crop is centred near a label-thread pixel (default 0.75)")
    p.add_argument("--init", default="",
                   help="start from this checkpoint's weights (same --arch/--channels), e.g. to train on "
                        "with a fresh LR schedule")
    p.add_argument("--seed", type=int, default=1, help="seed for python, numpy, torch (default 1)")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    p.add_argument("--log-every", type=int, default=50, help="log step/loss/elapsed every N steps")
    p.add_argument("--val-every", type=int, default=500, help="validate every N steps (and at the end)")
    p.add_argument("--val-crops", type=int, default=512, help="fixed seeded validation crops (default 512)")
    p.add_argument("--val-seed", type=int, default=12345, help="seed of the validation crop set")
    p.add_argument("--val-margin", type=int, default=4,
                   help="px at each crop edge excluded from val metrics, as the product discards (default 4)")
    p.add_argument("--max-images", type=int, default=0, help="load at most N images per split (0 = all; debugging)")
    a = p.parse_args(argv)
    a.channels_list, a.levels = resolve_arch(a.channels, a.levels)
    a.channels = channels_str(a.channels_list)
    if a.tile % tile_multiple(a.arch, a.levels):
        p.error(f"--tile {a.tile} must be a multiple of {tile_multiple(a.arch, a.levels)} for --arch {a.arch}")
    return a


def seed_everything(seed):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    try:
        torch.use_deterministic_algorithms(True)
        return True
    except Exception:  # pragma: no cover - older torch
        return False


def lr_at(step, total, base):
    """Cosine decay from base to 5% of base over `total` steps."""
    t = min(step / max(total, 1), 1.0)
    return base * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * t)))


@torch.no_grad()
def predict(model, x_u8, chunk=128):
    """Probabilities [N,H,W] for uint8 NHWC crops, model in eval mode."""
    was_training = model.training
    model.eval()
    out = []
    for i in range(0, len(x_u8), chunk):
        xb = torch.from_numpy(D.to_input(x_u8[i:i + chunk]))
        out.append(torch.sigmoid(model(xb))[:, 0].numpy())
    model.train(was_training)
    return np.concatenate(out, 0)


def evaluate(model, val, margin):
    x, y, g = val
    prob = predict(model, x)
    pred = prob > 0.5
    res = {"vs_label": D.metrics_from_counts(*D.mask_counts(pred, y, margin))}
    if g is not None:
        res["vs_gt"] = D.metrics_from_counts(*D.mask_counts(pred, g, margin))
    # BCE of the probabilities against the labels (for curves)
    p = np.clip(prob, 1e-7, 1 - 1e-7)
    yf = y.astype(np.float32)
    res["bce_vs_label"] = float(-(yf * np.log(p) + (1 - yf) * np.log(1 - p)).mean())
    return res


def fmt_metrics(m):
    s = f"vs labels IoU {m['vs_label']['iou']:.4f} P {m['vs_label']['precision']:.4f} " \
        f"R {m['vs_label']['recall']:.4f}"
    if "vs_gt" in m:
        s += f" | vs gt IoU {m['vs_gt']['iou']:.4f} P {m['vs_gt']['precision']:.4f} " \
             f"R {m['vs_gt']['recall']:.4f}"
    return s


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    log_path = os.path.join(args.out, "train.log")
    logf = open(log_path, "w")

    def log(msg):
        print(msg, flush=True)
        logf.write(msg + "\n")
        logf.flush()

    torch.set_num_threads(args.threads)
    deterministic = seed_everything(args.seed)
    log(f"args: {json.dumps(vars(args), sort_keys=True)}")
    log(f"torch {torch.__version__}, threads {torch.get_num_threads()}, deterministic {deterministic}")

    t_load = time.time()
    train_ds = D.ImageSet(os.path.join(args.data, "train"), args.label_source, log=log,
                          max_images=args.max_images)
    val_ds = D.ImageSet(os.path.join(args.data, "val"), args.label_source, need_gt=True, log=log,
                        max_images=args.max_images)
    for ds, name in ((train_ds, "train"), (val_ds, "val")):
        h, w = ds.images[0].shape[:2]
        if min(h, w) < args.tile:
            raise SystemExit(f"{name} images ({w}x{h}) are smaller than --tile {args.tile}")
    val = D.fixed_crops(val_ds, args.val_crops, args.tile, args.val_seed, args.p_thread)
    val_label_frac = float(val[1][..., args.val_margin:args.tile - args.val_margin,
                                  args.val_margin:args.tile - args.val_margin].mean())
    log(f"data loaded in {time.time() - t_load:.1f} s; {args.val_crops} val crops "
        f"(label fraction {val_label_frac:.4f}, gt {'yes' if val[2] is not None else 'no'})")

    model = build_model(args.arch, args.channels_list, args.levels)
    log(f"model: {args.arch}, channels {args.channels}, levels {args.levels}, {count_params(model)} parameters")
    if args.init:
        init = torch.load(args.init, map_location="cpu")
        model.load_state_dict(init["state_dict"])  # refuses a checkpoint of another shape
        log(f"initialised from {args.init} (its step {init.get('step')})")
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    loss_fn = nn.BCEWithLogitsLoss()  # plain BCE, no positive-class weighting
    rng = np.random.default_rng(args.seed)

    best = None
    history = []
    t0 = time.time()
    step = 0
    stopped_by = "steps"
    loss_acc, loss_n = 0.0, 0
    model.train()
    while step < args.steps:
        if args.max_minutes > 0 and time.time() - t0 >= args.max_minutes * 60.0:
            stopped_by = "max-minutes"
            log(f"wall-clock cap of {args.max_minutes} min reached after {step} steps")
            break
        lr = lr_at(step, args.steps, args.lr)
        for gparam in opt.param_groups:
            gparam["lr"] = lr
        xb, yb = D.train_batch(rng, train_ds, args.batch, args.tile, args.p_thread)
        xb, yb = torch.from_numpy(xb), torch.from_numpy(yb)
        opt.zero_grad(set_to_none=True)
        loss = loss_fn(model(xb), yb)
        loss.backward()
        opt.step()
        step += 1
        loss_acc += float(loss)
        loss_n += 1
        if step % args.log_every == 0 or step == args.steps:
            log(f"step {step} loss {loss_acc / loss_n:.5f} lr {lr:.2e} elapsed {time.time() - t0:.1f} s")
            loss_acc, loss_n = 0.0, 0
        if step % args.val_every == 0 and step < args.steps:
            best = validate_and_keep(model, val, args, step, t0, history, best, log)

    best = validate_and_keep(model, val, args, step, t0, history, best, log, final=True)
    wall = time.time() - t0
    final = history[-1]["metrics"] if history else None
    torch.save({"state_dict": model.state_dict(), "args": vars(args), "step": step},
               os.path.join(args.out, "checkpoint-last.pt"))
    summary = {
        "args": vars(args),
        "steps_done": step,
        "stopped_by": stopped_by,
        "wall_seconds": wall,
        "seconds_per_step": wall / max(step, 1),
        "deterministic": deterministic,
        "torch_version": torch.__version__,
        "parameters": count_params(model),
        "train_images": len(train_ds),
        "val_images": len(val_ds),
        "final_metrics": final,
        "best_step": best["step"] if best else None,
        "best_metrics": best["metrics"] if best else None,
        "history": history,
        "checkpoint": "checkpoint.pt",
    }
    with open(os.path.join(args.out, "train-log.json"), "w") as f:
        json.dump(summary, f, indent=2)
    log(f"done: {step} steps in {wall:.1f} s ({wall / max(step, 1) * 1000:.1f} ms/step); "
        f"best step {summary['best_step']} -> {os.path.join(args.out, 'checkpoint.pt')}")
    logf.close()
    return 0


def validate_and_keep(model, val, args, step, t0, history, best, log, final=False):
    m = evaluate(model, val, args.val_margin)
    history.append({"step": step, "elapsed": time.time() - t0, "metrics": m})
    tag = "final val" if final else "val"
    log(f"{tag} step {step}: {fmt_metrics(m)} bce {m['bce_vs_label']:.5f}")
    # selection uses the labels only: a real lab has no exact masks
    if best is None or m["vs_label"]["iou"] > best["metrics"]["vs_label"]["iou"]:
        best = {"step": step, "metrics": m}
        torch.save({"state_dict": model.state_dict(), "args": vars(args), "step": step,
                    "val_metrics": m}, os.path.join(args.out, "checkpoint.pt"))
        log(f"  new best (val IoU vs labels {m['vs_label']['iou']:.4f}) saved at step {step}")
    return best


if __name__ == "__main__":
    try:
        sys.exit(main())
    except RuntimeError as e:  # data errors: one clear line, no traceback
        D.eprint(f"train.py: error: {e}")
        sys.exit(2)
