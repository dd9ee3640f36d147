"""VMRD-layout data sets, as `duqim-sim dataset` writes them (and as VMRD ships).

Each image has a Pascal VOC annotation whose objects carry `index`, `father`
(indices of the objects it rests directly on) and `children`. The target
relation matrix is rel[i, j] = 1 iff annotated object i rests directly on j.
"""

from __future__ import annotations

import random
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from grasp.data import read_depth

from .model import INPUT_H, INPUT_W


@dataclass
class Sample:
    """One annotated image."""

    id: str
    image: Path
    boxes: np.ndarray  # [n, 4] x_min, y_min, x_max, y_max in pixels (exclusive max)
    labels: np.ndarray  # [n] class index
    rel: np.ndarray  # [n, n] rel[i, j] = 1 iff i rests on j
    width: int
    height: int
    family: str


def _nums(node) -> list[int]:
    if node is None:
        return []
    out = [int(n.text) for n in node.findall("num") if n.text and n.text.strip()]
    if not out and node.text and node.text.strip():
        out = [int(t) for t in node.text.split()]
    return out


def parse_annotation(path: Path, classes: list[str] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Boxes, labels and relations of one VOC/VMRD XML file.

    `classes=None` is binary detection (every object is class 0).
    """
    root = ET.parse(path).getroot()
    size = root.find("size")
    if size is None:
        raise ValueError(f"{path}: no <size> element")
    width = int(size.findtext("width"))
    height = int(size.findtext("height"))
    boxes, labels, index, fathers = [], [], [], []
    for obj in root.findall("object"):
        bb = obj.find("bndbox")
        if bb is None:
            raise ValueError(f"{path}: object without <bndbox>")
        # VOC boxes are 1-based inclusive; store 0-based with an exclusive max.
        x0 = float(bb.findtext("xmin")) - 1
        y0 = float(bb.findtext("ymin")) - 1
        x1 = float(bb.findtext("xmax"))
        y1 = float(bb.findtext("ymax"))
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"{path}: empty box {x0},{y0},{x1},{y1}")
        name = (obj.findtext("name") or "").strip()
        if classes is None:
            labels.append(0)
        else:
            if name not in classes:
                raise ValueError(f"{path}: class {name!r} not in the class list")
            labels.append(classes.index(name))
        boxes.append([x0, y0, x1, y1])
        index.append(int(obj.findtext("index", default=str(len(index)))))
        fathers.append(_nums(obj.find("father")))
    n = len(boxes)
    rel = np.zeros((n, n), dtype=np.float32)
    pos = {k: i for i, k in enumerate(index)}
    for i, fs in enumerate(fathers):
        for f in fs:
            if f in pos:
                rel[i, pos[f]] = 1.0
    return (
        np.asarray(boxes, dtype=np.float32).reshape(n, 4),
        np.asarray(labels, dtype=np.int64),
        rel,
        width,
        height,
    )


def load_split(root: Path, split: str, classes: list[str] | None = None) -> list[Sample]:
    """All samples of `ImageSets/Main/<split>.txt` under `root`."""
    listing = root / "ImageSets" / "Main" / f"{split}.txt"
    if not listing.is_file():
        raise FileNotFoundError(f"{listing} is missing: is {root} a VMRD-layout data set (duqim-sim dataset)?")
    out = []
    for line in listing.read_text().split():
        image = next((root / "JPEGImages" / f"{line}{ext}" for ext in (".png", ".jpg")
                      if (root / "JPEGImages" / f"{line}{ext}").is_file()), None)
        if image is None:
            raise FileNotFoundError(f"{root}/JPEGImages/{line}.png (or .jpg) is missing")
        boxes, labels, rel, w, h = parse_annotation(root / "Annotations" / f"{line}.xml", classes)
        family = line.split("_")[0]
        out.append(Sample(line, image, boxes, labels, rel, w, h, family))
    return out


def load_image(path: Path) -> np.ndarray:
    """RGB u8 [H, W, 3] at the model's input size (resized if needed)."""
    im = Image.open(path).convert("RGB")
    if im.size != (INPUT_W, INPUT_H):
        im = im.resize((INPUT_W, INPUT_H), Image.BILINEAR)
    return np.asarray(im, dtype=np.uint8)


def load_depth(image: Path) -> np.ndarray:
    """The depth [H, W] (m) beside a data set's RGB image (`JPEGImages/<id>.png` → `Depth/<id>.png`)."""
    path = image.parent.parent / "Depth" / f"{image.stem}.png"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: an RGB-D Adj-Net needs the data set's depth images "
                                f"(duqim-sim dataset writes them)")
    depth = read_depth(path)
    if depth.shape != (INPUT_H, INPUT_W):
        raise ValueError(f"{path}: depth must be {INPUT_W}×{INPUT_H}, got {depth.shape[1]}×{depth.shape[0]}")
    return depth


def to_tensor(rgb: np.ndarray, depth: np.ndarray | None = None) -> torch.Tensor:
    """[H, W, 3] u8 (and [H, W] depth in m) -> [3 or 4, H, W] float, RGB in 0..255 (the ONNX input contract)."""
    x = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float()
    if depth is None:
        return x
    return torch.cat([x, torch.from_numpy(np.ascontiguousarray(depth)).float()[None]], 0)


class VmrdDataset(torch.utils.data.Dataset):
    """Images with normalised cxcywh targets; optional light augmentation."""

    def __init__(self, samples: list[Sample], augment: bool, seed: int = 0, depth: bool = False):
        self.samples = samples
        self.augment = augment
        self.seed = seed
        self.depth = depth
        self.epoch = 0  # augmentation is a function of (seed, epoch, index): resumable
        self.cache: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, k: int):
        s = self.samples[k]
        if k not in self.cache:
            self.cache[k] = (load_image(s.image), load_depth(s.image) if self.depth else None)
        rgb, depth = self.cache[k]
        boxes = s.boxes.copy()
        boxes[:, [0, 2]] *= INPUT_W / s.width
        boxes[:, [1, 3]] *= INPUT_H / s.height
        if self.augment:
            rng = random.Random(hash((self.seed, self.epoch, k)))
            if rng.random() < 0.5:  # a mirror image keeps every relation
                rgb = rgb[:, ::-1]
                depth = depth[:, ::-1] if depth is not None else None
                boxes[:, [0, 2]] = INPUT_W - boxes[:, [2, 0]]
            gain = rng.uniform(0.8, 1.2)
            bias = rng.uniform(-15, 15)
            rgb = np.clip(rgb.astype(np.float32) * gain + bias, 0, 255).astype(np.uint8)
        cx = (boxes[:, 0] + boxes[:, 2]) / 2 / INPUT_W
        cy = (boxes[:, 1] + boxes[:, 3]) / 2 / INPUT_H
        w = (boxes[:, 2] - boxes[:, 0]) / INPUT_W
        h = (boxes[:, 3] - boxes[:, 1]) / INPUT_H
        target = {
            "boxes": torch.from_numpy(np.stack([cx, cy, w, h], 1).astype(np.float32)).reshape(-1, 4),
            "labels": torch.from_numpy(s.labels),
            "rel": torch.from_numpy(s.rel),
        }
        return to_tensor(rgb, depth), target


def collate(batch):
    images = torch.stack([b[0] for b in batch])
    return images, [b[1] for b in batch]
