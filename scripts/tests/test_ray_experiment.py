"""scripts/ray_experiment.py on a local Ray instance that each test starts:
a data set in shards equals one `duqim-sim dataset` run file for file, two
episodes come back in experiment.sh's layout equal to the same episode run
directly, and an episode that keeps failing is recorded with its logs.

Binaries: DUQIM_BIN_DIR (relative to the repository; scripts/test.sh sets
target/debug), else target/release.
"""

import filecmp
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DRIVER = ROOT / "scripts" / "ray_experiment.py"
BIN = os.environ.get("DUQIM_BIN_DIR", "target/release")
GRASP_MODEL = "models/grasp_object.onnx"


def driver(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(DRIVER), *args, "--bin-dir", BIN, "--num-cpus", "2"],
        cwd=ROOT, capture_output=True, text=True, check=False, timeout=900,
    )  # fmt: skip


def same_tree(a: Path, b: Path) -> list[str]:
    """Files that differ or exist on one side only, recursively."""
    cmp = filecmp.dircmp(a, b)
    out = [f"{a}: {n}" for n in cmp.left_only] + [f"{b}: {n}" for n in cmp.right_only]
    out += [f"{a / n} differs" for n in filecmp.cmpfiles(a, b, cmp.common_files, shallow=False)[1]]
    for sub in cmp.common_dirs:
        out += same_tree(a / sub, b / sub)
    return out


def figures(path: Path) -> dict:
    """An episode file without its one wall-clock figure."""
    d = json.loads(path.read_text())
    d.pop("wall_seconds")
    return d


