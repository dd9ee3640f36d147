"""Trains Adj-Net in the paper's two stages, resumable across sessions.

Stage 1 ("detector"): γ_adj = 0. Stage 2 ("adjacency"): the full loss of
eq. (10) with AdamW. Each stage runs a one-cycle (super-convergence) schedule
defined in optimiser steps, so a slow or noisy machine changes the wall time,
never the schedule. The state (model, optimiser, schedule, stage, epoch,
position in the epoch) is saved every `--checkpoint-every` seconds, at every
epoch end and when `--stop-after` seconds have passed; running the same
command again resumes from `OUT/checkpoint.pt`, on this machine or another.

    python -m adjnet.train --data data/train-orderly --data data/train-random --out runs/adjnet
    torchrun --nproc_per_node 2 -m adjnet.train --threads 1 ...     # data-parallel (DDP) on 2 CPU processes
    torchrun --nproc_per_node 8 -m adjnet.train --device cuda ...   # on 8 GPUs (NCCL)

Data-parallel runs split every batch of `--batch` images across the ranks, so the schedule (steps, batch, learning
rate) is the same for any number of processes and a checkpoint resumes under any of them. Rank 0 alone writes
checkpoints, logs and validation figures. Each rank prints a digest of its parameters at the end, so a run can
show that the replicas stayed identical.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel

from progress import Eta

from .data import VmrdDataset, collate, load_split
from .loss import Weights, cxcywh_to_xyxy, generalized_iou, total_loss
from .model import AdjNet

STAGES = ("detector", "adjacency")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, action="append", required=True, help="VMRD-layout folder (repeatable)")
    p.add_argument("--split", default="trainval")
    p.add_argument("--val-split", default="test", help="split of the --data folders used for monitoring")
    p.add_argument("--out", type=Path, required=True, help="run folder (checkpoints, log.jsonl, model.pt)")
    p.add_argument("--detector-epochs", type=int, default=40)
    p.add_argument("--adjacency-epochs", type=int, default=20)
    p.add_argument("--max-steps", type=int, default=0, help="cap on steps per stage (0 = none; CI smoke runs)")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr-detector", type=float, default=4e-4)
    p.add_argument("--lr-adjacency", type=float, default=2e-4)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--gamma-adj", type=float, default=2.0)
    p.add_argument("--queries", type=int, default=32)
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--enc-layers", type=int, default=2)
    p.add_argument("--dec-layers", type=int, default=3)
    p.add_argument("--paper-head", action="store_true", help="adjacency head on g(x_e) ∪ x_b only (eq. 5)")
    p.add_argument("--depth", action="store_true", help="RGB-D input (depth as a fourth channel); with an RGB "
                   "--init, the new depth weights start at zero, so training starts from the RGB model's figures")
    p.add_argument("--init", type=Path, help="weights to start from when OUT has no checkpoint "
                   "(a model.pt, or adjnet.warm_start's output from a committed ONNX model)")
    p.add_argument("--threads", type=int, default=2, help="CPU threads per process")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                   help="cuda: one GPU per process (LOCAL_RANK under torchrun)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint-every", type=float, default=300.0, help="seconds")
    p.add_argument("--stop-after", type=float, default=0.0, help="seconds; checkpoint and exit (0 = run to the end)")
    p.add_argument("--val-images", type=int, default=200)
    p.add_argument("--log-every", type=int, default=20, help="steps")
    return p.parse_args(argv)


def make_optimizer(model, stage: str, args, steps: int):
    lr = args.lr_detector if stage == "detector" else args.lr_adjacency
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(1, steps), pct_start=0.2,
                                                div_factor=20.0, final_div_factor=100.0)
    return opt, sched


class _Training(torch.nn.Module):
    """`forward` = `AdjNet.forward_train`, so DistributedDataParallel's hooks see the training pass."""

    def __init__(self, model: AdjNet):
        super().__init__()
        self.model = model

    def forward(self, images):
        return self.model.forward_train(images)


def parameter_digest(model: torch.nn.Module) -> str:
    """sha256 over every parameter's bytes, in order: equal digests mean identical replicas."""
    h = hashlib.sha256()
    for p in model.parameters():
        h.update(p.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def config_of(ck: dict) -> dict:
    """A saved model's configuration; files written before RGB-D models existed hold RGB ones."""
    return {"in_channels": 3, **ck["config"]}


def to_device(images, targets, device):
    return images.to(device), [{k: v.to(device) for k, v in t.items()} for t in targets]


def save(path: Path, state: dict):
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)  # never leave a half-written checkpoint


