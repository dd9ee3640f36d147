"""Recovers a trainable Adj-Net from an exported `adjnet.onnx`, so a new run can start from a committed model.

    python -m adjnet.warm_start --onnx ../models/adjnet.onnx --data ../data/train-orderly --out ../runs/x/init.pt
    python -m adjnet.train ... --init ../runs/x/init.pt

Only the ONNX file is committed; the PyTorch checkpoint that made it lives on the machine that trained it.
The export keeps most parameters by name; the rest are anonymous (`onnx::MatMul_…`) because the exporter
transposed them, split the attention projections into q, k and v, or folded batch norm into the convolutions.
Those are taken in the order the traced graph uses them, which follows `AdjNet.forward`, and the result is
accepted only if it reproduces the ONNX graph's outputs on the given images: max |diff| ≤ 1e-4 for each output,
relative to the output's own scale where that exceeds 1 (a confident model's class logits reach 6–10, and
float32 rounding alone differs by 1.5e-4 there; a wrong weight order differs by 0.5 and more).

Folded batch norm: the ONNX convolution computes y = W'x + b' with W' = W·γ/σ. In training mode batch norm
normalises y by the batch's own statistics, so a plain copy would lose the scale. The running mean m and
standard deviation s of y are measured on the data (eval mode, layer by layer), and the layer is set to
γ = s, β = m + b', running statistics (m, s²): eval mode then gives y + b' exactly, and training mode about the
same on batches like the measured ones.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
import torch

from .data import VmrdDataset, load_split
from .model import AdjNet

TOLERANCE = 1e-4


def _anonymous_targets(model: AdjNet) -> list[tuple[str, str]]:
    """(parameter, how) for every anonymous initializer, in the order of the traced graph.

    how: "conv" (fused conv weight), "convbias" (fused bias, goes to the batch norm), "T" (transposed
    Linear weight), "q/k/v-b" and "q/k/v-W" (a third of an attention projection), "expand" (query_pos)."""
    out: list[tuple[str, str]] = []
    for k in range(len(model.backbone.body)):
        out += [(f"backbone.body.{k}.0.weight", "conv"), (f"backbone.body.{k}.1.bias", "convbias")]

    def attn(prefix: str):
        return [(f"{prefix}.in_proj_bias", f"{p}-b") for p in "qkv"] + [
            (f"{prefix}.in_proj_weight", f"{p}-W") for p in "qkv"]

    def ff(prefix: str):
        return [(f"{prefix}.ff.0.weight", "T"), (f"{prefix}.ff.3.weight", "T")]

    for k in range(len(model.encoder)):
        out += attn(f"encoder.{k}.attn") + ff(f"encoder.{k}")
    out += [("query_pos.weight", "expand"), ("reference.weight", "T")]
    for k in range(len(model.decoder)):
        out += attn(f"decoder.{k}.self_attn") + attn(f"decoder.{k}.cross") + ff(f"decoder.{k}")
    out += [(f"box_head.{k}.weight", "T") for k in (0, 2, 4)]
    out += [(f"class_head.{k}.weight", "T") for k in (0, 2)]
    out += [(f"g.{k}.weight", "T") for k in (0, 2)]
    out += [("f1.0.weight", "T"), ("f1.2.weight", "T"), ("f2.0.weight", "T"), ("f2.2.weight", "T")]
    return out


def load_onnx_weights(model: AdjNet, path: Path, order: list[tuple[str, str]] | None = None) -> None:
    """Copies the ONNX file's initializers into `model` (batch norm left as identity + fused bias)."""
    import onnx
    from onnx import numpy_helper

    graph = onnx.load(str(path)).graph
    state = model.state_dict()
    anonymous = []
    for init in graph.initializer:
        value = torch.from_numpy(numpy_helper.to_array(init).copy())
        if init.name in state:
            if state[init.name].shape != value.shape:
                raise ValueError(f"{path}: {init.name} has shape {list(value.shape)}, the model "
                                 f"{list(state[init.name].shape)}; build the model with the exported configuration")
            state[init.name] = value
        else:
            anonymous.append(value)
    targets = order if order is not None else _anonymous_targets(model)
    if len(anonymous) != len(targets):
        raise ValueError(f"{path} holds {len(anonymous)} unnamed initializers, this Adj-Net expects "
                         f"{len(targets)}: it was exported from another architecture")
    h = model.hidden
    for value, (name, how) in zip(anonymous, targets):
        if how == "conv":
            state[name] = value
        elif how == "convbias":
            bn = name[: -len(".bias")]
            state[name] = value
            state[f"{bn}.weight"] = torch.ones_like(value)
            state[f"{bn}.running_mean"] = torch.zeros_like(value)
            # running_var + eps = 1, so eval-mode batch norm is the identity plus the fused bias.
            state[f"{bn}.running_var"] = torch.full_like(value, 1.0 - 1e-5)
        elif how == "T":
            state[name] = value.t().contiguous()
        elif how == "expand":
            state[name] = value.reshape(state[name].shape)
        else:
            part, kind = how.split("-")
            k = "qkv".index(part)
            block = state[name].clone()
            if kind == "b":
                block[k * h:(k + 1) * h] = value
            else:
                block[k * h:(k + 1) * h] = value.t()
            state[name] = block
        if state[name].shape != model.state_dict()[name].shape:
            raise ValueError(f"{path}: {name} came out {list(state[name].shape)}")
    model.load_state_dict(state)


