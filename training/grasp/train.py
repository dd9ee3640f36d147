"""Trains the grasp network on `duqim-sim dataset` views, resumable across sessions.

One-cycle AdamW schedule defined in optimiser steps; the state is saved every
`--checkpoint-every` seconds, at every epoch end and after `--stop-after`
seconds; the same command resumes from `OUT/checkpoint.pt`.

    python -m grasp.train --data data/grasp-orderly --data data/grasp-random --out runs/grasp
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch

from progress import Eta

from .data import GraspDataset, load_split, loss
from .model import GraspNet, count_parameters


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, action="append", required=True, help="data set folder (repeatable)")
    p.add_argument("--labels", choices=["scene", "object"], default="scene",
                   help="scene: labels that clear the whole cell (Grasp/); object: each object's own "
                        "geometry over the floor (GraspObject/, the GR-ConvNet-faithful baseline)")
    p.add_argument("--split", default="trainval")
    p.add_argument("--val-split", default="test")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--epochs", type=int, default=12)
    p.add_argument("--max-steps", type=int, default=0, help="cap on steps (0 = none; CI smoke runs)")
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--channels", type=int, nargs=3, default=[16, 32, 48])
    p.add_argument("--blocks", type=int, default=4)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-every", type=float, default=300.0)
    p.add_argument("--stop-after", type=float, default=0.0)
    p.add_argument("--log-every", type=int, default=20)
    return p.parse_args(argv)


def save(path: Path, state: dict):
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


@torch.no_grad()
def validate(model, ds, batch: int) -> dict:
    """Mean loss terms, and how often the top-1 quality pixel of a view is a labelled grasp centre."""
    model.eval()
    terms, hits, n = {}, 0, 0
    for i in range(0, len(ds), batch):
        xs, ys = zip(*[ds[k] for k in range(i, min(i + batch, len(ds)))])
        x, y = torch.stack(xs), torch.stack(ys)
        pred = model(x)
        _, t = loss(pred, y)
        for k, v in t.items():
            terms[k] = terms.get(k, 0.0) + v * len(xs)
        top = pred[:, 0].flatten(1).argmax(1)
        hits += int((y[:, 0].flatten(1).gather(1, top[:, None]) > 0).sum())
        n += len(xs)
    model.train()
    out = {k: v / max(n, 1) for k, v in terms.items()}
    out["top1_on_label"] = hits / max(n, 1)
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    random.seed(args.seed)
    np.random.seed(args.seed)
    train_views = [v for d in args.data for v in load_split(d, args.split, args.labels)]
    val_views = [v for d in args.data for v in load_split(d, args.val_split, args.labels)]
    if not train_views:
        print("error: no training views", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    ds = GraspDataset(train_views, augment=True, seed=args.seed)
    val = GraspDataset(val_views, augment=False)
    model = GraspNet(tuple(args.channels), args.blocks)
    steps_per_epoch = (len(ds) + args.batch - 1) // args.batch
    total = steps_per_epoch * args.epochs
    if args.max_steps:
        total = min(total, args.max_steps)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=max(1, total), pct_start=0.2,
                                                div_factor=20.0, final_div_factor=100.0)
    ck_path = args.out / "checkpoint.pt"
    step, epoch, pos = 0, 0, 0
    if ck_path.is_file():
        ck = torch.load(ck_path, weights_only=False)
        if ck.get("total", total) != total:
            print(f"error: {ck_path} was written for {ck['total']} steps, these options give {total}; "
                  f"resume with the original --epochs/--max-steps/--batch or use a new --out", file=sys.stderr)
            return 2
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        step, epoch, pos = ck["step"], ck["epoch"], ck["pos"]
        print(f"resumed at step {step}/{total} (epoch {epoch}, position {pos})")
    print(f"{len(ds)} training views, {len(val)} validation views, {count_parameters(model)} parameters, "
          f"{total} steps of batch {args.batch}")
    log = (args.out / "log.jsonl").open("a")
    start = last_ck = time.time()
    eta = Eta(step, total)

    def checkpoint():
        save(ck_path, {"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                       "step": step, "epoch": epoch, "pos": pos, "config": model.config, "total": total})

    model.train()
    while step < total:
        ds.epoch = epoch
        order = list(range(len(ds)))
        random.Random(args.seed * 1000 + epoch).shuffle(order)
        while pos < len(order) and step < total:
            idx = order[pos:pos + args.batch]
            xs, ys = zip(*[ds[k] for k in idx])
            pred = model(torch.stack(xs))
            total_loss, terms = loss(pred, torch.stack(ys))
            opt.zero_grad()
            total_loss.backward()
            opt.step()
            sched.step()
            step += 1
            pos += len(idx)
            if step % args.log_every == 0:
                rec = {"step": step, "epoch": epoch, "loss": float(total_loss), **terms,
                       "lr": sched.get_last_lr()[0], "elapsed_s": round(time.time() - start, 1),
                       "eta_s": round(eta.seconds(step) or 0.0), "of_steps": total}
                log.write(json.dumps(rec) + "\n")
                log.flush()
                print(json.dumps(rec), flush=True)
            now = time.time()
            if now - last_ck > args.checkpoint_every:
                checkpoint()
                last_ck = now
            if args.stop_after and now - start > args.stop_after:
                checkpoint()
                print(f"stopped after {now - start:.0f} s at step {step}; run again to resume")
                return 0
        if pos >= len(order):
            epoch += 1
            pos = 0
            v = validate(model, val, args.batch) if len(val) else {}
            rec = {"epoch_end": epoch, "step": step, **{f"val_{k}": x for k, x in v.items()}}
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print(json.dumps(rec), flush=True)
            checkpoint()
    v = validate(model, val, args.batch) if len(val) else {}
    torch.save({"model": model.state_dict(), "config": model.config, "val": v}, args.out / "model.pt")
    print(f"done: {json.dumps(v)}; wrote {args.out / 'model.pt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