@torch.no_grad()
def validate(model, ds, limit: int, batch: int) -> dict:
    """Quick monitoring figures: recall/precision at IoU 0.5 and relation accuracy of matched pairs."""
    model.eval()
    tp = fp = gt = 0
    rel_ok = rel_n = 0
    for start in range(0, min(limit, len(ds)), batch):
        items = [ds[k] for k in range(start, min(start + batch, limit, len(ds)))]
        device = next(model.parameters()).device
        images, targets = to_device(*collate(items), device)
        logits, boxes, adj = model(images)
        keep_p = 1 - logits.softmax(-1)[..., -1]
        for b, t in enumerate(targets):
            keep = (keep_p[b] > 0.5).nonzero().flatten()
            gt += len(t["labels"])
            if len(keep) == 0:
                continue
            if len(t["labels"]) == 0:
                fp += len(keep)
                continue
            iou = generalized_iou(cxcywh_to_xyxy(boxes[b, keep]), cxcywh_to_xyxy(t["boxes"]))
            used, pairs = set(), []
            for k in keep_p[b, keep].argsort(descending=True).tolist():
                j = int(iou[k].argmax())
                if iou[k, j] > 0.5 and j not in used:
                    used.add(j)
                    pairs.append((int(keep[k]), j))
                    tp += 1
                else:
                    fp += 1
            for qa, ta in pairs:
                for qb, tb in pairs:
                    if qa != qb:
                        rel_ok += int((adj[b, qa, qb] > 0.5) == (t["rel"][ta, tb] > 0.5))
                        rel_n += 1
    model.train()
    return {"recall": tp / max(1, gt), "precision": tp / max(1, tp + fp), "rel_acc": rel_ok / max(1, rel_n)}


def main(argv=None) -> int:
    args = parse_args(argv)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if args.device == "cuda":
        if not torch.cuda.is_available():
            print("error: --device cuda but PyTorch sees no GPU (torch.cuda.is_available() is False); "
                  "train with --device cpu or install a CUDA build of torch", file=sys.stderr)
            return 2
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        device = torch.device("cuda", local)
    else:
        device = torch.device("cpu")
    if world > 1:
        dist.init_process_group("nccl" if args.device == "cuda" else "gloo")
    try:
        return _train(args, rank, world, device)
    finally:
        if world > 1:
            dist.destroy_process_group()


