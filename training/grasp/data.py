"""Grasp data sets: `duqim-sim dataset` views with their grasp labels.

Per view: JPEGImages/<id>.png (RGB), Depth/<id>.png (16-bit mm) and
Grasp/<id>.png, one 16-bit grey image of four stacked planes (quality,
(cos 2θ + 1)/2, (sin 2θ + 1)/2 scaled by 65535, and the opening in 10 µm).
The sidecar lists ground-truth grasp rectangles for the rectangle metric.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from .model import INPUT_H, INPUT_W, WIDTH_SCALE

SELF_RANGE = 0.2  # m; duqim_perception::frame::SELF_RANGE


# Label folders by scope (duqim-sim's LabelScope): what the hand meets in the
# cell, or each object's own geometry over the floor (Cornell/Jacquard-like).
LABEL_DIRS = {"scene": "Grasp", "object": "GraspObject"}


@dataclass
class View:
    id: str
    root: Path
    labels: str = "scene"


def load_split(root: Path, split: str, labels: str = "scene") -> list[View]:
    if labels not in LABEL_DIRS:
        raise ValueError(f"labels {labels!r}: expected one of {', '.join(LABEL_DIRS)}")
    listing = root / "ImageSets" / "Main" / f"{split}.txt"
    if not listing.is_file():
        raise FileNotFoundError(f"{listing} is missing: is {root} a data set written by `duqim-sim dataset`?")
    views = [View(line, root, labels) for line in listing.read_text().split()]
    d = LABEL_DIRS[labels]
    for v in views[:1]:
        if not (root / d / f"{v.id}.png").is_file():
            raise FileNotFoundError(f"{root}/{d}/{v.id}.png is missing: regenerate {root} with this duqim-sim")
    return views


def _u16(path: Path) -> np.ndarray:
    a = np.asarray(Image.open(path))
    if a.dtype != np.uint16 and a.dtype != np.int32:
        raise ValueError(f"{path}: expected a 16-bit grey PNG, got {a.dtype}")
    return a.astype(np.float32)


def read_depth(path: Path) -> np.ndarray:
    """A data set's 16-bit depth PNG (mm) → metres, 0 where there is no reading or, as in duqim-perception,
    where the reading is nearer than the robot's own fingers (frame::SELF_RANGE)."""
    depth = _u16(path) / 1000.0
    depth[depth < SELF_RANGE] = 0.0
    return depth


def load_rgbd(v: View) -> np.ndarray:
    """[4, H, W] float32: RGB 0–255, depth in metres (the ONNX input contract)."""
    rgb = np.asarray(Image.open(v.root / "JPEGImages" / f"{v.id}.png").convert("RGB"), dtype=np.float32)
    depth = read_depth(v.root / "Depth" / f"{v.id}.png")
    if rgb.shape[:2] != (INPUT_H, INPUT_W) or depth.shape != (INPUT_H, INPUT_W):
        raise ValueError(f"{v.id}: views must be {INPUT_W}×{INPUT_H}, got {rgb.shape[1]}×{rgb.shape[0]}")
    return np.concatenate([rgb.transpose(2, 0, 1), depth[None]], 0)


def load_labels(v: View) -> np.ndarray:
    """[4, H, W] float32 targets: quality, cos 2θ, sin 2θ, opening / WIDTH_SCALE."""
    g = _u16(v.root / LABEL_DIRS[v.labels] / f"{v.id}.png")
    h = g.shape[0] // 4
    if g.shape != (4 * INPUT_H, INPUT_W) or h != INPUT_H:
        raise ValueError(f"{v.id}: grasp labels must be {INPUT_W}×{4 * INPUT_H}, got {g.shape[1]}×{g.shape[0]}")
    q = g[:h] / 65535.0
    cos2 = g[h:2 * h] / 65535.0 * 2.0 - 1.0
    sin2 = g[2 * h:3 * h] / 65535.0 * 2.0 - 1.0
    width = g[3 * h:] * 1e-5 / WIDTH_SCALE
    return np.stack([q, cos2, sin2, width]).astype(np.float32)


def mirror(rgbd: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left–right mirror: image angle θ becomes −θ, so sin 2θ changes sign."""
    rgbd = rgbd[:, :, ::-1].copy()
    labels = labels[:, :, ::-1].copy()
    labels[2] = -labels[2]
    return rgbd, labels


class GraspDataset(torch.utils.data.Dataset):
    def __init__(self, views: list[View], augment: bool, seed: int = 0, cache: bool = True):
        self.views = views
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self.cache: dict[int, tuple[np.ndarray, np.ndarray]] | None = {} if cache else None

    def __len__(self) -> int:
        return len(self.views)

    def __getitem__(self, k: int):
        if self.cache is not None and k in self.cache:
            x, y = self.cache[k]
        else:
            x, y = load_rgbd(self.views[k]), load_labels(self.views[k])
            if self.cache is not None:
                self.cache[k] = (x.astype(np.float16), y.astype(np.float16))
        x, y = x.astype(np.float32), y.astype(np.float32)
        if self.augment:
            rng = random.Random(hash((self.seed, self.epoch, k)))
            if rng.random() < 0.5:
                x, y = mirror(x, y)
            gain, bias = rng.uniform(0.8, 1.2), rng.uniform(-15, 15)
            x[:3] = np.clip(x[:3] * gain + bias, 0, 255)
        return torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(np.ascontiguousarray(y))


def loss(pred: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """GR-ConvNet's smooth-L1 on every map; angle and opening only where a grasp is labelled."""
    q, tq = pred[:, 0], target[:, 0]
    pos = (tq > 0).float()
    n = pos.sum().clamp(min=1.0)
    lq = torch.nn.functional.smooth_l1_loss(q, tq)
    # Positives are a few per cent of the pixels: weight them up so the peak is learned.
    lq_pos = (torch.nn.functional.smooth_l1_loss(q, tq, reduction="none") * pos).sum() / n
    la = sum(
        (torch.nn.functional.smooth_l1_loss(pred[:, c], target[:, c], reduction="none") * pos).sum() / n
        for c in (1, 2)
    )
    lw = (torch.nn.functional.smooth_l1_loss(pred[:, 3], target[:, 3], reduction="none") * pos).sum() / n
    total = lq + lq_pos + la + lw
    return total, {"q": float(lq), "q_pos": float(lq_pos), "angle": float(la), "width": float(lw)}
