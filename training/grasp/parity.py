"""Writes PyTorch's grasp maps on data-set views for the Rust parity test.

    python -m grasp.parity --checkpoint M.pt --data DIR --views 2 --out DIR/grasp_reference

OUT/reference.json lists, per view, its id and data set, and two raw
little-endian f32 files: the network input (`rgbd`, [4, H, W]) and its
output (`maps`, [4, H, W]). Also writes OUT/other_io.onnx, a graph with a
different I/O contract, for the refusal test.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from .data import load_rgbd, load_split
from .export import load_model


class _OtherIo(torch.nn.Module):
    def forward(self, x):
        return x.mean(dim=(2, 3))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="trainval")
    p.add_argument("--views", type=int, default=2)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    model = load_model(args.checkpoint)
    views = load_split(args.data, args.split)[: args.views]
    if not views:
        print(f"error: no views in {args.data} ({args.split})", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(_OtherIo(), (torch.zeros(1, 4, 240, 320),), str(args.out / "other_io.onnx"),
                      input_names=["rgbd"], output_names=["features"], opset_version=17, dynamo=False)
    records = []
    with torch.no_grad():
        for v in views:
            x = load_rgbd(v)
            maps = model(torch.from_numpy(x)[None])[0].numpy()
            x.astype("<f4").tofile(args.out / f"{v.id}.rgbd.f32")
            maps.astype("<f4").tofile(args.out / f"{v.id}.maps.f32")
            records.append({"id": v.id, "data": str(v.root.resolve()), "rgbd": f"{v.id}.rgbd.f32",
                            "maps": f"{v.id}.maps.f32", "shape": list(maps.shape)})
    (args.out / "reference.json").write_text(json.dumps({"views": records}))
    print(f"wrote {args.out / 'reference.json'} ({len(records)} views)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