def _train(args, rank: int, world: int, device: torch.device) -> int:
    lead = rank == 0

    def say(*a, **k):
        if lead:
            print(*a, **k)

    torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    train = [s for d in args.data for s in load_split(d, args.split)]
    val = [s for d in args.data for s in load_split(d, args.val_split)]
    if not train:
        print(f"error: no training images in {args.data} ({args.split})", file=sys.stderr)
        return 2
    if args.batch < world:
        print(f"error: --batch {args.batch} is smaller than the {world} processes; each needs an image",
              file=sys.stderr)
        return 2
    most = max(len(s.labels) for s in train)
    if args.queries < 2 * most:
        print(f"error: --queries {args.queries} is below twice the largest object count ({most})", file=sys.stderr)
        return 2
    ds = VmrdDataset(train, augment=True, seed=args.seed, depth=args.depth)
    vds = VmrdDataset(val, augment=False, depth=args.depth)
    model = AdjNet(num_classes=1, queries=args.queries, hidden=args.hidden, enc_layers=args.enc_layers,
                   dec_layers=args.dec_layers, adj_decoder_features=not args.paper_head,
                   in_channels=4 if args.depth else 3)
    w = Weights()
    steps_per_epoch = math.ceil(len(ds) / args.batch)
    epochs = {"detector": args.detector_epochs, "adjacency": args.adjacency_epochs}

    def stage_steps(stage):
        n = epochs[stage] * steps_per_epoch
        return min(n, args.max_steps) if args.max_steps else n

    ckpt_path = args.out / "checkpoint.pt"
    state = {"stage": 0, "epoch": 0, "batch": 0, "step": 0, "elapsed": 0.0}
    opt = sched = None
    if ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False, map_location="cpu")
        if config_of(ck) != model.config:
            print(f"error: {ckpt_path} was trained with {ck['config']}, not {model.config}; use another --out",
                  file=sys.stderr)
            return 2
        model.load_state_dict(ck["model"])
        model.to(device)
        state = ck["state"]
        if state["stage"] < len(STAGES):
            opt, sched = make_optimizer(model, STAGES[state["stage"]], args, stage_steps(STAGES[state["stage"]]))
            if ck.get("optimizer"):
                opt.load_state_dict(ck["optimizer"])
                sched.load_state_dict(ck["scheduler"])
        say(f"resumed {ckpt_path}: stage {state['stage']} epoch {state['epoch']} batch {state['batch']}")
    elif args.init:
        if not args.init.is_file():
            print(f"error: --init {args.init} not found (python -m adjnet.warm_start writes one from an ONNX model)",
                  file=sys.stderr)
            return 2
        ck = torch.load(args.init, weights_only=False, map_location="cpu")
        cfg = config_of(ck)
        if cfg == model.config:
            model.load_state_dict(ck["model"])
            say(f"starting from {args.init}", flush=True)
        elif args.depth and cfg == {**model.config, "in_channels": 3}:
            rgb = AdjNet(**cfg)
            rgb.load_state_dict(ck["model"])
            model.load_state_dict(rgb.with_depth().state_dict())
            say(f"starting from {args.init} (an RGB model), its first convolution widened by a zero depth channel",
                flush=True)
        else:
            print(f"error: --init {args.init} holds a model built with {cfg}, not {model.config}; "
                  f"pass the matching --queries/--hidden/--enc-layers/--dec-layers/--paper-head/--depth",
                  file=sys.stderr)
            return 2
    model.to(device)
    params = sum(p.numel() for p in model.parameters())
    say(f"Adj-Net {params / 1e6:.2f} M parameters; {len(ds)} training images ({steps_per_epoch} steps/epoch), "
        f"{len(vds)} validation; {world} process(es) on {device}, threads {args.threads} each", flush=True)
    log = (args.out / "log.jsonl").open("a") if lead else None
    t_start = time.monotonic()
    t_ckpt = t_start
    elapsed0 = state["elapsed"]

    def checkpoint():
        if not lead:
            return
        state["elapsed"] = elapsed0 + time.monotonic() - t_start
        save(ckpt_path, {"model": model.state_dict(), "config": model.config, "state": state,
                         "optimizer": opt.state_dict() if opt else None,
                         "scheduler": sched.state_dict() if sched else None})

    model.train()
    while state["stage"] < len(STAGES):
        stage = STAGES[state["stage"]]
        total_steps = stage_steps(stage)
        gamma = 0.0 if stage == "detector" else args.gamma_adj
        if opt is None:
            opt, sched = make_optimizer(model, stage, args, total_steps)
        net = _Training(model)
        eta = Eta(state["step"], total_steps)
        if world > 1:
            # Stage 1 leaves the adjacency head out of the loss: DDP must not wait for its gradients.
            net = DistributedDataParallel(net, find_unused_parameters=gamma == 0.0)
        while state["step"] < total_steps:
            ds.epoch = state["epoch"]
            order = torch.randperm(len(ds), generator=torch.Generator().manual_seed(args.seed * 1000 + state["epoch"]))
            t_epoch = time.monotonic()
            seen = 0
            while state["batch"] < steps_per_epoch and state["step"] < total_steps:
                idx = order[state["batch"] * args.batch:(state["batch"] + 1) * args.batch].tolist()
                # Every rank draws the same order; rank r takes every world-th image of the batch (a short
                # last batch repeats its first image where it has fewer images than ranks).
                mine = idx[rank::world] or idx[:1]
                images, targets = to_device(*collate([ds[k] for k in mine]), device)
                outs = net(images)
                loss, parts, _ = total_loss(outs, targets, w, 1, gamma)
                now = time.monotonic()
                # One collective decides for all ranks, so none is left waiting: a bad loss anywhere, or rank
                # 0's clock running past --stop-after.
                flags = torch.tensor([float(not torch.isfinite(loss)),
                                      float(lead and args.stop_after > 0 and now - t_start > args.stop_after)],
                                     device=device)
                if world > 1:
                    dist.all_reduce(flags, op=dist.ReduceOp.MAX)
                if flags[0] > 0:
                    print(f"error: loss is {float(loss)} at {stage} step {state['step']} (rank {rank}); "
                          f"resume from the last checkpoint with a lower learning rate", file=sys.stderr)
                    return 3
                opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 0.1 * 10)
                opt.step()
                sched.step()
                state["batch"] += 1
                state["step"] += 1
                seen += len(idx)  # images per second over all ranks
                if state["step"] % args.log_every == 0:
                    rate = seen / max(1e-9, time.monotonic() - t_epoch)
                    say(f"{stage} epoch {state['epoch']} step {state['step']}/{total_steps} loss {loss.item():.3f} "
                          + " ".join(f"{k} {v:.3f}" for k, v in parts.items())
                          + f" lr {sched.get_last_lr()[0]:.2e} {rate:.0f} img/s, stage {eta.text(state['step'])}",
                          flush=True)
                if now - t_ckpt > args.checkpoint_every:
                    checkpoint()
                    t_ckpt = now
                if flags[1] > 0:
                    checkpoint()
                    say(f"stopped after {now - t_start:.0f} s; run the same command to resume", flush=True)
                    return 0
            if state["batch"] >= steps_per_epoch:
                if lead:
                    metrics = validate(model, vds, args.val_images, args.batch) if len(vds) else {}
                    rec = {"stage": stage, "epoch": state["epoch"], "step": state["step"],
                           "elapsed_s": elapsed0 + time.monotonic() - t_start, **metrics}
                    log.write(json.dumps(rec) + "\n")
                    log.flush()
                    print("validation " + json.dumps(rec), flush=True)
                state["epoch"] += 1
                state["batch"] = 0
                checkpoint()
                t_ckpt = time.monotonic()
        state["stage"] += 1
        state["epoch"] = 0
        state["batch"] = 0
        state["step"] = 0
        opt = sched = None
        checkpoint()
    state["elapsed"] = elapsed0 + time.monotonic() - t_start
    if lead:
        cpu_state = {k: v.cpu() for k, v in model.state_dict().items()}
        torch.save({"model": cpu_state, "config": model.config, "state": state}, args.out / "model.pt")
        print(f"done: {args.out / 'model.pt'} after {state['elapsed']:.0f} s of training", flush=True)
    print(f"rank {rank} of {world}: parameters sha256 {parameter_digest(model)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
