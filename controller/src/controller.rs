//! The 1 kHz tick: state in, torque out, with safety like the robot's own.
//!
//! [`Controller::tick`] performs no heap allocation, no locking, no blocking
//! I/O and no logging (a test counts allocations). Motion requests are taken
//! outside the tick by [`Controller::request`], which plans on the worker.

use duqim_shared::msg::{
    JointState, MotionError, MotionKind, MotionRequest, MotionState, MotionStatus, RobotMode,
    TorqueCommand,
};
use duqim_shared::panda::{JOINTS, Joints, PandaModel, limits};

use crate::error::{ControllerError, Result};
use crate::law::{Gains, Gravity, TorqueShaper, impedance};
use crate::trajectory::{Desired, PlanOutcome, PlanRequest, Planner, Segment, SegmentKind};

/// Guard trips the controller keeps until they are taken.
pub const GUARD_EVENTS: usize = 16;

/// A guard that stopped motion: when, why, which request and joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardEvent {
    /// The controller's tick when it tripped.
    pub tick: u64,
    /// The cause, as the motion status reports it.
    pub error: MotionError,
    /// The motion request it stopped (0: none was running).
    pub request: u64,
    /// The joint that tripped it (tracking error, limits), if one did.
    pub joint: Option<u8>,
    /// That joint's position when it tripped (rad; NaN without a joint).
    pub q: f64,
    /// The input whose source disappeared, when that is what tripped it.
    pub lost: Option<Source>,
    /// `CLOCK_MONOTONIC` (ns) when the process loop took the event; 0 until
    /// then (the tick itself reads no clock).
    pub at_ns: u64,
}

/// An input of the controller that a process provides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Motion requests and their heartbeats: the planner.
    Commands,
    /// Joint states: the simulator (a real robot's link reports itself).
    States,
}

impl core::fmt::Display for Source {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Commands => "the command source",
            Self::States => "the state source",
        })
    }
}

impl core::fmt::Display for GuardEvent {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{:?} at tick {} (request {}",
            self.error, self.tick, self.request
        )?;
        if let Some(j) = self.joint {
            write!(f, ", joint {} at {:.4} rad", j + 1, self.q)?;
        }
        if let Some(source) = self.lost {
            write!(f, ", {source} is gone")?;
        }
        if self.at_ns != 0 {
            write!(f, ", monotonic {:.6} s", self.at_ns as f64 * 1e-9)?;
        }
        write!(f, ")")
    }
}

/// Near a position limit, how far beyond the measured position a desired one
/// must lie to count as motion outward (rad): above the tracking noise of a
/// joint held still, well inside the guard's margin.
const OUTWARD_TOLERANCE: f64 = 1e-3;

/// Safety and timing settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Largest |q_d − q| before a collision is assumed and motion stops (rad).
    pub tracking_error_max: f64,
    /// Stop when a joint comes this close to a position limit (rad).
    pub position_margin: f64,
    /// Stop when a joint exceeds this share of its velocity limit.
    pub velocity_factor: f64,
    /// Ticks without a fresh state before the watchdog holds (on `stale_tick`).
    pub state_timeout_ticks: u32,
    /// Ticks without a planner heartbeat while moving before the watchdog stops.
    pub planner_timeout_ticks: u64,
    /// Ticks between the plan request and the new segment taking over.
    pub plan_lead_ticks: u64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            tracking_error_max: 0.15,
            position_margin: 0.005,
            velocity_factor: 1.05,
            state_timeout_ticks: 20,
            planner_timeout_ticks: 1_000,
            plan_lead_ticks: 5,
        }
    }
}

