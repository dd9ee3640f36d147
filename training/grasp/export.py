"""Exports a trained grasp network to ONNX and checks it against PyTorch with onnxruntime.

    python -m grasp.export --checkpoint runs/grasp/model.pt --out models/grasp.onnx
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from .model import INPUT_H, INPUT_W, GraspNet

INPUTS = ["rgbd"]
OUTPUTS = ["maps"]


def load_model(path: Path) -> GraspNet:
    ck = torch.load(path, weights_only=False, map_location="cpu")
    cfg = ck["config"]
    model = GraspNet(tuple(cfg["channels"]), cfg["blocks"])
    model.load_state_dict(ck["model"])
    return model.eval()


def example(batch: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    rgb = torch.rand(batch, 3, INPUT_H, INPUT_W, generator=g) * 255
    depth = 0.3 + 0.3 * torch.rand(batch, 1, INPUT_H, INPUT_W, generator=g)
    depth[:, :, :10] = 0.0  # some pixels without a reading
    return torch.cat([rgb, depth], 1)


def export(model: GraspNet, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        model, (example(2, 0),), str(out), input_names=INPUTS, output_names=OUTPUTS,
        dynamic_axes={"rgbd": {0: "batch"}, "maps": {0: "batch"}}, opset_version=17, dynamo=False,
    )


def verify(model: GraspNet, out: Path) -> float:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    x = example(3, 7)
    with torch.no_grad():
        ref = model(x).numpy()
    got = sess.run(OUTPUTS, {"rgbd": x.numpy()})[0]
    return float(np.abs(ref - got).max())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not args.checkpoint.is_file():
        print(f"error: {args.checkpoint} not found (train first: python -m grasp.train)", file=sys.stderr)
        return 2
    model = load_model(args.checkpoint)
    export(model, args.out)
    err = verify(model, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB); onnxruntime vs PyTorch max |diff| {err:.2e}")
    if err > 1e-4:
        print("error: the exported graph disagrees with PyTorch by more than 1e-4", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