class RayExperiment(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="duqim-ray-test-")
        self.dir = Path(self.tmp.name)

    def tearDown(self):
        self.tmp.cleanup()

    def test_a_sharded_data_set_equals_one_run(self):
        merged, direct = self.dir / "ray", self.dir / "direct"
        r = driver("dataset", "--family", "orderly", "--scenes", "3", "--views", "1", "--seed", "7",
                   "--test-fraction", "0.34", "--shard", "1", "--out", str(merged))  # fmt: skip
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("3 of 3 shards", r.stderr)
        subprocess.run(
            [str(ROOT / BIN / "duqim-sim"), "dataset", "--family", "orderly", "--scenes", "3", "--views", "1",
             "--seed", "7", "--test-fraction", "0.34", "--out", str(direct)],
            check=True, capture_output=True,
        )  # fmt: skip
        self.assertEqual(same_tree(merged, direct), [])
        self.assertEqual((merged / "ImageSets/Main/test.txt").read_text(), "orderly_000009_00\n")
        # Nothing is overwritten.
        again = driver("dataset", "--family", "orderly", "--scenes", "1", "--out", str(merged))
        self.assertEqual(again.returncode, 2, again.stderr)
        self.assertIn("not empty", again.stderr)

    def test_two_episodes_come_back_in_the_experiment_layout_as_run_directly(self):
        out, results = self.dir / "runs", self.dir / "results"
        common = ["--scenes", "2", "--runs", "1", "--perception", "oracle", "--families", "orderly",
                  "--policies", "baseline", "--grasp-model", GRASP_MODEL, "--seed", "100"]  # fmt: skip
        r = driver("episodes", *common, "--max-actions", "2", "--out", str(out), "--results", str(results))
        self.assertEqual(r.returncode, 0, r.stderr)
        files = sorted(results.glob("episode-*.json"))
        self.assertEqual([f.name for f in files], [
            "episode-oracle-orderly-baseline-scene100-run0.json",
            "episode-oracle-orderly-baseline-scene101-run0.json",
        ])  # fmt: skip
        self.assertTrue((self.dir / "results.md").is_file())
        ray_episode = out / "oracle/orderly/baseline/scene101-run0/episode-baseline-orderly-101.json"
        self.assertTrue((ray_episode.parent / "done").is_file())
        labels = json.loads(ray_episode.read_text())["labels"]
        self.assertIn("clock=lockstep-planner", labels)
        self.assertTrue(any(label.startswith("host=") for label in labels), labels)
        # The same episode through the launcher here: the same file.
        direct = self.dir / "direct"
        subprocess.run(
            ["bash", "scripts/launch.sh", "--bin-dir", BIN, "--policy", "baseline", "--family", "orderly",
             "--seed", "101", "--perception", "oracle", "--grasp-model", GRASP_MODEL, "--oracle-seed", "10100",
             "--run", "0", "--max-actions", "2", "--out", str(direct)],
            cwd=ROOT, check=True, capture_output=True, timeout=600,
        )  # fmt: skip
        self.assertEqual(figures(ray_episode), figures(direct / ray_episode.name))
        # Run again: everything is done, nothing runs.
        again = driver("episodes", *common, "--out", str(out), "--results", str(results))
        self.assertEqual(again.returncode, 0, again.stderr)
        self.assertIn("0 episode(s) to run", again.stderr)

    def test_an_episode_that_keeps_failing_is_tried_twice_and_kept_with_its_logs(self):
        bad = self.dir / "bad.onnx"
        bad.write_text("not a model\n")
        out = self.dir / "runs"
        r = driver("episodes", "--scenes", "1", "--runs", "1", "--perception", "oracle", "--families", "orderly",
                   "--policies", "baseline", "--grasp-model", str(bad), "--out", str(out),
                   "--results", str(self.dir / "results"))  # fmt: skip
        self.assertEqual(r.returncode, 1, r.stderr)
        d = out / "oracle/orderly/baseline/scene100-run0"
        self.assertTrue((d / "done").is_file())
        self.assertEqual(list(d.glob("episode-*.json")), [])
        self.assertIn("duqim-perception.log", [p.name for p in d.iterdir()])
        self.assertIn("no result", r.stderr)

    def test_a_node_that_disappears_loses_only_its_running_episodes(self):
        from ray.cluster_utils import Cluster

        # A head without CPUs and two one-CPU worker nodes on this machine.
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
        try:
            doomed = cluster.add_node(num_cpus=1)
            cluster.add_node(num_cpus=1)
            out, results = self.dir / "runs", self.dir / "results"
            cmd = [sys.executable, str(DRIVER), "episodes", "--address", cluster.address, "--bin-dir", BIN,
                   "--scenes", "3", "--runs", "1", "--perception", "oracle", "--families", "orderly",
                   "--policies", "baseline", "--grasp-model", GRASP_MODEL, "--seed", "100", "--max-actions", "2",
                   "--out", str(out), "--results", str(results)]  # fmt: skip
            driver_proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            # Lose a node while the first two episodes run (each takes longer than this).
            deadline = time.time() + 120
            launched = Path(tempfile.gettempdir())
            before = set(launched.glob("duqim-ray-*/duqim-sim.log"))
            while not set(launched.glob("duqim-ray-*/duqim-sim.log")) - before:
                self.assertLess(time.time(), deadline, "no episode started in 120 s")
                time.sleep(0.5)
            time.sleep(3)
            cluster.remove_node(doomed)
            _, stderr = driver_proc.communicate(timeout=900)
            self.assertEqual(driver_proc.returncode, 0, stderr)
            self.assertEqual(len(list(results.glob("episode-*.json"))), 3, stderr)
            # The lost episode's folder stayed behind (its worker was killed),
            # and its processes stopped with the worker instead of running on.
            lost = [d.parent for d in set(launched.glob("duqim-ray-*/duqim-sim.log")) - before]
            self.assertEqual(len(lost), 1, f"{lost}\n{stderr}")
            time.sleep(2)
            left = subprocess.run(["pgrep", "-f", str(lost[0])], capture_output=True, text=True).stdout
            self.assertEqual(left, "", f"processes of the lost episode still run: {left}")
            shutil.rmtree(lost[0], ignore_errors=True)
        finally:
            cluster.shutdown()

    def test_bad_usage_exits_2_before_starting_ray(self):
        for args in (["episodes", "--families", "tidy"], ["episodes", "--policies", "greedy"],
                     ["episodes", "--grasp-model", "models/none.onnx"],
                     ["dataset", "--family", "orderly", "--scenes", "0", "--out", str(self.dir / "x")],
                     ["dataset", "--family", "orderly", "--scenes", "2", "--test-fraction", "nan",
                      "--out", str(self.dir / "y")]):  # fmt: skip
            r = driver(*args)
            self.assertEqual(r.returncode, 2, f"{args}: {r.stderr}")
            self.assertNotIn("Started a local Ray instance", r.stderr, args)


if __name__ == "__main__":
    unittest.main()
