"""Exports a trained Adj-Net to ONNX and checks it against PyTorch with onnxruntime.

    python -m adjnet.export --checkpoint runs/adjnet/model.pt --out models/adjnet.onnx

The graph is traced with a batch of 2 and a dynamic batch axis; see model.py
for the I/O contract.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from .model import INPUT_H, INPUT_W, AdjNet

INPUTS = ["image"]
OUTPUTS = ["class_logits", "boxes", "adjacency"]


def load_model(path: Path) -> AdjNet:
    ck = torch.load(path, weights_only=False, map_location="cpu")
    model = AdjNet(**ck["config"])
    model.load_state_dict(ck["model"])
    return model.eval()


def export(model: AdjNet, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    example = torch.rand(2, 3, INPUT_H, INPUT_W) * 255
    torch.onnx.export(
        model, (example,), str(out), input_names=INPUTS, output_names=OUTPUTS,
        dynamic_axes={"image": {0: "batch"}, **{o: {0: "batch"} for o in OUTPUTS}},
        opset_version=17, dynamo=False,
    )


def verify(model: AdjNet, out: Path, batch: int = 3) -> float:
    """Largest |onnxruntime − PyTorch| over every output for a batch that differs from the export's."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    x = torch.rand(batch, 3, INPUT_H, INPUT_W, generator=torch.Generator().manual_seed(7)) * 255
    with torch.no_grad():
        ref = [t.numpy() for t in model(x)]
    got = sess.run(OUTPUTS, {"image": x.numpy()})
    return max(float(np.abs(a - b).max()) for a, b in zip(ref, got))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not args.checkpoint.is_file():
        print(f"error: {args.checkpoint} not found (train first: python -m adjnet.train)", file=sys.stderr)
        return 2
    model = load_model(args.checkpoint)
    export(model, args.out)
    err = verify(model, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB); onnxruntime vs PyTorch max |diff| {err:.2e}")
    if err > 1e-4:
        print("error: the exported graph disagrees with PyTorch by more than 1e-4", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
