"""Data-parallel training: two CPU processes under torchrun keep identical replicas."""

import re
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
from PIL import Image

from adjnet.model import INPUT_H, INPUT_W

TRAINING = Path(__file__).resolve().parents[1]


def write_tiny_set(root: Path, images: int) -> None:
    """A VMRD-layout set of coloured boxes, some resting on others."""
    for sub in ("JPEGImages", "Annotations", "ImageSets/Main"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    names = []
    for k in range(images):
        name = f"tiny_{k:03d}"
        names.append(name)
        rgb = np.full((INPUT_H, INPUT_W, 3), 90, dtype=np.uint8)
        objects = []
        for i in range(int(rng.integers(1, 4))):
            x0, y0 = int(rng.integers(10, 200)), int(rng.integers(10, 140))
            x1, y1 = x0 + int(rng.integers(30, 100)), y0 + int(rng.integers(30, 90))
            rgb[y0:y1, x0:x1] = rng.integers(0, 255, 3)
            father = f"<father><num>{i - 1}</num></father>" if i > 0 else "<father/>"
            objects.append(f"<object><name>box</name><index>{i}</index>{father}"
                           f"<bndbox><xmin>{x0 + 1}</xmin><ymin>{y0 + 1}</ymin><xmax>{x1}</xmax><ymax>{y1}</ymax>"
                           f"</bndbox></object>")
        Image.fromarray(rgb).save(root / "JPEGImages" / f"{name}.png")
        (root / "Annotations" / f"{name}.xml").write_text(
            f"<annotation><size><width>{INPUT_W}</width><height>{INPUT_H}</height><depth>3</depth></size>"
            + "".join(objects) + "</annotation>")
    (root / "ImageSets/Main/trainval.txt").write_text("\n".join(names[:-2]) + "\n")
    (root / "ImageSets/Main/test.txt").write_text("\n".join(names[-2:]) + "\n")


class DistributedTest(unittest.TestCase):
    def test_two_cpu_ranks_hold_the_same_weights(self):
        with tempfile.TemporaryDirectory() as tmp:
            data, out = Path(tmp) / "data", Path(tmp) / "run"
            write_tiny_set(data, 14)
            cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                   "-m", "adjnet.train", "--data", str(data), "--out", str(out), "--threads", "1",
                   "--queries", "8", "--hidden", "32", "--enc-layers", "1", "--dec-layers", "2", "--batch", "4",
                   "--detector-epochs", "1", "--adjacency-epochs", "1", "--val-images", "2"]
            run = subprocess.run(cmd, cwd=TRAINING, capture_output=True, text=True, timeout=600)
            self.assertEqual(run.returncode, 0, run.stdout + run.stderr)
            digests = dict(re.findall(r"rank (\d) of 2: parameters sha256 ([0-9a-f]+)", run.stdout))
            self.assertEqual(sorted(digests), ["0", "1"], run.stdout)
            self.assertEqual(digests["0"], digests["1"])
            self.assertTrue((out / "model.pt").is_file())
            # Both stages ran (3 steps each: 12 images, 4 per batch), and only rank 0 logged them.
            log = (out / "log.jsonl").read_text().splitlines()
            self.assertEqual([line.count('"stage"') for line in log], [1, 1])

            # The replicas also moved away from their common start: the digest is not of an untrained model.
            fresh = subprocess.run(cmd[:-6] + ["--detector-epochs", "0", "--adjacency-epochs", "0",
                                               "--val-images", "2", "--out", str(Path(tmp) / "fresh")],
                                   cwd=TRAINING, capture_output=True, text=True, timeout=600)
            self.assertEqual(fresh.returncode, 0, fresh.stderr)
            untrained = re.findall(r"rank 0 of 2: parameters sha256 ([0-9a-f]+)", fresh.stdout)
            self.assertEqual(len(untrained), 1, fresh.stdout)
            self.assertNotEqual(untrained[0], digests["0"])


if __name__ == "__main__":
    unittest.main()
