"""Reads a duqim-recorder recording back with the rerun-sdk wheel and checks it
against the episode JSON the planner wrote for the same episode.

    python recorder/tests/read_back.py EPISODE.rrd EPISODE.json

Prints the rows per entity as JSON on stdout; exits 1 naming every mismatch.
Used by recorder/tests/recording.rs; the wheel's version is the crate's
(training/requirements.txt, Cargo.toml).
"""

import json
import sys
from collections import defaultdict

import rerun as rr
import rerun.experimental as rrx


def read(path):
    """Rows per entity, and the chunks of each entity."""
    reader = rrx.RrdReader(path)
    recordings = reader.recordings()
    if len(recordings) != 1:
        raise SystemExit(f"{path}: {len(recordings)} recordings in the file, expected 1")
    rows = defaultdict(int)
    chunks = defaultdict(list)
    for c in reader.stream():
        rows[c.entity_path] += c.num_rows
        chunks[c.entity_path].append(c.to_record_batch())
    return rows, chunks


def column(batches, name):
    """Values of one column over an entity's chunks, sorted by the `action`
    timeline when it has one (chunks are not in logging order)."""
    out = []
    for b in batches:
        values = b.column(name).to_pylist()
        order = b.column("action").cast("int64").to_pylist() if "action" in b.schema.names else [0] * len(values)
        out.extend(zip(order, values))
    return [v for _, v in sorted(out, key=lambda x: x[0])]


def main():
    rrd, episode = sys.argv[1], sys.argv[2]
    ep = json.load(open(episode))
    rows, chunks = read(rrd)
    problems = []

    def expect(what, got, want):
        if got != want:
            problems.append(f"{what}: {got} in the recording, {want} expected")

    actions = ep["actions"]
    expect("rows of /planner/actions", rows["/planner/actions"], len(actions))
    expect("rows of /belief/h_max", rows["/belief/h_max"], len(actions))
    lines = [t[0] if isinstance(t, list) else t for t in column(chunks["/planner/actions"], "TextLog:text")]
    kinds = [line.split(": ", 1)[1].split(" ", 1)[0] for line in lines]
    expect("action kinds in order", kinds, [a["kind"] for a in actions])
    h_max = [v[0] if isinstance(v, list) else v for v in column(chunks["/belief/h_max"], "Scalars:scalars")]
    for i, (a, h) in enumerate(zip(actions, h_max)):
        if a.get("h_max") is not None and abs(a["h_max"] - h) > 1e-4:
            problems.append(f"action {i}: H_max {h} in the recording, {a['h_max']} in the episode")
    grasps = sum(a["kind"] == "grasp" for a in actions)
    expect("rows of /world/planner/grasp (one per grasp)", rows["/world/planner/grasp"], grasps)
    # Every frame has its depth, and perception's estimate of it.
    frames = rows["/world/camera/rgb"]
    if frames < 1:
        problems.append("no camera frame recorded")
    expect("rows of /world/camera/depth", rows["/world/camera/depth"], frames)
    expect("rows of /world/camera/detections", rows["/world/camera/detections"], frames)
    # The arm at 50 Hz of robot time; lockstep bursts may cost some states.
    need = int(0.5 * ep["robot_seconds"] / 0.02)
    if rows["/world/arm/chain"] < need:
        problems.append(f"/world/arm/chain: {rows['/world/arm/chain']} rows for {ep['robot_seconds']} s of robot time (at least {need})")
    # Ground truth: the scene's objects, each a box.
    truth = chunks["/world/truth/objects"]
    if not truth:
        problems.append("no ground truth recorded")
    else:
        first = truth[0].column("Boxes3D:half_sizes").to_pylist()[0]
        expect("objects in the first ground truth", len(first), ep["objects"])
    if problems:
        print("\n".join(problems), file=sys.stderr)
    print(json.dumps({"rerun": rr.__version__, "rows": dict(sorted(rows.items()))}, indent=1))
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
