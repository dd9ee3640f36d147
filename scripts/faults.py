#!/usr/bin/env python3
"""The fault suite: each process of a lockstep episode killed (SIGKILL,
SIGTERM) or frozen (SIGSTOP, then SIGCONT a second later) at a fixed point,
with what every process then did.

    python3 scripts/faults.py [--bin-dir target/release] [--table results/faults.md]
                              [--only sim-kill,planner-term,...] [--list]

The four processes run as scripts/launch.sh starts them (lockstep, the planner
holding the simulator's clock, oracle perception with analytic grasps, the
three-object stack of planner/tests/stack.toml), but each is started here so
that its own reaction shows, not the launcher's. The fixed point: the
planner's first grasp has begun ("grasp object" in its log), plus 0.3 s.

Each scenario asserts how every process ends (exit code and, for those that
must notice, within how long), that a stop ends the planner's motion, and
that no iceoryx2 file of the run's own prefix is left once it is over. What
the others must do follows from what they depend on: the controller on the
simulator's states, the simulator (holding its clock) on the planner and on
the controller's torques, the planner on all three; perception on nothing but
frames, so it waits on and is then stopped by the suite.

Every wait has a timeout; the suite signals only the processes it started,
by PID. Exit codes: 0 every scenario as expected, 1 some not (the table says
which), 2 bad usage or missing binaries.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROCESSES = ["duqim-sim", "duqim-controller", "duqim-perception", "duqim-planner"]
SHORT = {"sim": "duqim-sim", "controller": "duqim-controller",
         "perception": "duqim-perception", "planner": "duqim-planner"}
FAULTS = ["kill", "term", "stop"]
#: Realtime scenarios: the controller frozen for 100 ms, five times the 20
#: missed ticks after which the robot brakes (a communication reflex); the
#: planner must wait the reflex out and go on.
REALTIME = ["controller-stop-realtime", "planner-kill-realtime", "sim-kill-realtime"]
RT_FREEZE = 0.1
READY_TIMEOUT = 60.0
FIXED_POINT_TIMEOUT = 90.0
#: How long a process that must notice a fault may take (s): the planner
#: reads the node registry after a 2 s wait, once a second; the controller
#: and the simulator ask it when states or torques stop coming.
NOTICE_WITHIN = 8.0
#: The planner needs perception only for its next frame: it finishes the grasp
#: and the carry under way (a safe place to stop), then notices.
NOTICE_PERCEPTION_WITHIN = 45.0
#: A frozen process stays stopped this long (s).
FREEZE = 1.0
#: After SIGCONT the episode must make progress within this long (s).
PROGRESS_WITHIN = 30.0
#: A stopped process must be gone this long after SIGTERM (s).
TEARDOWN_WITHIN = 2.0
#: The controller's peer watch must have held the arm this long after the
#: planner or the simulator went (ms). The target is 3 ms (the table shows
#: each figure); the suite's bound only catches a fallback to the heartbeat
#: (1 s) or the state timeout, without depending on this machine's load.
BRAKE_WITHIN_MS = 100.0
#: The controller's line for a peer gone (controller/src/node.rs, `Note::log`).
GONE = re.compile(r"peer: (\S+) \(pid (\d+)\) is gone at monotonic ([\d.]+) s.*? "
                  r"at monotonic ([\d.]+) s")


def fail(msg: str, code: int = 2) -> None:
    print(f"faults: {msg}", file=sys.stderr)
    sys.exit(code)


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log: Path
    #: (exit code, seconds after the fault) once it ended on its own.
    ended: tuple[int, float] | None = None
    #: How the suite stopped it, if it had to.
    stopped_by_suite: str | None = None

    def alive(self) -> bool:
        return self.popen.poll() is None

    def text(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""


@dataclass
class Outcome:
    name: str
    victim: str
    fault: str
    procs: dict[str, dict] = field(default_factory=dict)
    continued: bool | None = None
    planner_stopped_motion: bool | None = None
    teardown_s: float = 0.0
    leftovers: list[str] = field(default_factory=list)
    #: Realtime: the simulator's count of communication reflexes.
    reflexes: int | None = None
    #: The planner or the simulator killed or stopped: ms from the signal to
    #: the controller's peer watch seeing it go, and to the arm held.
    seen_ms: float | None = None
    brake_ms: float | None = None
    problems: list[str] = field(default_factory=list)


def leftovers(prefix: str) -> list[str]:
    """The iceoryx2 files that name the system under `prefix` (as
    duqim_shared::services::leftovers reads them: services' static configs
    naming the service, nodes whose details name `process@prefix`)."""
    root = Path("/tmp/iceoryx2")
    out = []
    for f in sorted((root / "services").glob("*.service")):
        try:
            text = f.read_text(errors="replace")
        except OSError:
            continue
        if any(line.startswith(f'service_name = "{prefix}') for line in text.splitlines()):
            out.append(str(f))
    for d in sorted((root / "nodes").glob("*")):
        if not d.is_dir():
            continue
        try:
            details = (d / "iox2_node.details").read_text(errors="replace")
        except OSError:
            continue
        if any(line.startswith("name = ") and line.rstrip().rstrip('"').endswith(f"@{prefix}")
               for line in details.splitlines()):
            out.append(str(d))
    return out


class Scenario:
    def __init__(self, victim: str, fault: str, bin_dir: Path, work: Path, realtime: bool = False):
        self.victim = victim
        self.fault = fault
        self.realtime = realtime
        self.name = f"{victim}-{fault}" + ("-realtime" if realtime else "")
        self.bin_dir = bin_dir
        self.prefix = f"faults-{os.getpid()}-{self.name}/"
        self.dir = work / self.name
        self.dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, Proc] = {}

    def start(self, name: str, args: list[str]) -> Proc:
        log = self.dir / f"{name}.log"
        with open(log, "wb") as out:
            p = subprocess.Popen([str(self.bin_dir / name), *args], stdout=out,
                                 stderr=subprocess.STDOUT, cwd=ROOT)
        proc = Proc(name, p, log)
        self.procs[name] = proc
        return proc

    def wait_log(self, proc: Proc, pattern: str, timeout: float) -> bool:
        t = time.monotonic()
        while time.monotonic() - t < timeout:
            if pattern in proc.text():
                return True
            if not proc.alive():
                return False
            time.sleep(0.02)
        return False

    def run(self) -> Outcome:
        o = Outcome(self.name, SHORT[self.victim], self.fault)
        try:
            self._run(o)
        finally:
            self._teardown(o)
        o.leftovers = leftovers(self.prefix)
        if o.leftovers:
            o.problems.append(f"{len(o.leftovers)} iceoryx2 files of the run's prefix left")
        return o

    def _run(self, o: Outcome) -> None:
        p = self.prefix
        clock = ["--realtime"] if self.realtime else ["--planner-clock"]
        sim = self.start("duqim-sim", ["run", "--scene", "planner/tests/stack.toml", *clock,
                                       "--camera-period", "0", "--prefix", p])
        if not self.wait_log(sim, "ready", READY_TIMEOUT):
            o.problems.append("duqim-sim never ready")
            return
        lockstep = [] if self.realtime else ["--lockstep"]
        ctl = self.start("duqim-controller", ["run", "--robot", "sim", *lockstep, "--prefix", p])
        if not self.wait_log(ctl, "ready", READY_TIMEOUT):
            o.problems.append("duqim-controller never ready")
            return
        perc = self.start("duqim-perception", ["run", "--backend", "oracle", "--oracle-miss", "0",
                                               "--oracle-jitter", "0", "--oracle-flip", "0",
                                               "--oracle-blur", "0", "--grasps", "analytic",
                                               "--prefix", p])
        if not self.wait_log(perc, "ready", READY_TIMEOUT):
            o.problems.append("duqim-perception never ready")
            return
        held = [] if self.realtime else ["--planner-clock"]
        planner = self.start("duqim-planner", ["run", "--policy", "duqim", "--prefix", p,
                                               *held, "--timeout", "20",
                                               "--max-actions", "12",
                                               "--json", str(self.dir / "episode.json")])
        if not self.wait_log(planner, "grasp object", FIXED_POINT_TIMEOUT):
            o.problems.append("the planner's first grasp never began")
            return
        time.sleep(0.3)
        victim = self.procs[SHORT[self.victim]]
        grasps_before = planner.text().count("grasp object")
        # CLOCK_MONOTONIC, as the controller stamps its log.
        self.fault_ns = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        t0 = time.monotonic()
        if self.fault == "kill":
            victim.popen.send_signal(signal.SIGKILL)
        elif self.fault == "term":
            victim.popen.send_signal(signal.SIGTERM)
        else:
            victim.popen.send_signal(signal.SIGSTOP)
            time.sleep(RT_FREEZE if self.realtime else FREEZE)
            victim.popen.send_signal(signal.SIGCONT)
        # Watch: who ends, when; for a freeze, whether the episode goes on.
        window = PROGRESS_WITHIN if self.fault == "stop" else self.notice_within() + 4.0
        while time.monotonic() - t0 < window:
            for proc in self.procs.values():
                if proc.ended is None and not proc.alive():
                    proc.ended = (proc.popen.returncode, time.monotonic() - t0)
            if self.fault == "stop":
                if planner.text().count("grasp object") > grasps_before or not planner.alive():
                    break
            elif all(not self._must_end(n) or self.procs[n].ended for n in self.procs) \
                    and (not self._brakes() or self._brake_line() is not None
                         or not ctl.alive()):
                break
            time.sleep(0.02)
        for proc in self.procs.values():
            if proc.ended is None and not proc.alive():
                proc.ended = (proc.popen.returncode, time.monotonic() - t0)
        if self.fault == "stop":
            o.continued = planner.text().count("grasp object") > grasps_before or (
                planner.ended is not None and planner.ended[0] == 0)

    def notice_within(self) -> float:
        return NOTICE_PERCEPTION_WITHIN if self.victim == "perception" else NOTICE_WITHIN

    def _must_end(self, name: str) -> bool:
        """Whether `name` must end by itself after the fault (see the module doc)."""
        return name in self.expected() and self.expected()[name][0] is not None

    def expected(self) -> dict[str, tuple[int | None, str]]:
        """Per process: the exit code it must end with by itself (None: it
        must keep running until the suite stops it), and why."""
        v, f = SHORT[self.victim], self.fault
        keep = (None, "does not depend on it: keeps running")
        if f == "stop":
            return {n: (None, "waits, then goes on") for n in PROCESSES}
        own = {"kill": -9, "term": 130 if v == "duqim-planner" else 0}[f]
        e = {v: (own, "the fault")}
        if v == "duqim-sim":
            e["duqim-controller"] = (3, "its state source is gone")
            e["duqim-planner"] = (3, "names duqim-sim")
            e["duqim-perception"] = keep
        elif v == "duqim-controller":
            e["duqim-sim"] = (3, "no torques: names duqim-controller")
            e["duqim-planner"] = (3, "names the process gone")
            e["duqim-perception"] = keep
        elif v == "duqim-perception":
            e["duqim-planner"] = (3, "names duqim-perception at its next frame")
            e["duqim-sim"] = keep
            e["duqim-controller"] = keep
        elif self.realtime:  # the planner, on the wall clock
            e["duqim-sim"] = keep
            e["duqim-controller"] = (None, "holds the arm: its command source is gone")
            e["duqim-perception"] = keep
        else:  # the planner
            if f == "kill":
                e["duqim-sim"] = (3, "holding its clock: names the dead planner")
                e["duqim-controller"] = (3, "its state source is gone")
            else:
                e["duqim-sim"] = (None, "holds, as a planner that stopped left it")
                e["duqim-controller"] = keep
            e["duqim-perception"] = keep
        return e

    def _teardown(self, o: Outcome) -> None:
        # What runs still: the planner first (a stop must end motion while
        # the controller runs), then the rest, SIGTERM; SIGKILL after 5 s.
        running = [p for p in self.procs.values() if p.alive()]
        for p in running:
            try:
                p.popen.send_signal(signal.SIGCONT)
            except ProcessLookupError:
                pass
        order = sorted(running, key=lambda p: p.name != "duqim-planner")
        t = time.monotonic()
        for p in order:
            p.popen.send_signal(signal.SIGTERM)
            p.stopped_by_suite = "SIGTERM"
        while any(p.alive() for p in order) and time.monotonic() - t < 5.0:
            time.sleep(0.02)
        o.teardown_s = time.monotonic() - t if order else 0.0
        for p in order:
            if p.alive():
                self._stack(p)
                p.popen.kill()
                p.stopped_by_suite = "SIGKILL (SIGTERM ignored for 5 s)"
            p.popen.wait()
        self._judge(o, order)

    def _brakes(self) -> bool:
        """Whether the controller must hold the arm for this fault: its
        command source (the planner) or state source (the simulator) went."""
        return self.victim in ("planner", "sim") and self.fault != "stop" \
            and "duqim-controller" in self.procs and hasattr(self, "fault_ns")

    def _brake_line(self) -> re.Match | None:
        """The controller's line saying the victim went and the arm held."""
        pid = self.procs[SHORT[self.victim]].popen.pid
        for m in GONE.finditer(self.procs["duqim-controller"].text()):
            if m.group(1) == SHORT[self.victim] and int(m.group(2)) == pid:
                return m
        return None

    def _brake(self, o: Outcome) -> None:
        """When the controller held the arm after the planner or the
        simulator went, from its own log line (stamped CLOCK_MONOTONIC)."""
        if not self._brakes():
            return
        m = self._brake_line()
        if m is not None:
            o.seen_ms = (float(m.group(3)) * 1e9 - self.fault_ns) * 1e-6
            o.brake_ms = (float(m.group(4)) * 1e9 - self.fault_ns) * 1e-6
        if o.brake_ms is None:
            o.problems.append(f"the controller never said it held the arm after {SHORT[self.victim]} went")
        elif o.brake_ms > BRAKE_WITHIN_MS:
            o.problems.append(f"the controller held the arm {o.brake_ms:.1f} ms after the fault")

    def _stack(self, p: Proc) -> None:
        """Where a process that ignores SIGTERM is stuck: every thread's stack
        (gdb, when installed) into `<name>.stack` beside its log."""
        try:
            out = subprocess.run(["gdb", "-p", str(p.popen.pid), "-batch", "-ex",
                                  "thread apply all bt 30"], capture_output=True, text=True,
                                 timeout=60).stdout
        except (OSError, subprocess.TimeoutExpired):
            return
        (self.dir / f"{p.name}.stack").write_text(out)
        print(f"faults: {p.name} ignored SIGTERM; its stacks: {self.dir / (p.name + '.stack')}",
              file=sys.stderr)

    def _judge(self, o: Outcome, stopped: list[Proc]) -> None:
        expected = self.expected() if self.procs.keys() == set(PROCESSES) else {}
        for name, proc in self.procs.items():
            code = proc.popen.returncode
            row = {"exit": code, "after_s": round(proc.ended[1], 2) if proc.ended else None,
                   "stopped_by_suite": proc.stopped_by_suite,
                   "last_line": (proc.text().strip().splitlines() or [""])[-1][-160:]}
            o.procs[name] = row
            if name not in expected:
                continue
            want, why = expected[name]
            row["expected"] = why
            if want is None:
                if proc.ended is not None and not (self.fault == "stop" and name == "duqim-planner"
                                                   and proc.ended[0] == 0):
                    o.problems.append(f"{name} ended by itself (exit {proc.ended[0]}); expected: {why}")
                elif proc.stopped_by_suite and proc.stopped_by_suite != "SIGTERM":
                    o.problems.append(f"{name} ignored SIGTERM")
                elif proc.stopped_by_suite and code not in (0, 130):
                    o.problems.append(f"{name} exited {code} on the suite's SIGTERM")
            else:
                if proc.ended is None:
                    o.problems.append(f"{name} did not end by itself within {self.notice_within() + 4:.0f} s; "
                                      f"expected exit {want}: {why}")
                elif proc.ended[0] != want:
                    o.problems.append(f"{name} exited {proc.ended[0]}; expected {want}: {why}")
                elif name != o.victim and proc.ended[1] > self.notice_within():
                    o.problems.append(f"{name} took {proc.ended[1]:.1f} s to notice")
                elif name == o.victim and self.fault == "term" and proc.ended[1] > TEARDOWN_WITHIN:
                    o.problems.append(f"{name} took {proc.ended[1]:.1f} s to stop on SIGTERM")
        planner = self.procs.get("duqim-planner")
        if planner is not None:
            text = planner.text()
            if self.victim == "planner" and self.fault == "term":
                after = text.split("stopped by a signal", 1)
                o.planner_stopped_motion = len(after) == 2 and "grasp object" not in after[1]
                if not o.planner_stopped_motion:
                    o.problems.append("the planner went on after SIGTERM")
            named = {"sim": "duqim-sim", "controller": "duqim-", "perception": "duqim-perception"}
            if self.fault in ("kill", "term") and self.victim in named and planner.ended \
                    and named[self.victim] not in text.strip().splitlines()[-1]:
                o.problems.append(f"the planner's last line does not name {named[self.victim]}")
        self._brake(o)
        if self.realtime and self.fault == "stop":
            sim_log = self.procs["duqim-sim"].text()
            m = re.search(r"communication errors (\d+)", sim_log)
            o.reflexes = int(m.group(1)) if m else None
            if not o.reflexes:
                o.problems.append("the freeze caused no communication reflex: nothing was tested")
        if self.fault == "stop" and not o.continued:
            o.problems.append(f"the episode made no progress within {PROGRESS_WITHIN:.0f} s of SIGCONT")
        if o.teardown_s > TEARDOWN_WITHIN:
            o.problems.append(f"teardown took {o.teardown_s:.1f} s")


