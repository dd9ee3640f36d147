#!/usr/bin/env python3
"""The bin-clearing experiment and data set generation fanned out over Ray.

    python scripts/ray_experiment.py episodes [--address auto] [experiment.sh's options]
    python scripts/ray_experiment.py dataset --family orderly --scenes 1200 --views 4 --out data/x

`episodes` runs the episodes `scripts/experiment.sh` would run (the same
folders under --out, the same seeds, oracle noise seeds and runs), one Ray task
per episode, each task starting one episode's four processes on its node
through `scripts/launch.sh`. In lockstep the planner holds the simulator's
clock, so an episode's file is the same on any node and at any load. The
driver writes each episode JSON where experiment.sh keeps it as soon as it
comes back (an interrupted run resumes where it stopped), then runs
`experiment.sh --collect` for the results folder and the table.

`dataset` runs `duqim-sim dataset` on shards of consecutive scene seeds and
merges them into one VMRD-layout folder. A scene's views depend only on its
seed, and the test split is the last scenes, as in one `duqim-sim dataset` run:
the merged folder has the same files as that run.

Nodes need the repository (with its built binaries, models and .venv) at the
same path, `--root` (default: this checkout): a shared file system, or the same
checkout built on each machine. Against an existing cluster (`ray start --head`
on one machine, `ray start --address HEAD:6379` on the others) pass
`--address auto` on the head, or `--address HEAD:6379`; without --address a
local Ray instance is started with this machine's cores.

Failures: an episode whose launcher fails is tried once more (a fresh iceoryx2
prefix: the launcher's pid is in it) and then recorded as failed, with its
logs, in its folder; a task whose node disappears is re-run elsewhere by Ray
(`max_retries`), and the episodes already back are kept.

Exit codes: 0 done; 1 some episodes or shards failed; 2 bad usage or set-up.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BINARIES = ("duqim-sim", "duqim-controller", "duqim-perception", "duqim-planner")
POLICIES = ("duqim", "duqim-target", "baseline")
FAMILIES = ("orderly", "random", "hierarchy")


class Usage(Exception):
    """Bad usage or set-up (exit code 2)."""


# ---------------------------------------------------------------- episodes


def episode_list(a: argparse.Namespace) -> list[dict]:
    """Every episode of the experiment, run-major as in experiment.sh."""
    kinds = {"adjnet": ["adjnet"], "oracle": ["oracle"], "both": ["adjnet", "oracle"]}[a.perception]
    out = []
    for r in range(a.runs):
        for kind in kinds:
            for family in a.families.split():
                for entry in a.policies.split():
                    policy, _, model = entry.partition("@")
                    model = model or a.grasp_model
                    row = policy if "@" not in entry else f"{policy}@{Path(model).stem}"
                    for s in range(a.scenes):
                        scene = a.seed + s
                        out.append(
                            {
                                "kind": kind,
                                "family": family,
                                "row": row,
                                "policy": policy,
                                "model": model,
                                "scene": scene,
                                "run": r,
                                "oracle_seed": scene * 100 + r,
                                "dir": f"{a.out}/{kind}/{family}/{row}/scene{scene}-run{r}",
                            }
                        )
    return out


def launch_command(e: dict, bin_dir: str, out: str, max_actions: int | None, spin: bool) -> list[str]:
    cmd = [
        "bash", "scripts/launch.sh", "--bin-dir", bin_dir, "--policy", e["policy"],
        "--family", e["family"], "--seed", str(e["scene"]), "--perception", e["kind"],
        "--grasp-model", e["model"], "--oracle-seed", str(e["oracle_seed"]),
        "--run", str(e["run"]), "--out", out,
    ]  # fmt: skip
    if max_actions is not None:
        cmd += ["--max-actions", str(max_actions)]
    if not spin:
        # Episodes share the node's cores: each pair sleeps through the other's turn.
        cmd += ["--lockstep-sleep"]
    return cmd


def die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the Ray worker that started
    it dies (its node lost), so that the launcher stops its four processes
    instead of running on, orphaned, beside the retry."""
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def run_episode(e: dict, root: str, bin_dir: str, max_actions: int | None, spin: bool) -> dict:
    """One episode on this node; tried twice. Runs inside a Ray task."""
    logs: dict[str, str] = {}
    for attempt in (1, 2):
        with tempfile.TemporaryDirectory(prefix="duqim-ray-") as tmp:
            proc = subprocess.run(
                launch_command(e, bin_dir, tmp, max_actions, spin),
                cwd=root, capture_output=True, text=True, check=False, preexec_fn=die_with_parent,
            )  # fmt: skip
            found = sorted(Path(tmp).glob("episode-*.json"))
            if proc.returncode == 0 and found:
                return {
                    "ok": True,
                    "name": found[0].name,
                    "json": found[0].read_text(),
                    "summary": proc.stdout.strip().splitlines()[-1:] or [""],
                    "node": socket.gethostname(),
                    "attempts": attempt,
                }
            logs = {p.name: p.read_text(errors="replace")[-20000:] for p in Path(tmp).glob("*.log")}
            logs["launch.stderr"] = proc.stderr[-20000:]
            logs["launch.exit"] = f"{proc.returncode}\n"
    return {"ok": False, "logs": logs, "node": socket.gethostname(), "attempts": 2}


