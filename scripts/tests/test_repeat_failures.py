"""scripts/repeat_failures.py on a hand-made episode: a second failure on the
same object at another spot counts, one at the same spot or on another
object does not, and a folder without episodes is refused with exit 2."""

import json
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "repeat_failures.py"


def grasp(obj, x, y, success=False):
    return {"kind": "grasp", "object": obj, "target": [x, y, 0.05], "success": success}


class RepeatFailures(unittest.TestCase):
    def run_on(self, folder):
        return subprocess.run([sys.executable, str(SCRIPT), str(folder)],
                              capture_output=True, text=True, check=False)

    def test_counts_failures_on_an_object_that_failed_elsewhere(self):
        actions = [
            grasp(3, 0.50, 0.00),   # first failure on object 3
            grasp(3, 0.505, 0.0),   # 5 mm away: the same spot
            grasp(3, 0.50, 0.06),   # 6 cm along it: a repeat
            grasp(4, 0.60, 0.10),   # another object's first
            {"kind": "view"},
            grasp(3, 0.50, 0.03, success=True),
        ]
        with tempfile.TemporaryDirectory() as d:
            Path(d, "sub").mkdir()
            Path(d, "sub", "episode-1.json").write_text(json.dumps({"actions": actions}))
            out = self.run_on(d)
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertIn("1 episodes, 4 failed grasps, 1 on an object", out.stdout)

    def test_a_folder_without_episodes_is_refused(self):
        with tempfile.TemporaryDirectory() as d:
            out = self.run_on(d)
        self.assertEqual(out.returncode, 2)
        self.assertIn("no episode-*.json", out.stderr)


if __name__ == "__main__":
    unittest.main()
