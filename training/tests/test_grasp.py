"""Unit tests of the grasp network's training code: label decoding, mirroring, loss, shapes, export."""

import tempfile
import unittest
from pathlib import Path

import numpy as np
import torch
from PIL import Image

import json

from grasp.data import View, load_labels, load_split, loss, mirror
from grasp.label_stats import stats
from grasp.model import INPUT_H, INPUT_W, GraspNet, count_parameters


def write_labels(root: Path, vid: str, q, angle, width_m, folder: str = "Grasp"):
    (root / folder).mkdir(parents=True, exist_ok=True)
    planes = [q * 65535, (np.cos(2 * angle) + 1) / 2 * 65535, (np.sin(2 * angle) + 1) / 2 * 65535, width_m * 1e5]
    img = np.concatenate([np.round(p).astype(np.uint16) for p in planes], 0)
    Image.fromarray(img).save(root / folder / f"{vid}.png")


class LabelTest(unittest.TestCase):
    def test_planes_decode_to_quality_angle_and_width(self):
        q = np.zeros((INPUT_H, INPUT_W))
        q[100, 50] = 0.75
        angle = np.full((INPUT_H, INPUT_W), 0.4)
        width = np.full((INPUT_H, INPUT_W), 0.052)
        with tempfile.TemporaryDirectory() as d:
            write_labels(Path(d), "v", q, angle, width)
            y = load_labels(View("v", Path(d)))
        self.assertEqual(y.shape, (4, INPUT_H, INPUT_W))
        self.assertAlmostEqual(float(y[0, 100, 50]), 0.75, places=4)
        self.assertAlmostEqual(float(y[1, 0, 0]), np.cos(0.8), places=4)
        self.assertAlmostEqual(float(y[2, 0, 0]), np.sin(0.8), places=4)
        self.assertAlmostEqual(float(y[3, 0, 0]), 0.52, places=4)

    def test_object_scope_labels_are_read_from_their_own_folder(self):
        q = np.zeros((INPUT_H, INPUT_W))
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            (root / "ImageSets" / "Main").mkdir(parents=True)
            (root / "ImageSets" / "Main" / "trainval.txt").write_text("v\n")
            write_labels(root, "v", q, q, q, "Grasp")
            q2 = q.copy()
            q2[5, 5] = 0.5
            write_labels(root, "v", q2, q, q, "GraspObject")
            scene = load_labels(load_split(root, "trainval")[0])
            own = load_labels(load_split(root, "trainval", "object")[0])
            self.assertEqual(float(scene[0, 5, 5]), 0.0)
            self.assertAlmostEqual(float(own[0, 5, 5]), 0.5, places=4)
            with self.assertRaises(ValueError):
                load_split(root, "trainval", "jacquard")
            (root / "GraspObject" / "v.png").unlink()
            with self.assertRaises(FileNotFoundError):
                load_split(root, "trainval", "object")

    def test_label_stats_count_supports_and_free_objects_per_scope(self):
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            (root / "Sidecar").mkdir()
            # Object 1 rests on object 0; only the object scope labels 0.
            meta = {"id": "v", "annotated": [0, 1], "adjacency": [[0, 0], [1, 0]],
                    "grasp_map": "Grasp/v.png", "grasp_map_object": "GraspObject/v.png",
                    "grasps": [[0, 0, 0, 1, 1, 0.05, 1]], "grasps_object": [[0, 0, 0, 1, 1, 0.05, 0], [0, 0, 0, 1, 1, 0.05, 1]]}
            (root / "Sidecar" / "v.json").write_text(json.dumps(meta))
            s = stats([root])
        self.assertEqual(s["views"], 1)
        self.assertEqual((s["scene_supporting_pct"], s["object_supporting_pct"]), (0.0, 100.0))
        self.assertEqual((s["scene_free_pct"], s["object_free_pct"]), (100.0, 100.0))

    def test_a_mirror_negates_the_angle(self):
        x = np.random.rand(4, INPUT_H, INPUT_W).astype(np.float32)
        y = np.zeros((4, INPUT_H, INPUT_W), np.float32)
        y[:, 10, 20] = [1.0, np.cos(0.6), np.sin(0.6), 0.5]
        mx, my = mirror(x, y)
        self.assertTrue(np.array_equal(mx[:, :, 0], x[:, :, -1]))
        self.assertAlmostEqual(float(my[2, 10, INPUT_W - 1 - 20]), -np.sin(0.6), places=6)
        self.assertAlmostEqual(float(my[1, 10, INPUT_W - 1 - 20]), np.cos(0.6), places=6)


class ModelTest(unittest.TestCase):
    def test_maps_have_the_input_size_and_their_ranges(self):
        torch.manual_seed(0)
        net = GraspNet().eval()
        x = torch.cat([torch.rand(2, 3, INPUT_H, INPUT_W) * 255, 0.4 + 0.1 * torch.rand(2, 1, INPUT_H, INPUT_W)], 1)
        with torch.no_grad():
            m = net(x)
        self.assertEqual(tuple(m.shape), (2, 4, INPUT_H, INPUT_W))
        self.assertTrue(bool((m[:, 0] >= 0).all() and (m[:, 0] <= 1).all()))
        self.assertTrue(bool((m[:, 1:3].abs() <= 1).all()))
        self.assertLess(count_parameters(net), 400_000)

    def test_the_loss_falls_when_fitting_one_view(self):
        torch.manual_seed(0)
        net = GraspNet()
        x = torch.cat([torch.rand(1, 3, INPUT_H, INPUT_W) * 255, 0.4 + 0.1 * torch.rand(1, 1, INPUT_H, INPUT_W)], 1)
        y = torch.zeros(1, 4, INPUT_H, INPUT_W)
        y[0, :, 100:120, 140:160] = torch.tensor([1.0, 0.0, 1.0, 0.5])[:, None, None]
        opt = torch.optim.Adam(net.parameters(), lr=3e-3)
        first = None
        for _ in range(15):
            total, _ = loss(net(x), y)
            first = first if first is not None else float(total.detach())
            opt.zero_grad()
            total.backward()
            opt.step()
        self.assertLess(float(total.detach()), 0.7 * first)


if __name__ == "__main__":
    unittest.main()