/// The controller.
pub struct Controller {
    /// Guard trips not yet taken by [`Controller::take_event`] (fixed
    /// capacity: the tick never allocates; the oldest are dropped and counted).
    events: heapless::Deque<GuardEvent, GUARD_EVENTS>,
    dropped_events: u64,
    model: PandaModel,
    gains: Gains,
    gravity: Gravity,
    safety: SafetyConfig,
    planner: Planner,
    shaper: Option<TorqueShaper>,
    active: Option<Box<Segment>>,
    pending: Option<Box<Segment>>,
    hold: Joints,
    tick: u64,
    last_state: Option<JointState>,
    stale: u32,
    last_heartbeat: u64,
    status: MotionStatus,
    status_changed: bool,
    /// Requests superseded while their plan was computed.
    latest_request: u64,
    /// A plan asked of the worker and not back yet: its first tick.
    awaiting: Option<u64>,
    watchdog_ticks: u64,
}

impl Controller {
    /// A controller holding wherever the first state finds the arm.
    pub fn new(model: PandaModel, gains: Gains, safety: SafetyConfig) -> Self {
        Self {
            events: heapless::Deque::new(),
            dropped_events: 0,
            model,
            gains,
            gravity: Gravity::Controller,
            safety,
            planner: Planner::start(),
            shaper: None,
            active: None,
            pending: None,
            hold: [0.0; JOINTS],
            tick: 0,
            last_state: None,
            stale: 0,
            last_heartbeat: 0,
            status: MotionStatus {
                request_id: 0,
                state: MotionState::Idle.code(),
                error: MotionError::None.code(),
                stamp_ns: 0,
                remaining_s: 0.0,
                q: [0.0; JOINTS],
            },
            status_changed: true,
            latest_request: 0,
            awaiting: None,
            watchdog_ticks: 0,
        }
    }

    /// Who cancels gravity (the robot, on FCI); the controller by default.
    pub fn with_gravity(mut self, gravity: Gravity) -> Self {
        self.gravity = gravity;
        self
    }

    fn set_status(&mut self, id: u64, state: MotionState, error: MotionError) {
        self.status.request_id = id;
        self.status.state = state.code();
        self.status.error = error.code();
        self.status_changed = true;
    }

    /// The latest status, and whether it changed since the last call.
    pub fn take_status(&mut self) -> (MotionStatus, bool) {
        let changed = self.status_changed;
        self.status_changed = false;
        (self.status, changed)
    }

    /// The latest status, without marking it taken.
    pub fn status(&self) -> &MotionStatus {
        &self.status
    }

    /// Ticks the watchdog has held the arm.
    pub fn watchdog_ticks(&self) -> u64 {
        self.watchdog_ticks
    }

    /// The desired state now (for planning continuity and tests).
    pub fn desired(&self) -> Desired {
        match &self.active {
            Some(seg) => seg.at(self.tick).0,
            None => (self.hold, [0.0; JOINTS], [0.0; JOINTS]),
        }
    }

    /// Takes a motion request (outside the tick). A request with the id of
    /// the running motion is a heartbeat; a new id replans from the desired
    /// state, so motions can be retargeted in flight.
    pub fn request(&mut self, r: &MotionRequest) -> Result<()> {
        let kind = r.validate().map_err(|e| {
            let code = match e {
                duqim_shared::Error::OutOfRange { what, .. } if what.contains("position") => {
                    MotionError::TargetOutOfLimits
                }
                _ => MotionError::InvalidRequest,
            };
            self.set_status(r.id, MotionState::Failed, code);
            ControllerError::Refused {
                id: r.id,
                code,
                reason: e.to_string(),
            }
        })?;
        self.last_heartbeat = self.tick;
        if r.id == self.latest_request && kind == MotionKind::JointTarget {
            return Ok(()); // heartbeat
        }
        // Only a robot that is ready (idle, or already moving under us) may move.
        if let Some(mode) = self
            .last_state
            .map(|s| s.mode())
            .filter(|m| !matches!(m, Ok(RobotMode::Idle | RobotMode::Move)))
        {
            self.set_status(r.id, MotionState::Failed, MotionError::RobotNotReady);
            return Err(ControllerError::Refused {
                id: r.id,
                code: MotionError::RobotNotReady,
                reason: match mode {
                    Ok(RobotMode::Reflex) => {
                        "the robot is in reflex mode; recover it before moving".into()
                    }
                    Ok(RobotMode::UserStopped) => "the user stop is pressed; release it".into(),
                    Ok(m) => format!("the robot is not ready ({m:?})"),
                    Err(e) => format!("the robot reports an unknown mode: {e}"),
                },
            });
        }
        self.latest_request = r.id;
        let start_tick = self.tick + self.safety.plan_lead_ticks;
        let start = match &self.active {
            Some(seg) => seg.at(start_tick).0,
            None => (self.hold, [0.0; JOINTS], [0.0; JOINTS]),
        };
        let plan = PlanRequest {
            id: r.id,
            kind: if kind == MotionKind::Stop {
                SegmentKind::Stop
            } else {
                SegmentKind::Move
            },
            start_tick,
            start,
            target: r.q_target,
            velocity_scale: r.velocity_scale,
            acceleration_scale: r.acceleration_scale,
        };
        self.awaiting = Some(start_tick);
        if !self.planner.request(plan) {
            self.awaiting = None;
            self.set_status(r.id, MotionState::Failed, MotionError::TrajectoryFailed);
            return Err(ControllerError::Refused {
                id: r.id,
                code: MotionError::TrajectoryFailed,
                reason: "the trajectory planner is busy; retry".into(),
            });
        }
        Ok(())
    }

