"""Unit tests of the shared ONNX export: round trip, a wrong graph is caught, a missing checkpoint is refused."""

import tempfile
import unittest
from pathlib import Path

import torch

import onnx_export


class _TwoHeads(torch.nn.Module):
    def __init__(self, seed: int):
        super().__init__()
        torch.manual_seed(seed)
        self.conv = torch.nn.Conv2d(2, 3, 3, padding=1)

    def forward(self, x):
        y = self.conv(x)
        return y, y.mean(dim=(2, 3))


def _example(batch: int, seed: int) -> torch.Tensor:
    return torch.rand(batch, 2, 8, 8, generator=torch.Generator().manual_seed(seed))


class OnnxExportTest(unittest.TestCase):
    def test_export_agrees_with_pytorch_on_another_batch_size(self):
        model = _TwoHeads(0).eval()
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "m.onnx"
            onnx_export.export(model, _example(2, 0), out, ["x"], ["y", "m"])
            self.assertLess(onnx_export.max_diff(model, out, _example(3, 7), ["x"], ["y", "m"]), 1e-5)

    def test_a_graph_of_other_weights_is_caught(self):
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "m.onnx"
            onnx_export.export(_TwoHeads(0).eval(), _example(2, 0), out, ["x"], ["y", "m"])
            diff = onnx_export.max_diff(_TwoHeads(1).eval(), out, _example(3, 7), ["x"], ["y", "m"])
            self.assertGreater(diff, onnx_export.TOLERANCE)

    def test_a_missing_checkpoint_is_refused_with_exit_2(self):
        with tempfile.TemporaryDirectory() as d:
            rc = onnx_export.main(
                ["--checkpoint", str(Path(d) / "none.pt"), "--out", str(Path(d) / "m.onnx")],
                "doc", lambda p: _TwoHeads(0), lambda m, b, s: _example(b, s), ["x"], ["y", "m"], "train it",
            )
            self.assertEqual(rc, 2)
            self.assertFalse((Path(d) / "m.onnx").exists())


if __name__ == "__main__":
    unittest.main()
