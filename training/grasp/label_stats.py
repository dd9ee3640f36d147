"""How often a supporting object carries a labelled grasp, against a free one.

Per view and annotated object: whether it has at least one whole labelled
grasp rectangle, in the scene-scope labels (sidecar `grasps`, the maps in
Grasp/) and in the object-scope labels (`grasps_object`, GraspObject/). An object supports when another rests on it
(sidecar `adjacency[i][j] = 1`: object i rests on object j).

    python -m grasp.label_stats --data data/train-hierarchy [--data ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def stats(roots: list[Path]) -> dict:
    counts = {scope: {"supporting": [0, 0], "free": [0, 0]} for scope in ("scene", "object")}
    views = 0
    for root in roots:
        sidecars = sorted((root / "Sidecar").glob("*.json"))
        if not sidecars:
            raise FileNotFoundError(f"{root}/Sidecar holds no views: is {root} a data set written by `duqim-sim dataset`?")
        for sc in sidecars:
            meta = json.loads(sc.read_text())
            if "grasp_map_object" not in meta:
                raise ValueError(f"{sc}: no object-scope labels; regenerate {root} with this duqim-sim")
            adj = meta["adjacency"]
            supporting = [any(row[j] for row in adj) for j in range(len(adj))]
            held = {
                "scene": {int(g[6]) for g in meta["grasps"]},
                "object": {int(g[6]) for g in meta["grasps_object"]},
            }
            for i in meta["annotated"]:
                kind = "supporting" if supporting[i] else "free"
                for scope, objs in held.items():
                    counts[scope][kind][0] += int(i in objs)
                    counts[scope][kind][1] += 1
            views += 1
    out: dict = {"views": views}
    for scope, c in counts.items():
        for kind, (hit, total) in c.items():
            out[f"{scope}_{kind}_pct"] = 100.0 * hit / max(total, 1)
            out[f"{kind}_objects"] = total
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, action="append", required=True)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    try:
        s = stats(a.data)
    except (FileNotFoundError, ValueError) as e:
        print(f"label_stats: {e}", file=sys.stderr)
        return 2
    print(json.dumps(s, indent=1))
    if a.json:
        a.json.write_text(json.dumps(s, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