def check_setup(root: Path, bin_dir: str, models: list[str]) -> None:
    for b in BINARIES:
        if not os.access(root / bin_dir / b, os.X_OK):
            raise Usage(f"{root / bin_dir / b} missing: build it (cargo build --release) or pass --bin-dir")
    for m in models:
        if not (root / m).is_file():
            raise Usage(f"grasp model {m} not found under {root}")


def episodes(a: argparse.Namespace, ray) -> int:
    if not (1 <= a.scenes <= 100_000 and 1 <= a.runs <= 1000):
        raise Usage("--scenes must be in 1..=100000 and --runs in 1..=1000")
    for f in a.families.split():
        if f not in FAMILIES:
            raise Usage(f"family {f} must be one of {', '.join(FAMILIES)}")
    for entry in a.policies.split():
        if entry.partition("@")[0] not in POLICIES:
            raise Usage(f"policy {entry} must be one of {', '.join(POLICIES)} (optionally @MODEL.onnx)")
    root = Path(a.root).resolve()
    todo = [e for e in episode_list(a) if not (root / e["dir"] / "done").exists()]
    check_setup(root, a.bin_dir, sorted({e["model"] for e in todo}))
    init(ray, a)
    task = ray.remote(num_cpus=a.cpus_per_episode, max_retries=1)(run_episode)
    pending = {
        task.remote(e, str(root), a.bin_dir, a.max_actions, a.spin): e for e in todo
    }
    print(f"ray_experiment: {len(todo)} episode(s) to run, {len(pending)} submitted", file=sys.stderr)
    failed, done, started = 0, 0, time.time()
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        e = pending.pop(ready[0])
        d = root / e["dir"]
        d.mkdir(parents=True, exist_ok=True)
        try:
            r = ray.get(ready[0])
        except Exception as err:  # a task Ray gave up on (its node died twice)
            r = {"ok": False, "logs": {"ray.error": f"{err}\n"}, "node": "?", "attempts": 2}
        if r["ok"]:
            (d / r["name"]).write_text(r["json"])
        else:
            failed += 1
            for name, text in r["logs"].items():
                (d / name).write_text(text)
        (d / "done").touch()
        done += 1
        print(
            f"ray_experiment: [{done}/{len(todo)}] {e['kind']} {e['family']} {e['row']} scene {e['scene']} "
            f"run {e['run']} on {r['node']}: {r['summary'][0] if r['ok'] else 'FAILED, logs in ' + str(d)} "
            f"({time.time() - started:.0f} s)",
            file=sys.stderr,
        )
    collect = [
        "bash", "scripts/experiment.sh", "--collect", "--bin-dir", a.bin_dir, "--scenes", str(a.scenes),
        "--runs", str(a.runs), "--perception", a.perception, "--out", a.out, "--seed", str(a.seed),
        "--families", a.families, "--grasp-model", a.grasp_model, "--results", a.results,
        "--policies", a.policies,
    ]  # fmt: skip
    if subprocess.run(collect, cwd=root, check=False).returncode != 0:
        raise Usage("experiment.sh --collect failed (see above)")
    return 1 if failed else 0