def table(outcomes: list[Outcome], bin_dir: Path) -> str:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "unknown"
    host = os.uname().nodename
    lines = [
        "# Faults: what each process does when another is killed or frozen",
        "",
        f"Commit {commit}, {time.strftime('%Y-%m-%d')}, host `{host}` ({os.cpu_count()} cores), "
        f"binaries `{bin_dir.relative_to(ROOT) if bin_dir.is_relative_to(ROOT) else bin_dir}`. "
        "Regenerate: `python3 scripts/faults.py --bin-dir target/release --table results/faults.md` "
        "(after `cargo build --release --locked -p duqim-sim -p duqim-controller -p duqim-perception "
        "-p duqim-planner`).",
        "",
        "A lockstep episode of the stack scene (`planner/tests/stack.toml`; planner-held clock, oracle "
        "perception, analytic grasps); the fault at the planner's first grasp + 0.3 s. `kill` is "
        "SIGKILL, `term` SIGTERM, `stop` SIGSTOP then SIGCONT 1 s later. Each cell: exit code and "
        "seconds after the fault for a process that ended by itself; `running` for one that "
        "kept running until the suite sent SIGTERM (then its exit code). Teardown: the suite's "
        "SIGTERM to every process still running until the last is gone. Files: iceoryx2 files of "
        "the run's prefix left at the end. Arm held: for the planner (the controller's command source) "
        "or the simulator (its state source) killed or stopped, ms from the signal to the controller "
        "holding the arm, and in brackets from the process's end (its pidfd readable: the "
        "controller's peer watch) to the hold, the target being 3 ms; both from the controller's "
        "log line, stamped with CLOCK_MONOTONIC like the suite's signal. A SIGTERM ends a process "
        "only once it has stopped cleanly, so its first figure includes that.",
        "",
        "| fault | " + " | ".join(p.removeprefix("duqim-") for p in PROCESSES)
        + " | episode went on | arm held (ms) | teardown (s) | files left | as expected |",
        "|---|" + "---|" * (len(PROCESSES) + 5),
    ]
    for o in outcomes:
        cells = []
        for p in PROCESSES:
            r = o.procs.get(p)
            if r is None:
                cells.append("–")
            elif r["after_s"] is not None:
                code = "SIGKILL" if r["exit"] == -9 else r["exit"]
                cells.append(f"{code} at {r['after_s']:.2f} s")
            elif r["stopped_by_suite"] is None:
                cells.append(f"{r['exit']} before the fault")
            else:
                cells.append(f"running → {r['exit']}" + ("" if r["stopped_by_suite"] == "SIGTERM"
                                                          else " (SIGKILL)"))
        went_on = "–" if o.continued is None else ("yes" if o.continued else "**no**")
        held = "–" if o.brake_ms is None else f"{o.brake_ms:.2f} ({o.brake_ms - o.seen_ms:.2f})"
        ok = "yes" if not o.problems else "**no**: " + "; ".join(o.problems)
        lines.append(f"| {o.name} | " + " | ".join(cells)
                     + f" | {went_on} | {held} | {o.teardown_s:.2f} | {len(o.leftovers)} | {ok} |")
    if any(o.name.endswith("-realtime") for o in outcomes):
        lines += ["", "The `-realtime` rows run the four processes on the wall clock (`--all` only, not in the "
                  "test command): the controller frozen 100 ms (a communication reflex: the robot brakes, "
                  "then the episode must go on), and the planner or the simulator killed while the "
                  "arm moves on the wall clock. They depend on the machine keeping 1 kHz beside "
                  "perception, and its `as expected` column says what went wrong when it did not."]
    lines += ["", "What each process said last (its log's last line):", ""]
    for o in outcomes:
        lines.append(f"- **{o.name}**: " + "; ".join(
            f"{p.removeprefix('duqim-')}: `{o.procs[p]['last_line'].replace('`', '')}`"
            for p in PROCESSES if p in o.procs and p != o.victim
            and (o.procs[p]["after_s"] is not None or o.procs[p]["stopped_by_suite"] is None)))
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin-dir", default="target/release", help="folder with the four binaries")
    ap.add_argument("--table", help="write the fault table (Markdown) here")
    ap.add_argument("--json", help="write the outcomes (JSON) here")
    ap.add_argument("--only", help="comma-separated scenarios, e.g. sim-kill,planner-term")
    ap.add_argument("--all", action="store_true",
                    help="the lockstep scenarios and the realtime ones (these depend on the "
                         "machine keeping 1 kHz beside perception: not in the test command)")
    ap.add_argument("--list", action="store_true", help="list the scenarios and exit")
    ap.add_argument("--keep", help="keep every process's log here (default: removed)")
    a = ap.parse_args()
    lockstep = [f"{v}-{f}" for v in SHORT for f in FAULTS]
    names = lockstep + REALTIME
    if a.list:
        print("\n".join(names))
        return 0
    chosen = (names if a.all else lockstep) if not a.only else [
        n.strip() for n in a.only.split(",") if n.strip()]
    unknown = [n for n in chosen if n not in names]
    if unknown:
        fail(f"unknown scenario(s) {', '.join(unknown)}; --list shows them")
    bin_dir = (ROOT / a.bin_dir).resolve() if not Path(a.bin_dir).is_absolute() else Path(a.bin_dir)
    missing = [p for p in PROCESSES if not os.access(bin_dir / p, os.X_OK)]
    if missing:
        fail(f"{', '.join(missing)} missing in {bin_dir}: build them (cargo build --release --locked "
             "-p duqim-sim -p duqim-controller -p duqim-perception -p duqim-planner) or give --bin-dir")
    outcomes = []
    with tempfile.TemporaryDirectory(prefix="duqim-faults-") as tmp:
        work = a.keep or tmp
        for n in chosen:
            realtime = n.endswith("-realtime")
            victim, fault = n.removesuffix("-realtime").rsplit("-", 1)
            t = time.monotonic()
            o = Scenario(victim, fault, bin_dir, Path(work), realtime).run()
            outcomes.append(o)
            status = "ok" if not o.problems else "NOT AS EXPECTED: " + "; ".join(o.problems)
            print(f"faults: {n:18s} {time.monotonic() - t:5.1f} s  {status}", file=sys.stderr, flush=True)
            if o.problems:
                for name, r in o.procs.items():
                    print(f"faults:   {name}: {r}", file=sys.stderr)
    if a.table:
        Path(a.table).write_text(table(outcomes, bin_dir))
    if a.json:
        Path(a.json).write_text(json.dumps([o.__dict__ for o in outcomes], indent=1))
    bad = [o.name for o in outcomes if o.problems]
    print(f"faults: {len(outcomes) - len(bad)} of {len(outcomes)} scenarios as expected"
          + (f"; not: {', '.join(bad)}" if bad else ""), file=sys.stderr)
    # The test command's closing line adds this up with cargo's counts.
    print(f"faults: {len(outcomes) - len(bad)} passed, {len(bad)} failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