def input_channels(path: Path) -> int:
    """The channel count of the ONNX model's `image` input: 3 (RGB) or 4 (RGB-D)."""
    import onnx

    inputs = {i.name: i for i in onnx.load(str(path)).graph.input}
    if "image" not in inputs:
        raise ValueError(f"{path} has no input named 'image': it is not an Adj-Net export")
    dims = inputs["image"].type.tensor_type.shape.dim
    c = dims[1].dim_value if len(dims) == 4 else 0
    if c not in (3, 4):
        raise ValueError(f"{path}: input 'image' has {c or 'no fixed'} channels, expected 3 (RGB) or 4 (RGB-D)")
    return c


def onnx_diff(model: AdjNet, path: Path, images: torch.Tensor) -> float:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model.eval()(images)
    got = sess.run(["class_logits", "boxes", "adjacency"], {"image": images.numpy()})
    # Relative to the output's scale above 1: float32 rounding grows with the logits' size.
    return max(float(np.abs(a.numpy() - b).max()) / max(1.0, float(np.abs(b).max())) for a, b in zip(ref, got))


def calibrate_batch_norm(model: AdjNet, images: torch.Tensor) -> None:
    """Sets each folded batch norm to the statistics of its convolution's output on `images` (see above)."""
    model.eval()
    x = model.normalise(images)
    with torch.no_grad():
        for block in model.backbone.body:
            conv, bn = block[0], block[1]
            y = conv(x)
            m = y.mean(dim=(0, 2, 3))
            s = y.var(dim=(0, 2, 3), unbiased=False).add(bn.eps).sqrt()
            fused_bias = bn.bias.clone()
            bn.running_mean.copy_(m)
            bn.running_var.copy_(s * s - bn.eps)
            bn.weight.copy_(s)
            bn.bias.copy_(m + fused_bias)
            x = block(x)


def recover(path: Path, images: torch.Tensor, config: dict | None = None) -> tuple[AdjNet, float]:
    """The trainable model behind the ONNX file at `path` (built with `AdjNet(**config)`), and its max
    |diff| from onnxruntime on `images` (relative to each output's scale above 1, `onnx_diff`)."""
    model = AdjNet(**(config or {}))
    base = _anonymous_targets(model)
    # f1 and f2 have equal shapes, so their order in the graph is told apart by the outputs.
    tail = base[-4:]
    best = None
    for perm in itertools.permutations(tail):
        load_onnx_weights(model, path, base[:-4] + list(perm))
        err = onnx_diff(model, path, images[:4])
        if best is None or err < best[0]:
            best = (err, list(perm))
        if err <= TOLERANCE:
            break
    err, perm = best
    load_onnx_weights(model, path, base[:-4] + perm)
    if err > TOLERANCE:
        raise ValueError(f"the model recovered from {path} differs from it by {err:.2e} (> {TOLERANCE:g}); "
                         f"it was not exported by this version of adjnet.export")
    calibrate_batch_norm(model, images)
    err = onnx_diff(model, path, images)
    if err > TOLERANCE:
        raise ValueError(f"after calibrating batch norm the model recovered from {path} differs by {err:.2e}")
    return model, err


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--onnx", type=Path, required=True)
    p.add_argument("--data", type=Path, action="append", required=True, help="images for checking and batch norm")
    p.add_argument("--images", type=int, default=64)
    p.add_argument("--paper-head", action="store_true")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not args.onnx.is_file():
        print(f"error: {args.onnx} not found", file=sys.stderr)
        return 2
    samples = [s for d in args.data for s in load_split(d, "trainval")]
    if not samples:
        print(f"error: no images in {args.data}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    pick = rng.choice(len(samples), size=min(args.images, len(samples)), replace=False)
    try:
        channels = input_channels(args.onnx)
        ds = VmrdDataset([samples[int(k)] for k in pick], augment=False, depth=channels == 4)
        images = torch.stack([ds[k][0] for k in range(len(ds))])
        model, err = recover(args.onnx, images, {"adj_decoder_features": not args.paper_head,
                                                 "in_channels": channels})
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"model": model.state_dict(), "config": model.config, "source": str(args.onnx)}, args.out)
    print(f"wrote {args.out} from {args.onnx}; max |diff| against onnxruntime {err:.2e} (relative to scales "
          f"above 1) on {len(images)} images")
    return 0


if __name__ == "__main__":
    sys.exit(main())
