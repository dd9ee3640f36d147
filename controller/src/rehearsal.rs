//! The hardware-in-the-loop rehearsal (`duqim-controller rehearse`): the
//! controller's own tick, law, limits, watchdog and ruckig motions drive an
//! FCI robot through three scenarios (hold, a multi-joint motion, the
//! gripper), and the figures that matter before touching hardware are
//! measured: tracking error, FCI's command success rate, lost packets.

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use duqim_shared::msg::{
    GripperAction, GripperCommand, JointState, MotionKind, MotionRequest, MotionState,
};
use duqim_shared::panda::{JOINTS, Joints, limits};

use crate::controller::Controller;
use crate::error::{ControllerError, Result};
use crate::fci::{FciCounters, FciLink};
use crate::link::RobotLink;

/// What one scenario measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScenarioReport {
    /// `hold`, `motion` or `gripper`.
    pub scenario: &'static str,
    /// Control cycles run.
    pub cycles: u64,
    /// Largest |q_d − q| over all joints (rad).
    pub max_tracking_rad: f64,
    /// RMS of |q_d − q| over joints and cycles (rad).
    pub rms_tracking_rad: f64,
    /// Lowest and mean FCI `control_command_success_rate`.
    pub min_success_rate: f64,
    /// Mean success rate.
    pub mean_success_rate: f64,
    /// Cycles lost between states (FCI's clock).
    pub lost_packets: u64,
    /// Whether the scenario met its pass criteria.
    pub passed: bool,
    /// What happened, in words.
    pub detail: String,
}

/// Pass criteria on the tracking error (rad): its largest value and its RMS.
#[derive(Debug, Clone, Copy)]
struct Limits {
    max: f64,
    rms: f64,
}

/// Holding still: nothing should move at all.
const HOLD: Limits = Limits {
    max: 0.02,
    rms: 0.02,
};
/// The motion. franka-sim steps its physics on its own thread of a non-RT
/// machine, so the largest error is set by that thread's worst hiccup (0.015 to
/// 0.047 rad over runs on one idle machine, 2026-12-13/15; 0.058 in a CI run)
/// rather than by the law; the RMS (0.004 to 0.015 rad) is the figure of the law. The max limit
/// still catches what a broken law does (a wrong sign or unit diverges past
/// 0.3 rad within a second).
const MOTION: Limits = Limits {
    max: 0.10,
    rms: 0.025,
};
const SUCCESS_RATE_MIN: f64 = 0.95;

/// One desired sample of the motion scenario, for replaying elsewhere.
#[derive(Debug, Clone, Copy)]
struct Sample {
    q_d: Joints,
    dq_d: Joints,
}

struct Run<'a> {
    link: &'a mut FciLink,
    ctl: &'a mut Controller,
    last: Option<JointState>,
    sum_sq: f64,
    n: u64,
    max_err: f64,
    cycles: u64,
    start: FciCounters,
    trajectory: Vec<Sample>,
    record: bool,
}

