"""scripts/plots.py on small fixtures: the figures are written, the page's
figure block is added once and replaced in place, and bad input is refused
with exit 2 and a message naming what was wrong."""

import json
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLOTS = ROOT / "scripts" / "plots.py"


def estimate(mean, lo, hi):
    return {"mean": mean, "mean_ci": [lo, hi], "pooled": mean, "pooled_ci": [lo, hi]}


TABLE = {
    "rows": [
        {"perception": "oracle", "family": "orderly", "policy": "baseline", "grasp_model": "grasp.onnx",
         "episodes": 2, "grasp_success_pct": estimate(90, 80, 100), "action_efficiency_pct": estimate(85, 70, 95),
         "order_error_pct": estimate(20, 10, 30), "h_max_by_views": []},
        {"perception": "oracle", "family": "orderly", "policy": "duqim", "grasp_model": "grasp.onnx",
         "episodes": 2, "grasp_success_pct": estimate(95, 90, 100), "action_efficiency_pct": estimate(70, 60, 80),
         "order_error_pct": estimate(2, 0, 5), "h_max_by_views": [[0, 0.69], [1, 0.5], [2, 0.3], [0, 0.1]]},
    ],
    "paper": [{"family": "orderly", "policy": "baseline", "grasp_success_pct": 85.2,
               "action_efficiency_pct": 85.2, "order_error_pct": 24.6}],
}

PAGE = """# Latency

## Ticks

| µs | samples | p50 | p90 | p99 | p99.9 | max |
|---|---|---|---|---|---|---|
| tick compute | 1000 | 0.6 | 0.9 | 1.5 | 3.0 | 9.0 |
| **state → command** | 1000 | 20 | 40 | 90 | 150 | 400 |

Some text after the table.
"""


def run(*args):
    return subprocess.run([sys.executable, str(PLOTS), *args], capture_output=True, text=True, check=False)


class PlotsTest(unittest.TestCase):
    def setUp(self):
        self.dir = Path(tempfile.mkdtemp(prefix="duqim-plots-"))

    def test_bins_writes_both_figures_and_embeds_them_once(self):
        table = self.dir / "t.json"
        table.write_text(json.dumps(TABLE))
        page = self.dir / "page.md"
        page.write_text("# Bin clearing\n\n| a | b |\n|---|---|\n")
        for _ in range(2):
            r = run("bins", "--table", str(table), "--out", str(self.dir / "figs"), "--embed", str(page))
            self.assertEqual(r.returncode, 0, r.stderr)
        for name in ("rates.png", "h_max_by_views.png"):
            png = (self.dir / "figs" / name).read_bytes()
            self.assertTrue(png.startswith(b"\x89PNG") and len(png) > 5000, name)
        text = page.read_text()
        self.assertEqual(text.count("<!-- figures -->"), 1, text)
        self.assertIn("![rates.png](figs/rates.png)", text)
        self.assertTrue(text.startswith("# Bin clearing\n\n| a | b |"), text)

    def test_latency_reads_every_percentile_table_and_keeps_the_page(self):
        page = self.dir / "latency.md"
        page.write_text(PAGE)
        r = run("latency", "--page", str(page), "--out", str(self.dir / "figs"), "--embed")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue((self.dir / "figs" / "latency_cdf.png").read_bytes().startswith(b"\x89PNG"))
        text = page.read_text()
        self.assertTrue(text.startswith(PAGE.rstrip("\n")), text)
        self.assertIn("![latency_cdf.png](figs/latency_cdf.png)", text)

    def test_bad_input_is_refused_with_exit_2_and_says_what(self):
        bad = self.dir / "bad.json"
        bad.write_text(json.dumps({"rows": [dict(TABLE["rows"][0], order_error_pct=estimate(float("nan"), 0, 1))]}))
        r = run("bins", "--table", str(bad), "--out", str(self.dir / "figs"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("order_error_pct is not a finite mean", r.stderr)
        r = run("bins", "--table", str(self.dir / "missing.json"), "--out", str(self.dir / "figs"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("duqim-planner table", r.stderr)
        page = self.dir / "none.md"
        page.write_text("# nothing here\n")
        r = run("latency", "--page", str(page), "--out", str(self.dir / "figs"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("no table with percentile columns", r.stderr)


if __name__ == "__main__":
    unittest.main()
