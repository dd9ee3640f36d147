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


def example(batch: int, seed: int) -> torch.Tensor:
    """Random RGB images (0–255)."""
    return torch.rand(batch, 3, INPUT_H, INPUT_W, generator=torch.Generator().manual_seed(seed)) * 255


def main(argv=None) -> int:
    return onnx_export.main(argv, __doc__, load_model, example, INPUTS, OUTPUTS, "python -m adjnet.train")


if __name__ == "__main__":
    sys.exit(main())
