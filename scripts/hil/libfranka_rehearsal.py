"""The cross-check: the official libfranka (PyPI pylibfranka) runs the same hold
and the same motion against the same FCI server as duqim-controller's rehearsal.

Same joint impedance gains (Franka's joint_impedance_control example), same
torque saturation and rate limit (90 % of 1000 Nm/s), gravity left to the
robot. The motion replays the desired trajectory duqim-controller wrote
(`rehearse --trajectory`), so both clients track the same reference. Unlike
duqim-controller, no inertia feed-forward (libfranka's model library is not
served offline).

Usage: python libfranka_rehearsal.py ADDRESS TRAJECTORY.csv REPORT.json [HOLD_SECONDS]
"""

import json
import math
import os
import sys

import pylibfranka as franka

K = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
D = [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]
TAU_MAX = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
STEP = 0.9 * 1000.0 * 1e-3  # N m per 1 ms cycle
# The same pass criteria as duqim-controller's rehearsal (controller/src/rehearsal.rs):
# (largest error, RMS error) in rad. On the motion the largest error is set by
# franka-sim's physics thread's worst hiccup on a non-RT machine, the RMS by the
# law; the max limit still catches a diverging client.
HOLD_LIMIT, MOTION_LIMIT, SUCCESS_MIN = (0.02, 0.02), (0.10, 0.025), 0.95


def load(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or line.startswith("q_d"):
                continue
            v = [float(x) for x in line.split(",")]
            rows.append((v[:7], v[7:14]))
    if not rows:
        raise SystemExit(f"{path}: no trajectory rows")
    return rows


class Run:
    def __init__(self, control):
        self.control = control
        self.last = None
        self.tau = None

    def read(self):
        state, period = self.control.readOnce()
        return state, round(period.to_sec() * 1000.0)

    def write(self, state, q_d, dq_d):
        if self.tau is None:
            self.tau = list(state.tau_J_d)
        tau = []
        for i in range(7):
            t = K[i] * (q_d[i] - state.q[i]) + D[i] * (dq_d[i] - state.dq[i])
            t = max(-TAU_MAX[i], min(TAU_MAX[i], t))
            t = max(self.tau[i] - STEP, min(self.tau[i] + STEP, t))
            tau.append(t)
        self.tau = tau
        self.control.writeOnce(franka.Torques(tau))
        self.last = state


def scenario(run, name, refs, limit):
    """Tracks refs, indexed by the robot's clock as libfranka's own examples do
    (a skipped cycle skips a reference sample instead of lagging behind it)."""
    err_max, sum_sq, n, lost, rates, cycles, k = 0.0, 0.0, 0, 0, [], 0, 0
    while True:
        # Every state read is answered by one command, as FCI requires.
        state, ms = run.read()
        if cycles > 0:
            lost += max(0, ms - 1)
            rates.append(state.control_command_success_rate)
            k = min(len(refs) - 1, k + max(1, ms))
        q_d, dq_d = refs[k]
        run.write(state, q_d, dq_d)
        cycles += 1
        for i in range(7):
            e = abs(q_d[i] - state.q[i])
            err_max = max(err_max, e)
            sum_sq += e * e
            n += 1
        if k == len(refs) - 1:
            break
    mean = sum(rates) / max(1, len(rates))
    rms = math.sqrt(sum_sq / max(1, n))
    return {
        "scenario": name,
        "cycles": cycles,
        "max_tracking_rad": err_max,
        "rms_tracking_rad": rms,
        "min_success_rate": min(rates, default=0.0),
        "mean_success_rate": mean,
        "lost_packets": lost,
        "passed": err_max <= limit[0] and rms <= limit[1] and mean >= SUCCESS_MIN,
        "detail": "pylibfranka " + franka.__version__ if hasattr(franka, "__version__") else "pylibfranka",
    }


def main():
    if len(sys.argv) not in (4, 5):
        raise SystemExit(__doc__)
    address, trajectory, out = sys.argv[1:4]
    hold_s = float(sys.argv[4]) if len(sys.argv) == 5 else 10.0
    refs = load(trajectory)
    # The same scheduling as duqim-controller's `rehearse --rt`: SCHED_FIFO 80
    # for the control loop, where allowed. libfranka's kEnforce would ask for
    # it too but also demands a PREEMPT_RT kernel, which this machine lacks.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
    except OSError as e:
        print(f"libfranka_rehearsal: SCHED_FIFO 80 refused ({e}); running best-effort", file=sys.stderr)
    robot = franka.Robot(address, franka.RealtimeConfig.kIgnore)
    state = robot.read_once()
    if state.robot_mode == franka.RobotMode.Reflex:
        # A second try after a disturbed first one: clear the reflex as an
        # operator would, then start from where the robot stands.
        robot.automatic_error_recovery()
        state = robot.read_once()
    if state.robot_mode != franka.RobotMode.Idle:
        raise SystemExit(f"robot not idle ({state.robot_mode}); refusing to start")
    control = robot.start_torque_control()
    run = Run(control)
    hold = [(list(state.q), [0.0] * 7)] * int(hold_s * 1000)
    reports = [scenario(run, "hold", hold, HOLD_LIMIT)]
    # The recorded motion starts where duqim-controller held; ease from here
    # to its start over 1 s first (both are the same pose to within its error).
    here = list(run.last.q)
    start = refs[0][0]
    ease = []
    for k in range(1000):
        a = 0.5 - 0.5 * math.cos(math.pi * k / 999)
        ease.append(([h + a * (s - h) for h, s in zip(here, start)], [0.0] * 7))
    scenario(run, "ease", ease, MOTION_LIMIT)
    reports.append(scenario(run, "motion", refs, MOTION_LIMIT))
    final = franka.Torques(run.tau)
    final.motion_finished = True
    control.writeOnce(final)
    with open(out, "w") as f:
        json.dump(reports, f, indent=2)
    for r in reports:
        print(f"libfranka {r['scenario']}: max {r['max_tracking_rad']:.5f} rad, "
              f"success {r['mean_success_rate']:.3f}, lost {r['lost_packets']}, "
              f"{'pass' if r['passed'] else 'FAIL'}")
    if not all(r["passed"] for r in reports):
        sys.exit(1)


if __name__ == "__main__":
    main()