impl Run<'_> {
    /// One control cycle: state in, tick, torque out, figures.
    fn cycle(&mut self) -> Result<JointState> {
        let s = self
            .link
            .receive_state(Duration::from_millis(10))?
            .ok_or(ControllerError::NoState { ms: 10 })?;
        let cmd = self.ctl.tick(&s);
        self.link.send_torque(&cmd)?;
        let (q_d, dq_d, _) = self.ctl.desired();
        for i in 0..JOINTS {
            let e = (q_d[i] - s.q[i]).abs();
            self.max_err = self.max_err.max(e);
            self.sum_sq += e * e;
        }
        self.n += JOINTS as u64;
        self.cycles += 1;
        if self.record && self.trajectory.len() < self.trajectory.capacity() {
            self.trajectory.push(Sample { q_d, dq_d });
        }
        self.last = Some(s);
        Ok(s)
    }

    fn begin(&mut self) {
        self.sum_sq = 0.0;
        self.n = 0;
        self.max_err = 0.0;
        self.cycles = 0;
        self.start = self.link.counters();
    }

    fn report(
        &self,
        scenario: &'static str,
        limit: Limits,
        mut detail: String,
        ok: bool,
    ) -> ScenarioReport {
        let now = self.link.counters();
        let counted = now.cycles.saturating_sub(self.start.cycles).max(1);
        let mean = (now.success_rate_sum - self.start.success_rate_sum) / counted as f64;
        let rms = (self.sum_sq / self.n.max(1) as f64).sqrt();
        let lost = now.lost - self.start.lost;
        let passed = ok
            && self.max_err <= limit.max
            && rms <= limit.rms
            && mean >= SUCCESS_RATE_MIN
            && self.cycles > 0;
        if self.max_err > limit.max {
            detail.push_str(&format!(
                "; tracking {:.4} rad above {}",
                self.max_err, limit.max
            ));
        }
        if rms > limit.rms {
            detail.push_str(&format!("; RMS tracking {rms:.4} rad above {}", limit.rms));
        }
        if mean < SUCCESS_RATE_MIN {
            detail.push_str(&format!(
                "; success rate {mean:.3} below {SUCCESS_RATE_MIN}"
            ));
        }
        ScenarioReport {
            scenario,
            cycles: self.cycles,
            max_tracking_rad: self.max_err,
            rms_tracking_rad: rms,
            min_success_rate: now.min_success_rate,
            mean_success_rate: mean,
            lost_packets: lost,
            passed,
            detail,
        }
    }

    /// Runs cycles until `done` says so or `max` cycles pass; heartbeats the
    /// running motion `id` (the controller's watchdog wants one a second).
    fn until(
        &mut self,
        max: u64,
        id: Option<&MotionRequest>,
        mut done: impl FnMut(&Controller, &JointState) -> bool,
    ) -> Result<bool> {
        for k in 0..max {
            let s = self.cycle()?;
            if let Some(r) = id
                && k % 200 == 199
            {
                self.ctl.request(r)?;
            }
            if done(self.ctl, &s) {
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// A joint target `offset` away from `from`, kept inside both the Panda's and
/// the FR3's joint limits (the FR3's are tighter on joints 2, 4 and 6).
fn target(from: &Joints, offset: &Joints) -> Joints {
    core::array::from_fn(|i| {
        let lo = limits::Q_MIN[i].max(limits::FR3_Q_MIN[i]) + 0.1;
        let hi = limits::Q_MAX[i].min(limits::FR3_Q_MAX[i]) - 0.1;
        (from[i] + offset[i]).clamp(lo, hi)
    })
}

fn motion(id: u64, q: Joints, scale: f64) -> MotionRequest {
    MotionRequest {
        id,
        kind: MotionKind::JointTarget.code(),
        _pad: 0,
        q_target: q,
        velocity_scale: scale,
        acceleration_scale: scale,
    }
}

/// Runs the scenarios in order: hold for `hold_s`, a multi-joint motion out
/// and back, and (with a gripper) open, grasp, open. Writes the motion's
/// desired trajectory to `trajectory_csv` for the libfranka cross-check.
pub fn rehearse(
    link: &mut FciLink,
    ctl: &mut Controller,
    hold_s: f64,
    with_gripper: bool,
    trajectory_csv: Option<&Path>,
) -> Result<Vec<ScenarioReport>> {
    let mut run = Run {
        link,
        ctl,
        last: None,
        sum_sq: 0.0,
        n: 0,
        max_err: 0.0,
        cycles: 0,
        start: FciCounters::default(),
        trajectory: Vec::with_capacity(60_000),
        record: false,
    };
    let mut out = Vec::new();

    // 1. Hold the start pose.
    run.begin();
    let hold_cycles = (hold_s * 1000.0) as u64;
    run.until(hold_cycles, None, |_, _| false)?;
    let start_q = run.last.map(|s| s.q).unwrap_or_default();
    out.push(run.report(
        "hold",
        HOLD,
        format!("held {hold_s} s at the start pose"),
        true,
    ));

    // 2. A multi-joint ruckig motion out and back at 30 % of the limits.
    run.begin();
    run.record = true;
    let away = target(&start_q, &[0.3, -0.2, 0.25, -0.3, 0.3, 0.3, 0.4]);
    let mut ok = true;
    let mut detail = String::new();
    for (id, q) in [(1, away), (2, start_q)] {
        let r = motion(id, q, 0.3);
        run.ctl.request(&r)?;
        let finished = run.until(20_000, Some(&r), |c, _| {
            let status = c.status();
            status.request_id == id
                && status.state != MotionState::Running.code()
                && status.state != MotionState::Idle.code()
        })?;
        let (state, error) = run.ctl.status().decode()?;
        if !finished || state != MotionState::Finished {
            ok = false;
            detail.push_str(&format!("motion {id} ended {state:?} ({error:?}); "));
        }
    }
    run.until(500, None, |_, _| false)?;
    run.record = false;
    if ok {
        detail.push_str("out to 7 joint offsets of 0.2–0.4 rad and back, finished");
    }
    out.push(run.report("motion", MOTION, detail, ok));
    if let Some(path) = trajectory_csv {
        write_trajectory(path, &start_q, &run.trajectory)?;
    }

    // 3. The gripper: open, grasp, open again, with the arm holding.
    if with_gripper {
        run.begin();
        let mut detail = Vec::new();
        let mut ok = true;
        let steps = [
            GripperCommand::new(1, GripperAction::Move, limits::GRIPPER_MAX_WIDTH, 0.1, 0.0),
            GripperCommand::new(2, GripperAction::Grasp, 0.0, 0.05, 20.0),
            GripperCommand::new(3, GripperAction::Move, limits::GRIPPER_MAX_WIDTH, 0.1, 0.0),
        ];
        for (k, mut c) in steps.into_iter().enumerate() {
            if c.action == GripperAction::Grasp.code() {
                // Any width: the grasp must close on whatever is there.
                c.epsilon_outer = limits::GRIPPER_MAX_WIDTH;
            }
            run.link.gripper(&c)?;
            // Let the gripper thread take it, then wait until it is idle.
            run.until(50, None, |_, _| false)?;
            let idle = run.until(15_000, None, |_, s| s.gripper_busy == 0)?;
            let s = run.last.unwrap_or_else(|| JointState::at_rest(start_q));
            let what = ["open", "grasp", "open"][k];
            detail.push(format!(
                "{what}: width {:.4} m{}",
                s.gripper_width,
                if c.action == GripperAction::Grasp.code() {
                    if s.gripper_grasped != 0 {
                        ", grasped"
                    } else {
                        ", nothing grasped"
                    }
                } else {
                    ""
                }
            ));
            let good = idle
                && match k {
                    1 => s.gripper_grasped != 0,
                    _ => (s.gripper_width - limits::GRIPPER_MAX_WIDTH).abs() < 0.005,
                };
            ok &= good;
        }
        let failures = run.link.counters().gripper_failures;
        if failures > 0 {
            ok = false;
            detail.push(format!("{failures} gripper command(s) or reads failed"));
        }
        out.push(run.report("gripper", HOLD, detail.join(", "), ok));
    }
    Ok(out)
}

fn write_trajectory(path: &Path, start: &Joints, samples: &[Sample]) -> Result<()> {
    let io = |source: std::io::Error| ControllerError::Io {
        path: path.to_owned(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let names: Vec<String> = (1..=JOINTS)
        .map(|i| format!("q_d{i}"))
        .chain((1..=JOINTS).map(|i| format!("dq_d{i}")))
        .collect();
    writeln!(f, "# start: {}", join(start)).map_err(io)?;
    writeln!(f, "{}", names.join(",")).map_err(io)?;
    for s in samples {
        writeln!(f, "{},{}", join(&s.q_d), join(&s.dq_d)).map_err(io)?;
    }
    f.flush().map_err(io)
}

fn join(v: &Joints) -> String {
    v.iter()
        .map(|x| format!("{x:.9}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// The reports as an aligned table.
pub fn table(reports: &[ScenarioReport]) -> String {
    let mut s = String::from(
        "scenario  cycles  max err (rad)  rms err (rad)  success min/mean  lost  result\n",
    );
    for r in reports {
        s.push_str(&format!(
            "{:<8}  {:>6}  {:>13.3e}  {:>13.3e}  {:>7.3}/{:<7.3}  {:>4}  {}: {}\n",
            r.scenario,
            r.cycles,
            r.max_tracking_rad,
            r.rms_tracking_rad,
            r.min_success_rate,
            r.mean_success_rate,
            r.lost_packets,
            if r.passed { "pass" } else { "FAIL" },
            r.detail
        ));
    }
    s
}
