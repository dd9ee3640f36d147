"""ONNX export shared by the networks: trace with a batch of 2 and a dynamic
batch axis, then check a batch of 3 against PyTorch with onnxruntime."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import torch

# The largest |onnxruntime − PyTorch| an export may show.
TOLERANCE = 1e-4


def export(model: torch.nn.Module, example: torch.Tensor, out: Path, inputs: list[str], outputs: list[str]) -> None:
    """Traces `model` on `example` into `out` with a dynamic batch axis on every input and output."""
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        model, (example,), str(out), input_names=inputs, output_names=outputs,
        dynamic_axes={n: {0: "batch"} for n in inputs + outputs}, opset_version=17, dynamo=False,
    )


def max_diff(model: torch.nn.Module, out: Path, x: torch.Tensor, inputs: list[str], outputs: list[str]) -> float:
    """Largest |onnxruntime − PyTorch| over every output of `out` for input `x`."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model(x)
    ref = [ref] if isinstance(ref, torch.Tensor) else list(ref)
    got = sess.run(outputs, {inputs[0]: x.numpy()})
    return max(float(np.abs(a.numpy() - b).max()) for a, b in zip(ref, got))


def main(
    argv, doc: str, load_model: Callable[[Path], torch.nn.Module],
    example: Callable[[torch.nn.Module, int, int], torch.Tensor], inputs: list[str], outputs: list[str], train_cmd: str,
) -> int:
    """The `python -m <net>.export --checkpoint C --out O` command line; `example(model, batch, seed)` makes
    inputs for the loaded model (its input may depend on how it was built)."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not args.checkpoint.is_file():
        print(f"error: {args.checkpoint} not found (train first: {train_cmd})", file=sys.stderr)
        return 2
    model = load_model(args.checkpoint)
    export(model, example(model, 2, 0), args.out, inputs, outputs)
    err = max_diff(model, args.out, example(model, 3, 7), inputs, outputs)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB); onnxruntime vs PyTorch max |diff| {err:.2e}")
    if err > TOLERANCE:
        print(f"error: the exported graph disagrees with PyTorch by more than {TOLERANCE:g}", file=sys.stderr)
        return 1
    return 0