# ---------------------------------------------------------------- data set


def shards(seed: int, scenes: int, test_fraction: float, size: int) -> list[tuple[int, int, bool]]:
    """(first seed, scenes, test split?) for each shard: the last
    round(scenes · test_fraction) scenes are the test split, as in one run."""
    n_test = round(scenes * test_fraction)
    out = []
    for lo, hi, test in ((0, scenes - n_test, False), (scenes - n_test, scenes, True)):
        for k in range(lo, hi, size):
            out.append((seed + k, min(size, hi - k), test))
    return out


def run_shard(args: list[str], first: int, count: int, test: bool, root: str, sim: str, threads: int) -> dict:
    """One shard on this node, returned as a tar archive. Runs inside a Ray task."""
    with tempfile.TemporaryDirectory(prefix="duqim-ray-data-") as tmp:
        out = Path(tmp) / "shard"
        cmd = [sim, "dataset", *args, "--seed", str(first), "--scenes", str(count),
               "--test-fraction", "1" if test else "0", "--out", str(out)]  # fmt: skip
        env = {**os.environ, "RAYON_NUM_THREADS": str(threads)}
        proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, env=env, check=False)
        if proc.returncode != 0:
            return {"ok": False, "log": proc.stderr[-20000:], "exit": proc.returncode, "node": socket.gethostname()}
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            tar.add(out, arcname=".")
        return {"ok": True, "tar": buf.getvalue(), "node": socket.gethostname()}


