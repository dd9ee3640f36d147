"""Writes PyTorch's outputs on data-set images for the Rust parity test.

    python -m adjnet.parity --checkpoint M.pt --data DIR --images 4 --out ref.json

The JSON holds, per image, its path (and its data set folder and id, from which
an RGB-D model's depth is read) and the three outputs flattened (row-major), so
`duqim-perception` can compare ort's results on the same PNGs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from .data import load_depth, load_image, load_split, to_tensor
from .export import load_model


class _OtherIo(torch.nn.Module):
    """A graph that is not Adj-Net: one output, named differently."""

    def forward(self, x):
        return x.mean(dim=(2, 3))


def write_other_io(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(_OtherIo(), (torch.zeros(1, 3, 240, 320),), str(path), input_names=["image"],
                      output_names=["features"], opset_version=17, dynamo=False)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="trainval")
    p.add_argument("--images", type=int, default=4)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--other-io", type=Path, help="also write a model with another I/O contract here (tests)")
    args = p.parse_args(argv)
    if args.other_io:
        write_other_io(args.other_io)
    model = load_model(args.checkpoint)
    samples = load_split(args.data, args.split)[: args.images]
    if not samples:
        print(f"error: no images in {args.data} ({args.split})", file=sys.stderr)
        return 2
    records = []
    with torch.no_grad():
        for s in samples:
            depth = load_depth(s.image) if model.in_channels == 4 else None
            x = to_tensor(load_image(s.image), depth)[None]
            logits, boxes, adj = model(x)
            records.append({
                "image": str(s.image.resolve()),
                "root": str(args.data.resolve()),
                "id": s.id,
                "channels": model.in_channels,
                "class_logits": logits[0].flatten().tolist(),
                "boxes": boxes[0].flatten().tolist(),
                "adjacency": adj[0].flatten().tolist(),
                "queries": int(logits.shape[1]),
                "classes": int(logits.shape[2]),
            })
    args.out.write_text(json.dumps({"images": records}))
    print(f"wrote {args.out} ({len(records)} images)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
