#!/usr/bin/env python3
"""Grasp failures by the chosen candidate's quality and by whether its object
lies within reach of a wall, from the planners' logs of an experiment.

    python3 scripts/grasp_failures_by_quality.py DIR [DIR ...]

DIR is an experiment's --out folder (or any folder above planner logs): every
`duqim-planner.log` (or `*.duqim-planner.log`) under it is read. Each grasp attempt is the planner's
"grasp object ... quality Q" line; it failed when the scorer's "failed: REASON"
line follows before the next attempt. An attempt that never moved (skipped)
has no "closed at TCP" or "Blocked" line and is left out. "By a wall" is the
push skill's reach: the grasp's centre within 8 cm of a wall of the standard
bin (centre (0.5, 0), inner half sizes 0.17 × 0.22 m).
"""

import pathlib
import re
import sys

ATTEMPT = re.compile(
    r"grasp object \d+ at \(([-\d.]+), ([-\d.]+), ([-\d.]+)\), width [\d.]+, quality ([\d.]+)"
)
FAILED = re.compile(r"failed: (\w+)")
BANDS = [(0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.6), (0.6, 1.01)]
NEAR_WALL = 0.08
BIN_CENTRE = (0.5, 0.0)
HALF_INNER = (0.17, 0.22)


def attempts(log: pathlib.Path):
    cur = None
    for line in log.read_text(errors="replace").splitlines():
        m = ATTEMPT.search(line)
        if m:
            if cur and cur["ran"]:
                yield cur
            x, y, _, q = (float(g) for g in m.groups())
            cur = {"x": x, "y": y, "q": q, "failure": None, "ran": False}
            continue
        if cur is None:
            continue
        if "closed at TCP" in line or "-> Blocked" in line:
            cur["ran"] = True
        m = FAILED.search(line)
        if m:
            cur["failure"] = m.group(1)
    if cur and cur["ran"]:
        yield cur


def wall_gap(a) -> float:
    return min(
        HALF_INNER[0] - abs(a["x"] - BIN_CENTRE[0]),
        HALF_INNER[1] - abs(a["y"] - BIN_CENTRE[1]),
    )


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    logs = []
    for d in sys.argv[1:]:
        p = pathlib.Path(d)
        if not p.is_dir():
            print(f"grasp_failures_by_quality: {d} is not a folder (give an experiment's --out)", file=sys.stderr)
            return 2
        logs += sorted(p.rglob("*duqim-planner.log"))
    if not logs:
        print("grasp_failures_by_quality: no duqim-planner.log under the folders given", file=sys.stderr)
        return 2
    rows = [a for log in logs for a in attempts(log)]
    print(f"{len(logs)} episodes, {len(rows)} grasp attempts\n")
    print("| quality | by a wall: attempts | failed | % | elsewhere: attempts | failed | % |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi in BANDS:
        cells = []
        for near in (True, False):
            v = [a for a in rows if lo <= a["q"] < hi and (wall_gap(a) < NEAR_WALL) == near]
            f = sum(a["failure"] is not None for a in v)
            pct = f"{100 * f / len(v):.0f}" if v else "–"
            cells += [str(len(v)), str(f), pct]
        print(f"| {lo:.1f}–{min(hi, 1.0):.1f} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
