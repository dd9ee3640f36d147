"""Unit tests of the training code: annotations, matching, losses, model shapes."""

import tempfile
import unittest
from pathlib import Path

import torch

from adjnet.data import parse_annotation
from adjnet.loss import Weights, adjacency_loss, cxcywh_to_xyxy, generalized_iou, hungarian, total_loss
from adjnet.model import INPUT_H, INPUT_W, AdjNet

XML = """<annotation><size><width>320</width><height>240</height><depth>3</depth></size>
<object><name>box</name><index>4</index><bndbox><xmin>11</xmin><ymin>21</ymin><xmax>50</xmax><ymax>60</ymax></bndbox>
<father><num>7</num></father><children></children></object>
<object><name>board</name><index>7</index><bndbox><xmin>1</xmin><ymin>1</ymin><xmax>100</xmax><ymax>90</ymax></bndbox>
<father></father><children><num>4</num></children></object>
</annotation>"""


class AnnotationTest(unittest.TestCase):
    def test_boxes_are_zero_based_and_father_means_rests_on(self):
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "a.xml"
            p.write_text(XML)
            boxes, labels, rel, w, h = parse_annotation(p, None)
        self.assertEqual((w, h), (320, 240))
        self.assertEqual(boxes[0].tolist(), [10.0, 20.0, 50.0, 60.0])
        self.assertEqual(labels.tolist(), [0, 0])
        self.assertEqual(rel.tolist(), [[0.0, 1.0], [0.0, 0.0]])

    def test_an_empty_box_is_an_error(self):
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "a.xml"
            p.write_text(XML.replace("<xmax>50</xmax>", "<xmax>5</xmax>"))
            with self.assertRaises(ValueError):
                parse_annotation(p, None)


class LossTest(unittest.TestCase):
    def test_giou_of_identical_and_disjoint_boxes(self):
        a = torch.tensor([[0.0, 0.0, 1.0, 1.0]])
        b = torch.tensor([[2.0, 0.0, 3.0, 1.0]])
        self.assertAlmostEqual(float(generalized_iou(a, a)), 1.0, places=6)
        self.assertAlmostEqual(float(generalized_iou(a, b)), -1.0 / 3.0, places=6)

    def test_hungarian_recovers_a_permutation(self):
        boxes = torch.tensor([[0.2, 0.2, 0.1, 0.1], [0.7, 0.6, 0.2, 0.3], [0.5, 0.5, 0.1, 0.2]])
        logits = torch.tensor([[[5.0, -5.0], [5.0, -5.0], [5.0, -5.0], [-5.0, 5.0]]])
        pred = torch.cat([boxes[[2, 0, 1]], torch.tensor([[0.9, 0.9, 0.05, 0.05]])])[None]
        targets = [{"boxes": boxes, "labels": torch.zeros(3, dtype=torch.long), "rel": torch.zeros(3, 3)}]
        (qi, ti), = hungarian(logits, pred, targets, Weights())
        self.assertEqual(dict(zip(qi.tolist(), ti.tolist())), {0: 2, 1: 0, 2: 1})

    def test_adjacency_loss_sees_only_the_matched_submatrix(self):
        adj = torch.zeros(1, 4, 4)
        rel = torch.tensor([[0.0, 1.0], [0.0, 0.0]])
        match = [(torch.tensor([3, 1]), torch.tensor([0, 1]))]
        targets = [{"rel": rel}]
        base = float(adjacency_loss(adj, targets, match))
        self.assertAlmostEqual(base, float(torch.log(torch.tensor(2.0))), places=6)
        other = adj.clone()
        other[0, 0, 2] = 9.0  # queries 0 and 2 are unmatched: no effect
        self.assertAlmostEqual(float(adjacency_loss(other, targets, match)), base, places=6)
        right = adj.clone()
        right[0, 3, 1] = 9.0  # the true relation (query 3 rests on query 1) gets more likely
        self.assertLess(float(adjacency_loss(right, targets, match)), base)

    def test_box_conversion(self):
        b = cxcywh_to_xyxy(torch.tensor([[0.5, 0.5, 0.2, 0.4]]))
        self.assertTrue(torch.allclose(b, torch.tensor([[0.4, 0.3, 0.6, 0.7]])))


