#!/usr/bin/env python3
"""Failed grasps that repeat on an object already failed at another spot.

    python3 scripts/repeat_failures.py DIR [DIR ...]

DIR is a folder of episode files (`episode-*.json`, searched recursively), as
`duqim-planner table --runs` reads them. Per folder: the failed grasp attempts,
and of those the ones whose object (the scorer's attribution, `object`) had
already failed in the same episode at an aimed TCP (`target`) more than
1.5 cm away across the bin: the failures a penalty per spot does not reach.
"""

import json
import math
import pathlib
import sys

SAME_SPOT = 0.015


def count(folder: pathlib.Path) -> tuple[int, int, int]:
    """(episodes, failed attempts, repeats on the same object elsewhere)."""
    episodes = failed = repeats = 0
    for path in sorted(folder.rglob("episode-*.json")):
        episodes += 1
        before: list[tuple[int, list[float]]] = []
        for a in json.loads(path.read_text())["actions"]:
            if a.get("kind") != "grasp" or a.get("success"):
                continue
            failed += 1
            target = a.get("target")
            if target is None:
                continue
            if any(
                o == a.get("object") and math.dist(target[:2], t[:2]) > SAME_SPOT
                for o, t in before
            ):
                repeats += 1
            before.append((a.get("object"), target))
    return episodes, failed, repeats


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    for arg in argv:
        folder = pathlib.Path(arg)
        if not folder.is_dir():
            print(f"repeat_failures: {arg}: not a folder of episode files", file=sys.stderr)
            return 2
        episodes, failed, repeats = count(folder)
        if episodes == 0:
            print(f"repeat_failures: {arg}: no episode-*.json under it", file=sys.stderr)
            return 2
        print(f"{arg}: {episodes} episodes, {failed} failed grasps, "
              f"{repeats} on an object that failed before at another spot")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
