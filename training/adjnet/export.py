"""Exports a trained Adj-Net to ONNX and checks it against PyTorch with onnxruntime.

    python -m adjnet.export --checkpoint runs/adjnet/model.pt --out models/adjnet.onnx

The graph is traced with a batch of 2 and a dynamic batch axis; see model.py
for the I/O contract.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

import onnx_export

from .model import INPUT_H, INPUT_W, AdjNet

INPUTS = ["image"]
OUTPUTS = ["class_logits", "boxes", "adjacency"]


def load_model(path: Path) -> AdjNet:
    ck = torch.load(path, weights_only=False, map_location="cpu")
    model = AdjNet(**ck["config"])
    model.load_state_dict(ck["model"])
    return model.eval()


def example(model: AdjNet, batch: int, seed: int) -> torch.Tensor:
    """Random RGB images (0–255); for an RGB-D model, depth 0.5–1.0 m with a band of missing readings."""
    g = torch.Generator().manual_seed(seed)
    rgb = torch.rand(batch, 3, INPUT_H, INPUT_W, generator=g) * 255
    if model.in_channels == 3:
        return rgb
    depth = 0.5 + 0.5 * torch.rand(batch, 1, INPUT_H, INPUT_W, generator=g)
    depth[:, :, :10] = 0.0
    return torch.cat([rgb, depth], 1)


def main(argv=None) -> int:
    return onnx_export.main(argv, __doc__, load_model, example, INPUTS, OUTPUTS, "python -m adjnet.train")


if __name__ == "__main__":
    sys.exit(main())