def dataset(a: argparse.Namespace, ray) -> int:
    if not (1 <= a.scenes <= 1_000_000 and 1 <= a.shard <= 100_000):
        raise Usage("--scenes must be in 1..=1000000 and --shard in 1..=100000")
    if not 0.0 <= a.test_fraction <= 1.0:
        raise Usage(f"--test-fraction {a.test_fraction} must be within [0, 1]")
    root = Path(a.root).resolve()
    sim = root / a.bin_dir / "duqim-sim"
    if not os.access(sim, os.X_OK):
        raise Usage(f"{sim} missing: build it (cargo build --release -p duqim-sim) or pass --bin-dir")
    out = Path(a.out).resolve()
    if out.exists() and any(out.iterdir()):
        raise Usage(f"--out {out} is not empty: give a new folder (nothing is overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    args = ["--family", a.family, "--views", str(a.views), "--width", str(a.width), "--height", str(a.height)]
    plan = shards(a.seed, a.scenes, a.test_fraction, a.shard)
    init(ray, a)
    task = ray.remote(num_cpus=a.cpus_per_shard, max_retries=1)(run_shard)
    refs = [task.remote(args, first, count, test, str(root), str(sim), a.cpus_per_shard) for first, count, test in plan]
    lists: dict[str, list[str]] = {"trainval": [], "test": []}
    failed = 0
    with tempfile.TemporaryDirectory(prefix="duqim-ray-merge-", dir=out.parent) as tmp:
        staging = Path(tmp)
        # In seed order, so the split lists read as one run's would.
        for (first, count, test), ref in zip(plan, refs):
            r = ray.get(ref)
            if not r["ok"]:
                failed += 1
                print(f"ray_experiment: shard of seeds {first}..{first + count} failed on {r['node']} "
                      f"(exit {r['exit']}):\n{r['log']}", file=sys.stderr)  # fmt: skip
                continue
            part = staging / f"shard-{first}"
            with tarfile.open(fileobj=io.BytesIO(r["tar"])) as tar:
                tar.extractall(part, filter="data")
            for name in lists:
                lists[name] += (part / "ImageSets/Main" / f"{name}.txt").read_text().splitlines()
                (part / "ImageSets/Main" / f"{name}.txt").unlink()
            for f in sorted(p for p in part.rglob("*") if p.is_file()):
                dest = out / f.relative_to(part)
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(f, dest)
            print(f"ray_experiment: seeds {first}..{first + count} ({'test' if test else 'trainval'}) from {r['node']}",
                  file=sys.stderr)  # fmt: skip
    (out / "ImageSets/Main").mkdir(parents=True, exist_ok=True)
    for name, ids in lists.items():
        (out / "ImageSets/Main" / f"{name}.txt").write_text("".join(f"{i}\n" for i in ids))
    print(f"ray_experiment: {len(lists['trainval']) + len(lists['test'])} views in {out} "
          f"({len(plan) - failed} of {len(plan)} shards)", file=sys.stderr)  # fmt: skip
    return 1 if failed else 0


# ---------------------------------------------------------------- driver


def init(ray, a: argparse.Namespace) -> None:
    if a.address:
        ray.init(address=a.address, log_to_driver=False)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False, log_to_driver=False)
    print(f"ray_experiment: Ray {ray.__version__}, {ray.cluster_resources().get('CPU', 0):.0f} CPUs "
          f"on {len(ray.nodes())} node(s)", file=sys.stderr)  # fmt: skip


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--address", help="an existing Ray cluster (auto, or HEAD:6379); default: start a local one")
    common.add_argument("--num-cpus", type=int, help="CPUs of the local instance (default: all)")
    common.add_argument("--root", default=str(ROOT), help="the repository's path on every node")
    common.add_argument("--bin-dir", default="target/release", help="the binaries, relative to --root")
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("episodes", parents=[common], help="bin-clearing episodes (experiment.sh's layout)")
    e.add_argument("--scenes", type=int, default=10)
    e.add_argument("--runs", type=int, default=5)
    e.add_argument("--perception", choices=["adjnet", "oracle", "both"], default="both")
    e.add_argument("--out", default="runs/experiment")
    e.add_argument("--seed", type=int, default=100)
    e.add_argument("--families", default="orderly random")
    e.add_argument("--grasp-model", default="models/grasp.onnx")
    e.add_argument("--results", default="results/bin_clearing")
    e.add_argument("--policies", default="duqim baseline")
    e.add_argument("--max-actions", type=int, help="end each episode after this many actions (default: the launcher's)")
    e.add_argument("--cpus-per-episode", type=float, default=1.0, help="Ray CPUs each episode asks for")
    e.add_argument("--spin", action="store_true",
                   help="the simulator and controller spin in lockstep (fastest with two cores per episode)")
    d = sub.add_parser("dataset", parents=[common], help="a data set in shards of scene seeds")
    d.add_argument("--family", choices=["orderly", "random", "isolated", "hierarchy"], required=True)
    d.add_argument("--scenes", type=int, required=True)
    d.add_argument("--views", type=int, default=4)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--test-fraction", type=float, default=0.0)
    d.add_argument("--width", type=int, default=320)
    d.add_argument("--height", type=int, default=240)
    d.add_argument("--shard", type=int, default=25, help="scenes per task")
    d.add_argument("--cpus-per-shard", type=int, default=1, help="Ray CPUs (and render threads) per shard")
    d.add_argument("--out", required=True)
    return p


def main() -> int:
    a = parser().parse_args()
    try:
        import ray
    except ImportError:
        print("ray_experiment: Ray is not installed: run `bash training/setup_venv.sh` and use .venv/bin/python",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        return episodes(a, ray) if a.command == "episodes" else dataset(a, ray)
    except Usage as err:
        print(f"ray_experiment: {err}", file=sys.stderr)
        return 2
    finally:
        if ray.is_initialized():
            ray.shutdown()


if __name__ == "__main__":
    sys.exit(main())
