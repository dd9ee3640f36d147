"""Exports a trained grasp network to ONNX and checks it against PyTorch with onnxruntime.

    python -m grasp.export --checkpoint runs/grasp/model.pt --out models/grasp.onnx
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

import onnx_export

from .model import INPUT_H, INPUT_W, GraspNet

INPUTS = ["rgbd"]
OUTPUTS = ["maps"]


def load_model(path: Path) -> GraspNet:
    ck = torch.load(path, weights_only=False, map_location="cpu")
    cfg = ck["config"]
    model = GraspNet(tuple(cfg["channels"]), cfg["blocks"])
    model.load_state_dict(ck["model"])
    return model.eval()


def example(model: GraspNet, batch: int, seed: int) -> torch.Tensor:
    """Random RGB (0–255) and depth (0.3–0.6 m), with a band of missing depth."""
    g = torch.Generator().manual_seed(seed)
    rgb = torch.rand(batch, 3, INPUT_H, INPUT_W, generator=g) * 255
    depth = 0.3 + 0.3 * torch.rand(batch, 1, INPUT_H, INPUT_W, generator=g)
    depth[:, :, :10] = 0.0  # some pixels without a reading
    return torch.cat([rgb, depth], 1)


def main(argv=None) -> int:
    return onnx_export.main(argv, __doc__, load_model, example, INPUTS, OUTPUTS, "python -m grasp.train")


if __name__ == "__main__":
    sys.exit(main())
