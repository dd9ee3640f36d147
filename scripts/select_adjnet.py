#!/usr/bin/env python3
"""Chooses Adj-Net models and their P(object) threshold on the validation split.

    python3 scripts/select_adjnet.py --model runs/a.onnx --model runs/b.onnx \
        --data data/train-orderly --data data/grasp-random ... [--split test] \
        [--thresholds 0.5,0.6,0.7,0.8,0.9,0.95] [--json results/adjnet_selection.json]

For every model and threshold it runs `duqim-perception eval` (release build) on the
`--split` of the `--data` folders -- the last 5 % of each training folder's scenes, which
training never sees and which is not the held-out test split of `scripts/eval_adjnet.sh` --
and prints OR, OP, IA and the share of certain views (H_max <= H_th over the true objects)
overall and by family. A model's operating point is the threshold with the best F1 of OR
and OP overall; the best model is the one whose operating point has the best F1.
Only validation figures enter a choice (issue rules: the test split is never used for one).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "duqim-perception"


def f1(a: float, b: float) -> float:
    return 0.0 if a + b == 0 else 2 * a * b / (a + b)


def evaluate(model: Path, data: list[Path], split: str, threshold: float, threads: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "eval.json"
        cmd = [str(BIN), "eval", "--model", str(model), "--split", split, "--threshold", str(threshold),
               "--threads", str(threads), "--json", str(out)]
        for d in data:
            cmd += ["--data", str(d)]
        run = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited {run.returncode}: {run.stderr.strip()[-2000:]}")
        return json.loads(out.read_text())


def row(fig: dict, entropy: dict) -> dict:
    return {"OR": fig["OR"], "OP": fig["OP"], "IA": fig["IA"], "F1": f1(fig["OR"], fig["OP"]),
            "recall": fig["detection_recall"], "precision": fig["detection_precision"],
            "certain_pct": entropy.get("certain_without_false_pct"), "images": fig["images"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, action="append", required=True)
    p.add_argument("--data", type=Path, action="append", required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--thresholds", default="0.5,0.6,0.7,0.8,0.9,0.95")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    try:
        thresholds = [float(t) for t in args.thresholds.split(",")]
    except ValueError:
        print(f"error: --thresholds {args.thresholds!r}: expected numbers separated by commas", file=sys.stderr)
        return 2
    if any(not 0.0 <= t <= 1.0 for t in thresholds):
        print(f"error: --thresholds {args.thresholds}: each must be in [0, 1]", file=sys.stderr)
        return 2
    if not BIN.is_file():
        print(f"error: {BIN} is missing; build it: cargo build --release --locked -p duqim-perception",
              file=sys.stderr)
        return 2
    for m in args.model:
        if not m.is_file():
            print(f"error: --model {m} not found", file=sys.stderr)
            return 2
    results = []
    for m in args.model:
        for t in thresholds:
            try:
                e = evaluate(m, args.data, args.split, t, args.threads)
            except RuntimeError as err:
                print(f"error: {err}", file=sys.stderr)
                return 1
            ent = e["entropy"]["by_family"]
            rec = {"model": str(m), "threshold": t, "overall": row(e["overall"], ent["overall"]),
                   "by_family": {f: row(v, ent.get(f, {})) for f, v in e["by_family"].items()},
                   "ece": e["calibration"]["ece"]}
            results.append(rec)
            o = rec["overall"]
            fam = "  ".join(f"{f} {v['OR']:.1f}/{v['OP']:.1f}/{v['IA']:.1f}/{v['certain_pct']:.0f}%"
                            for f, v in rec["by_family"].items())
            print(f"{m}  P>={t:.2f}  overall OR {o['OR']:.1f} OP {o['OP']:.1f} IA {o['IA']:.1f} F1 {o['F1']:.1f} "
                  f"certain {o['certain_pct']:.1f}%  ECE {rec['ece']:.4f}  |  {fam}", flush=True)
    best = {}
    for r in results:
        b = best.get(r["model"])
        if b is None or r["overall"]["F1"] > b["overall"]["F1"]:
            best[r["model"]] = r
    print("\noperating points (best F1 of OR and OP on the validation split):")
    for m, r in best.items():
        print(f"  {m}: P >= {r['threshold']}, F1 {r['overall']['F1']:.1f}")
    winner = max(best.values(), key=lambda r: r["overall"]["F1"])
    print(f"best model: {winner['model']} at P >= {winner['threshold']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"split": args.split, "data": [str(d) for d in args.data],
                                         "results": results,
                                         "operating_points": {m: r["threshold"] for m, r in best.items()},
                                         "best": {"model": winner["model"], "threshold": winner["threshold"]}},
                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