    /// Takes finished plans from the worker. Allocation-free.
    fn poll_plans(&mut self) {
        while let Some(outcome) = self.planner.poll() {
            match outcome {
                PlanOutcome::Ready(seg) if seg.id == self.latest_request => {
                    self.awaiting = None;
                    if let Some(old) = self.pending.replace(seg) {
                        self.planner.retire(old);
                    }
                }
                PlanOutcome::Ready(seg) => self.planner.retire(seg), // superseded
                PlanOutcome::Failed(id, e) => {
                    if id == self.latest_request {
                        self.awaiting = None;
                    }
                    self.set_status(id, MotionState::Failed, e);
                }
            }
        }
    }

    /// Lockstep only (outside the tick): waits until a plan due at the next
    /// tick is back, so that simulated runs do not depend on the worker's
    /// wall-clock speed. Returns false on timeout.
    pub fn wait_for_due_plan(&mut self, timeout: std::time::Duration) -> bool {
        let start = std::time::Instant::now();
        while self.awaiting.is_some_and(|t| t <= self.tick + 1) {
            self.poll_plans();
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_micros(50));
        }
        true
    }

    fn abort(&mut self, q: &Joints, error: MotionError, joint: Option<usize>) {
        self.abort_for(q, error, joint, None);
    }

    fn abort_for(
        &mut self,
        q: &Joints,
        error: MotionError,
        joint: Option<usize>,
        lost: Option<Source>,
    ) {
        let event = GuardEvent {
            tick: self.tick,
            error,
            request: self.active.as_ref().map_or(0, |s| s.id),
            joint: joint.map(|j| j as u8),
            q: joint.map_or(f64::NAN, |j| q[j]),
            lost,
            at_ns: 0,
        };
        if self.events.is_full() {
            self.events.pop_front();
            self.dropped_events += 1;
        }
        let _ = self.events.push_back(event);
        if let Some(seg) = self.active.take() {
            let id = seg.id;
            self.planner.retire(seg);
            self.set_status(id, MotionState::Aborted, error);
        }
        if let Some(seg) = self.pending.take() {
            self.planner.retire(seg);
        }
        self.hold = *q;
    }

    /// The process behind `source` is gone (outside the tick; the process
    /// loop learns it from its peer watch). Any motion stops at once and the
    /// arm holds where it is: no request or heartbeat can come any more, so
    /// the motion under way would run on unsupervised. With the state source
    /// gone the next [`Controller::stale_tick`] brakes (damping on the last
    /// state) instead of waiting out `state_timeout_ticks`. Returns whether a
    /// motion was stopped (a guard event says so).
    pub fn source_lost(&mut self, source: Source) -> bool {
        if source == Source::States {
            self.stale = self.stale.max(self.safety.state_timeout_ticks);
        }
        if self.active.is_none() && self.pending.is_none() {
            return false;
        }
        let q = match self.last_state {
            Some(s) => s.q,
            None => self.desired().0,
        };
        self.abort_for(&q, MotionError::Watchdog, None, Some(source));
        true
    }

    /// The oldest guard trip not yet taken (allocation-free; for a logger).
    pub fn take_event(&mut self) -> Option<GuardEvent> {
        self.events.pop_front()
    }

    /// Guard trips dropped because they were not taken in time.
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events
    }

    /// One control cycle for a fresh, validated-here state. Allocation-free.
    pub fn tick(&mut self, s: &JointState) -> TorqueCommand {
        if s.validate().is_err() {
            // NaN or garbage: never act on it; behave as if no state arrived.
            return self.stale_tick();
        }
        if self.last_state.is_none() {
            self.hold = s.q;
            self.shaper = Some(TorqueShaper::starting_at(&s.tau_commanded));
        }
        self.last_state = Some(*s);
        self.stale = 0;
        self.tick += 1;
        self.status.q = s.q;
        self.status.stamp_ns = s.stamp_ns;

        self.poll_plans();
        if self
            .pending
            .as_ref()
            .is_some_and(|p| p.start_tick <= self.tick)
        {
            // A plan that came back late: from rest it simply starts now (no
            // jump); in flight it joins where its time says.
            if self.active.is_none()
                && let Some(p) = self.pending.as_mut()
            {
                p.start_tick = self.tick;
            }
            if let Some(old) = self.active.take() {
                self.planner.retire(old);
            }
            self.active = self.pending.take();
            if let Some(seg) = &self.active {
                self.set_status(seg.id, MotionState::Running, MotionError::None);
            }
        }

        // Desired state, and the end of a finished segment.
        let mut desired = self.desired();
        if let Some(seg) = &self.active {
            let (_, done) = seg.at(self.tick);
            self.status.remaining_s = seg.remaining_s(self.tick);
            if done {
                let (id, kind) = (seg.id, seg.kind);
                self.hold = desired.0;
                if let Some(seg) = self.active.take() {
                    self.planner.retire(seg);
                }
                let (state, error) = match kind {
                    SegmentKind::Move => (MotionState::Finished, MotionError::None),
                    SegmentKind::Stop => (MotionState::Aborted, MotionError::Stopped),
                };
                self.set_status(id, state, error);
            }
        }

        // Guards, as the robot's reflexes.
        let moving = self.active.is_some();
        let mut fault = None;
        let mut joint = None;
        for i in 0..JOINTS {
            if (s.q[i] - desired.0[i]).abs() > self.safety.tracking_error_max && moving {
                fault = Some(MotionError::TrackingError);
                joint = Some(i);
            }
            // Near a limit only motion further out trips: a motion back
            // inside must stay possible, or the arm could never leave. A
            // joint held still there while others move sits a little above
            // or below its hold on tracking noise: only a desired position
            // further out than that tolerance is motion outward.
            let low = s.q[i] < limits::Q_MIN[i] + self.safety.position_margin;
            let high = s.q[i] > limits::Q_MAX[i] - self.safety.position_margin;
            let tol = OUTWARD_TOLERANCE;
            let outward =
                (low && desired.0[i] < s.q[i] - tol) || (high && desired.0[i] > s.q[i] + tol);
            if outward || s.dq[i].abs() > limits::DQ_MAX[i] * self.safety.velocity_factor {
                fault = Some(MotionError::LimitGuard);
                joint = Some(i);
            }
        }
        if moving
            && self.tick.saturating_sub(self.last_heartbeat) > self.safety.planner_timeout_ticks
        {
            fault = Some(MotionError::Watchdog);
            self.watchdog_ticks += 1;
        }
        if let Some(e) = fault.filter(|_| moving) {
            let joint = joint.filter(|_| e != MotionError::Watchdog);
            self.abort(&s.q, e, joint);
            desired = (self.hold, [0.0; JOINTS], [0.0; JOINTS]);
        }

        let tau = self.law(s, &desired);
        self.command(s.seq, s.stamp_ns, &tau)
    }

    /// A cycle without a fresh state: after `state_timeout_ticks` the watchdog
    /// stops any motion and holds with damping on the last good state.
    pub fn stale_tick(&mut self) -> TorqueCommand {
        self.stale = self.stale.saturating_add(1);
        let Some(s) = self.last_state else {
            return self.command(0, 0, &[0.0; JOINTS]);
        };
        if self.stale > self.safety.state_timeout_ticks {
            self.watchdog_ticks += 1;
            if self.active.is_some() || self.pending.is_some() {
                self.abort(&s.q, MotionError::Watchdog, None);
            }
            let g = self.gravity.torque(&self.model, &s.q);
            let tau: Joints = core::array::from_fn(|i| g[i] - self.gains.damping[i] * s.dq[i]);
            return self.command(s.seq, s.stamp_ns, &tau);
        }
        // Briefly: keep the law running on the last state.
        let desired = self.desired();
        let tau = self.law(&s, &desired);
        self.command(s.seq, s.stamp_ns, &tau)
    }

    /// The control law on state `s` towards `desired`, with this robot's gravity.
    fn law(&self, s: &JointState, desired: &Desired) -> Joints {
        impedance(&self.model, &self.gains, self.gravity, &s.q, &s.dq, desired)
    }

    fn command(&mut self, state_seq: u64, stamp: u64, tau: &Joints) -> TorqueCommand {
        let shaper = self
            .shaper
            .get_or_insert_with(|| TorqueShaper::starting_at(&[0.0; JOINTS]));
        let tau = shaper.shape(tau, 1e-3);
        TorqueCommand {
            seq: self.tick,
            state_seq,
            stamp_ns: stamp,
            tau,
        }
    }

    /// Whether a stale state has tripped the watchdog.
    pub fn watchdog_active(&self) -> bool {
        self.stale > self.safety.state_timeout_ticks
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::panda::READY;

    fn state(seq: u64) -> JointState {
        let mut s = JointState::at_rest(READY);
        s.seq = seq;
        s
    }

    fn move_request(id: u64, dq0: f64) -> MotionRequest {
        let mut q = READY;
        q[0] += dq0;
        MotionRequest {
            id,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: q,
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        }
    }

    fn run_until_running(ctl: &mut Controller) -> u64 {
        for k in 1..2000 {
            let mut s = state(k);
            s.q = ctl.desired().0;
            ctl.tick(&s);
            if ctl.take_status().0.state == MotionState::Running.code() {
                return k;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        panic!("the motion never started");
    }

    #[test]
    fn a_joint_held_near_its_limit_does_not_trip_on_noise_but_motion_outward_does() {
        let cfg = SafetyConfig::default();
        // Joint 3 two milliradians inside its upper limit (within the margin).
        let mut near = READY;
        near[3] = limits::Q_MAX[3] - 0.002;
        let at = |seq: u64, q: Joints| {
            let mut s = JointState::at_rest(q);
            s.seq = seq;
            s
        };
        let mut ctl = Controller::new(PandaModel::default(), Gains::default(), cfg);
        ctl.tick(&at(0, near));
        // Move joint 0 only; joint 3 holds, measured ±0.5 mrad off its hold.
        let mut target = near;
        target[0] += 0.3;
        let request = |id: u64, q: Joints| MotionRequest {
            id,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: q,
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        };
        ctl.request(&request(1, target)).unwrap();
        let mut finished = false;
        for k in 1..4000u64 {
            assert!(ctl.wait_for_due_plan(std::time::Duration::from_secs(5)));
            if k % 100 == 0 {
                ctl.request(&request(1, target)).unwrap();
            }
            let mut q = ctl.desired().0;
            q[3] += if k % 2 == 0 { 5e-4 } else { -5e-4 };
            ctl.tick(&at(k, q));
            let (status, _) = ctl.take_status();
            let (state, error) = status.decode().unwrap();
            assert_ne!(
                state,
                MotionState::Aborted,
                "tripped at tick {k}: {error:?}"
            );
            if state == MotionState::Finished {
                finished = true;
                break;
            }
        }
        assert!(finished, "the motion of joint 0 never finished");
        // Now joint 3 itself further out, to half a milliradian from its
        // limit: the guard trips on the way.
        let mut beyond = ctl.desired().0;
        beyond[3] = limits::Q_MAX[3] - 5e-4;
        ctl.request(&request(2, beyond)).unwrap();
        let mut tripped = false;
        for k in 4000..8000u64 {
            assert!(ctl.wait_for_due_plan(std::time::Duration::from_secs(5)));
            if k % 100 == 0 {
                ctl.request(&request(2, beyond)).unwrap();
            }
            // The measured joint lags its desired position, as a real one does.
            let d = ctl.desired().0;
            let mut q = d;
            q[3] = d[3] - 2e-3;
            ctl.tick(&at(k, q));
            let (status, _) = ctl.take_status();
            if status.decode().unwrap() == (MotionState::Aborted, MotionError::LimitGuard) {
                tripped = true;
                break;
            }
        }
        assert!(tripped, "motion towards the limit did not trip the guard");
    }

    #[test]
    fn a_stale_state_trips_the_watchdog_within_the_stated_ticks() {
        let cfg = SafetyConfig::default();
        let mut ctl = Controller::new(PandaModel::default(), Gains::default(), cfg);
        ctl.tick(&state(1));
        ctl.request(&move_request(1, 0.5)).unwrap();
        run_until_running(&mut ctl);
        for k in 1..=cfg.state_timeout_ticks {
            ctl.stale_tick();
            assert!(!ctl.watchdog_active(), "tripped early at {k}");
        }
        ctl.stale_tick();
        assert!(ctl.watchdog_active());
        let (status, _) = ctl.take_status();
        assert_eq!(
            status.decode().unwrap(),
            (MotionState::Aborted, MotionError::Watchdog)
        );
    }

    #[test]
    fn a_lost_command_source_stops_the_motion_at_once_and_the_next_tick_holds_there() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        ctl.tick(&state(1));
        ctl.request(&move_request(1, 0.5)).unwrap();
        let k = run_until_running(&mut ctl);
        // Let it get under way, then lose the planner between two ticks.
        let mut s = state(k);
        for j in 1..=50 {
            s = state(k + j);
            s.q = ctl.desired().0;
            ctl.tick(&s);
        }
        assert!(ctl.desired().1.iter().any(|v| v.abs() > 1e-3), "not moving");
        assert!(ctl.source_lost(Source::Commands));
        let (status, _) = ctl.take_status();
        assert_eq!(
            status.decode().unwrap(),
            (MotionState::Aborted, MotionError::Watchdog)
        );
        let e = ctl.take_event().expect("a guard event");
        assert_eq!((e.request, e.lost), (1, Some(Source::Commands)));
        assert!(e.to_string().contains("command source is gone"), "{e}");
        // The very next tick holds where the arm was: no desired velocity.
        ctl.tick(&state(k + 51));
        let (q, dq, _) = ctl.desired();
        assert_eq!(q, s.q);
        assert!(dq.iter().all(|v| *v == 0.0));
        // Idle, nothing to stop: no event.
        assert!(!ctl.source_lost(Source::Commands));
        assert!(ctl.take_event().is_none());
    }

    #[test]
    fn a_lost_state_source_brakes_on_the_next_stale_tick_not_after_the_timeout() {
        let cfg = SafetyConfig::default();
        assert!(cfg.state_timeout_ticks > 1);
        let mut ctl = Controller::new(PandaModel::default(), Gains::default(), cfg);
        ctl.tick(&state(1));
        ctl.request(&move_request(1, 0.5)).unwrap();
        run_until_running(&mut ctl);
        assert!(!ctl.watchdog_active());
        assert!(ctl.source_lost(Source::States));
        ctl.stale_tick();
        assert!(ctl.watchdog_active(), "the first stale tick brakes");
        assert_eq!(ctl.take_event().unwrap().lost, Some(Source::States));
    }

    #[test]
    fn the_first_command_continues_the_robots_torque_even_far_from_the_law() {
        // A robot applying 5 N·m on joint 2 while the law wants about 30
        // (gravity, in the simulator) or 0 (FCI): the first command moves
        // by at most one cycle's rate limit from what the robot applies.
        let step = limits::DTAU_MAX[1] * 0.9 * 1e-3;
        for gravity in [Gravity::Controller, Gravity::Robot] {
            let mut ctl = Controller::new(
                PandaModel::default(),
                Gains::default(),
                SafetyConfig::default(),
            )
            .with_gravity(gravity);
            let mut s = state(1);
            s.tau_commanded[1] = 5.0;
            let first = ctl.tick(&s);
            assert!(
                (first.tau[1] - 5.0).abs() <= step + 1e-12,
                "{gravity:?}: {}",
                first.tau[1]
            );
            let second = ctl.tick(&state(2));
            assert!((second.tau[1] - first.tau[1]).abs() <= step + 1e-12);
        }
    }

    #[test]
    fn a_robot_that_is_not_ready_refuses_motion() {
        for mode in [RobotMode::Reflex, RobotMode::UserStopped, RobotMode::Other] {
            let mut ctl = Controller::new(
                PandaModel::default(),
                Gains::default(),
                SafetyConfig::default(),
            );
            let mut s = state(1);
            s.robot_mode = mode.code();
            ctl.tick(&s);
            let err = ctl.request(&move_request(1, 0.2)).unwrap_err();
            assert!(matches!(
                err,
                ControllerError::Refused {
                    code: MotionError::RobotNotReady,
                    ..
                }
            ));
            // Back to idle (recovered on request): motion is accepted again.
            let mut s = state(2);
            s.robot_mode = RobotMode::Idle.code();
            ctl.tick(&s);
            assert!(ctl.request(&move_request(2, 0.2)).is_ok(), "{mode:?}");
        }
    }

    #[test]
    fn nan_inputs_are_rejected() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        ctl.tick(&state(1));
        let mut bad = state(2);
        bad.q[2] = f64::NAN;
        let cmd = ctl.tick(&bad);
        assert!(
            cmd.tau.iter().all(|t| t.is_finite()),
            "a NaN state never reaches the torque"
        );
        let mut r = move_request(3, 0.1);
        r.q_target[1] = f64::INFINITY;
        assert!(matches!(
            ctl.request(&r),
            Err(ControllerError::Refused { .. })
        ));
        let mut outside = move_request(4, 0.0);
        outside.q_target[3] = 0.5;
        match ctl.request(&outside) {
            Err(ControllerError::Refused { code, reason, .. }) => {
                assert_eq!(code, MotionError::TargetOutOfLimits);
                assert!(reason.contains("joint 4"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_large_tracking_error_stops_the_motion() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        ctl.tick(&state(1));
        ctl.request(&move_request(5, 0.8)).unwrap();
        let k = run_until_running(&mut ctl);
        // The arm is blocked: it stays at ready while the set point moves on.
        let mut aborted = false;
        for j in 0..2000 {
            ctl.tick(&state(k + j));
            let (s, _) = ctl.take_status();
            if s.decode().unwrap() == (MotionState::Aborted, MotionError::TrackingError) {
                aborted = true;
                break;
            }
        }
        assert!(aborted, "a blocked arm must trip the tracking-error guard");
    }

    #[test]
    fn stop_brakes_a_running_motion() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        ctl.tick(&state(1));
        ctl.request(&move_request(6, 1.5)).unwrap();
        let k = run_until_running(&mut ctl);
        for j in 0..300 {
            let mut s = state(k + j);
            s.q = ctl.desired().0;
            ctl.tick(&s);
        }
        let mut stop = move_request(7, 0.0);
        stop.kind = MotionKind::Stop.code();
        ctl.request(&stop).unwrap();
        let mut stopped = None;
        for j in 300..3000 {
            let mut s = state(k + j);
            s.q = ctl.desired().0;
            ctl.tick(&s);
            let (st, _) = ctl.take_status();
            if st.decode().unwrap() == (MotionState::Aborted, MotionError::Stopped) {
                stopped = Some(ctl.desired());
                break;
            }
            std::thread::sleep(std::time::Duration::from_micros(100));
        }
        let (q, dq, _) = stopped.expect("the stop finished");
        assert!(dq.iter().all(|v| v.abs() < 1e-9), "at rest after the stop");
        assert!(q[0] < READY[0] + 1.5 - 0.05, "stopped short of the target");
    }
}

#[cfg(test)]
mod retarget_tests {
    use super::*;
    use duqim_shared::panda::READY;

    #[test]
    fn a_new_target_in_flight_replans_smoothly_and_finishes_there() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        let mut s = JointState::at_rest(READY);
        ctl.tick(&s);
        let request = |id: u64, dq0: f64| MotionRequest {
            id,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: {
                let mut q = READY;
                q[0] += dq0;
                q
            },
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        };
        ctl.request(&request(1, 1.0)).unwrap();
        let mut last = ctl.desired();
        let mut finished = None;
        for k in 1..6000u64 {
            if k == 400 {
                ctl.request(&request(2, -0.5)).unwrap();
            } else if k % 100 == 0 {
                // The planner's heartbeat: the running request again.
                let id = if k < 400 { 1 } else { 2 };
                ctl.request(&request(id, if id == 1 { 1.0 } else { -0.5 }))
                    .unwrap();
            }
            assert!(ctl.wait_for_due_plan(std::time::Duration::from_secs(5)));
            s.seq = k;
            s.q = ctl.desired().0;
            ctl.tick(&s);
            let d = ctl.desired();
            // Continuity across the switch: no position jump beyond v·dt.
            for i in 0..JOINTS {
                assert!(
                    (d.0[i] - last.0[i]).abs() <= limits::DQ_MAX[i] * 1e-3 + 1e-9,
                    "jump at {k}"
                );
            }
            last = d;
            let (st, _) = ctl.take_status();
            assert_ne!(st.decode().unwrap().0, MotionState::Aborted, "{st:?}");
            if st.request_id == 2 && st.decode().unwrap().0 == MotionState::Finished {
                finished = Some(k);
                break;
            }
        }
        assert!(finished.is_some(), "the retargeted motion finished");
        assert!(
            (last.0[0] - (READY[0] - 0.5)).abs() < 1e-9,
            "ended at the new target"
        );
    }
}

#[cfg(test)]
mod guard_event_tests {
    use super::*;
    use duqim_shared::panda::READY;

    #[test]
    fn a_tracking_error_is_recorded_with_its_tick_request_and_joint() {
        let mut ctl = Controller::new(
            PandaModel::default(),
            Gains::default(),
            SafetyConfig::default(),
        );
        let mut s = JointState::at_rest(READY);
        ctl.tick(&s);
        let mut q = READY;
        q[0] += 0.5;
        ctl.request(&MotionRequest {
            id: 7,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: q,
            velocity_scale: 0.5,
            acceleration_scale: 0.5,
        })
        .unwrap();
        assert!(ctl.take_event().is_none());
        // Joint 2 is held back 0.3 rad from where it should be: a collision.
        let mut tripped_at = None;
        for k in 1..2000u64 {
            assert!(ctl.wait_for_due_plan(std::time::Duration::from_secs(5)));
            s.seq = k;
            s.q = ctl.desired().0;
            if ctl.active.is_some() {
                s.q[1] += 0.3;
            }
            ctl.tick(&s);
            if let Some(e) = ctl.take_event() {
                tripped_at = Some((k, e));
                break;
            }
        }
        let (k, e) = tripped_at.expect("no guard event");
        assert_eq!(e.error, MotionError::TrackingError);
        assert_eq!((e.request, e.joint), (7, Some(1)));
        assert_eq!(e.tick, k + 1, "the tick it tripped on");
        assert!(e.to_string().contains("joint 2"), "{e}");
        assert!(ctl.take_event().is_none(), "one trip, one event");
        assert_eq!(ctl.dropped_events(), 0);
    }
}