class ModelTest(unittest.TestCase):
    def test_shapes_and_probabilities(self):
        torch.manual_seed(0)
        m = AdjNet(queries=8, hidden=32, enc_layers=1, dec_layers=2).eval()
        x = torch.rand(2, 3, INPUT_H, INPUT_W) * 255
        logits, boxes, adj = m(x)
        self.assertEqual(tuple(logits.shape), (2, 8, 2))
        self.assertEqual(tuple(boxes.shape), (2, 8, 4))
        self.assertEqual(tuple(adj.shape), (2, 8, 8))
        self.assertTrue(bool(((adj >= 0) & (adj <= 1)).all()))
        self.assertTrue(bool(((boxes >= 0) & (boxes <= 1)).all()))

    def test_one_training_step_lowers_the_loss_on_its_batch(self):
        torch.manual_seed(0)
        m = AdjNet(queries=8, hidden=32, enc_layers=1, dec_layers=2)
        x = torch.rand(2, 3, INPUT_H, INPUT_W) * 255
        targets = [
            {"boxes": torch.tensor([[0.3, 0.3, 0.2, 0.2], [0.6, 0.6, 0.3, 0.3]]),
             "labels": torch.zeros(2, dtype=torch.long), "rel": torch.tensor([[0.0, 1.0], [0.0, 0.0]])},
            {"boxes": torch.tensor([[0.5, 0.5, 0.4, 0.4]]), "labels": torch.zeros(1, dtype=torch.long),
             "rel": torch.zeros(1, 1)},
        ]
        opt = torch.optim.AdamW(m.parameters(), lr=1e-3)
        first = None
        for _ in range(15):
            loss, _, _ = total_loss(m.forward_train(x), targets, Weights(), 1, 1.0)
            first = first if first is not None else float(loss)
            opt.zero_grad()
            loss.backward()
            opt.step()
        self.assertLess(float(loss), first)

    def test_warm_start_recovers_an_exported_model(self):
        import onnx_export
        from adjnet.warm_start import recover

        torch.manual_seed(1)
        config = dict(queries=8, hidden=32, enc_layers=1, dec_layers=2)
        m = AdjNet(**config)
        x = torch.rand(6, 3, INPUT_H, INPUT_W) * 255
        m.train()
        with torch.no_grad():
            # A trained model's parameters all differ; fresh zeros and ones would be merged by the exporter.
            for p in m.parameters():
                p.add_(torch.randn_like(p) * 0.02)
            for _ in range(3):
                m(x)  # batch norm gathers running statistics that the export folds away
        m.eval()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "adjnet.onnx"
            onnx_export.export(m, x[:2], path, ["image"], ["class_logits", "boxes", "adjacency"])
            got, err = recover(path, x, config)
        self.assertLess(err, 1e-4)
        with torch.no_grad():
            want, have = m(x[:2]), got.eval()(x[:2])
        for a, b in zip(want, have):
            self.assertLess(float((a - b).abs().max()), 1e-4)
        # Training mode normalises by the batch: the calibrated batch norm keeps the first layer's output.
        got.train()
        with torch.no_grad():
            xin = got.normalise(x)
            y_train = got.backbone.body[0](xin)
            got.eval()
            y_eval = got.backbone.body[0](xin)
        self.assertLess(float((y_train - y_eval).abs().max()), 1e-3)


class DepthTest(unittest.TestCase):
    """RGB-D Adj-Net: depth as a fourth channel, started from an RGB model."""

    @staticmethod
    def rgbd(batch: int, seed: int) -> torch.Tensor:
        g = torch.Generator().manual_seed(seed)
        rgb = torch.rand(batch, 3, INPUT_H, INPUT_W, generator=g) * 255
        depth = 0.5 + 0.5 * torch.rand(batch, 1, INPUT_H, INPUT_W, generator=g)
        depth[:, :, :20] = 0.0
        return torch.cat([rgb, depth], 1)

    def test_a_widened_model_computes_what_the_rgb_model_did_until_it_learns(self):
        torch.manual_seed(2)
        rgb = AdjNet(queries=8, hidden=32, enc_layers=1, dec_layers=2).eval()
        wide = rgb.with_depth().eval()
        self.assertEqual(wide.config["in_channels"], 4)
        x = self.rgbd(2, 0)
        with torch.no_grad():
            for a, b in zip(rgb(x[:, :3]), wide(x)):
                self.assertLess(float((a - b).abs().max()), 1e-5)
            # Once its depth weights are not zero, depth changes what it sees.
            wide.backbone.body[0][0].weight[:, 3].normal_(0.0, 0.5)
            far = x.clone()
            far[:, 3] = torch.where(far[:, 3] > 0, far[:, 3] + torch.linspace(0, 0.3, INPUT_W), 0.0)
            self.assertGreater(float((wide(x)[0] - wide(far)[0]).abs().max()), 1e-4)  # class logits
        with self.assertRaises(ValueError):
            wide.with_depth()
        with self.assertRaises(ValueError):
            AdjNet(in_channels=2)

    def test_depth_is_relative_to_the_mean_of_valid_pixels_and_missing_stays_zero(self):
        from adjnet.model import normalise_depth

        d = torch.zeros(1, 1, 4, 4)
        d[..., :2, :] = 1.0
        d[..., 2:3, :] = 1.2
        n = normalise_depth(d)
        # valid mean (8·1.0 + 4·1.2) / 12 = 1.0667 m; in decimetres
        self.assertAlmostEqual(float(n[0, 0, 0, 0]), -0.6667, places=3)
        self.assertAlmostEqual(float(n[0, 0, 2, 0]), 1.3333, places=3)
        self.assertEqual(float(n[0, 0, 3].abs().sum()), 0.0)
        # The same scene seen 30 cm further away gives the same input.
        self.assertLess(float((normalise_depth(torch.where(d > 0, d + 0.3, d)) - n).abs().max()), 1e-5)

    def test_warm_start_reads_the_channel_count_of_an_rgbd_export(self):
        import onnx_export
        from adjnet.export import example
        from adjnet.warm_start import input_channels, recover

        torch.manual_seed(3)
        config = dict(queries=8, hidden=32, enc_layers=1, dec_layers=2, in_channels=4)
        m = AdjNet(**config)
        with torch.no_grad():
            for p in m.parameters():
                p.add_(torch.randn_like(p) * 0.02)
        x = self.rgbd(6, 1)
        m.train()
        with torch.no_grad():
            m(x)
        m.eval()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "adjnet.onnx"
            onnx_export.export(m, example(m, 2, 0), path, ["image"], ["class_logits", "boxes", "adjacency"])
            self.assertEqual(input_channels(path), 4)
            got, err = recover(path, x, config)
        self.assertLess(err, 1e-4)
        self.assertEqual(got.in_channels, 4)


if __name__ == "__main__":
    unittest.main()
