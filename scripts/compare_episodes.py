#!/usr/bin/env python3
"""One row per folder of episode JSON: grasp attempts and successes, why the
failed attempts failed (the scorer's `failure` field), piles cleared, and
objects broken and spilled per episode (in brackets, the spills of objects
that had been delivered, where the files tell). Compares two builds on the
same seeds.

    python3 scripts/compare_episodes.py "NAME=DIR" ["NAME=DIR" ...]
"""
import collections
import json
import pathlib
import sys

FAILURES = ["aborted", "blocked", "missed", "neighbour_lifted", "slipped_in_lift",
            "dropped_in_carry", "outside_box"]


def main(args):
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__.strip())
    head = ["change", "episodes", "attempts", "successes", "grasp success %"]
    head += [f.replace("_", " ") for f in FAILURES]
    head += ["cleared %", "broken / episode", "spilled / episode"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for arg in args:
        name, folder = arg.split("=", 1)
        files = sorted(pathlib.Path(folder).glob("*.json"))
        if not files:
            sys.exit(f"compare_episodes: no episode JSON in {folder}")
        eps = [json.loads(f.read_text()) for f in files]
        attempts = sum(e["grasp_attempts"] for e in eps)
        successes = sum(e["grasp_successes"] for e in eps)
        why = collections.Counter(a["failure"] for e in eps for a in e["actions"]
                                  if a["kind"] == "grasp" and a.get("failure"))
        n = len(eps)
        row = [name, n, attempts, successes, f"{100 * successes / max(attempts, 1):.1f}"]
        row += [why[f] for f in FAILURES]
        row += [f"{100 * sum(e['remaining'] == 0 for e in eps) / n:.0f}",
                f"{sum(e['broken'] for e in eps) / n:.2f}",
                spills(eps)]
        print("| " + " | ".join(str(x) for x in row) + " |")


def spills(eps):
    """Spilled objects per episode; in brackets those that had been
    delivered, when every file has the scorer's `spilled_delivered`."""
    n = len(eps)
    text = f"{sum(e['spilled'] for e in eps) / n:.2f}"
    if all("spilled_delivered" in e for e in eps):
        text += f" ({sum(e['spilled_delivered'] for e in eps) / n:.2f} delivered)"
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
