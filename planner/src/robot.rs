//! The planner's side of the other processes: motions through the controller,
//! the Franka Hand, the camera and the scene estimates, all over iceoryx2.
//!
//! While a motion runs the planner re-sends its request (same id) every
//! 250 ms of robot time, the controller's heartbeat (its watchdog stops a
//! motion after 1 s without one). Robot time comes from the joint-state
//! stamps, so lockstep and realtime runs behave alike.
//!
//! With the planner-held clock ([`Robot::hold_clock`]) the simulator runs only
//! the ticks the planner grants, [`CLOCK_CHUNK`] at a time while the planner
//! waits on the robot, and none while it waits on perception or thinks. Every
//! wait ends with the simulator held, so whatever the planner reads and sends
//! next belongs to a tick that does not depend on the machine's load, and an
//! episode repeats exactly.

use std::time::{Duration, Instant};

use duqim_shared::clock::monotonic_ns;
use duqim_shared::msg::{
    CameraRequest, ClockGrant, ClockHeld, ControllerStatus, FrameRefusal, GripperAction,
    GripperCommand, JointState, MotionError, MotionKind, MotionRequest, MotionState, MotionStatus,
    PlannerAction, RobotMode, SceneEstimate,
};
use duqim_shared::panda::Joints;
use duqim_shared::services::{self, Ipc};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::{PlannerError, Result, ipc};

const HEARTBEAT_NS: u64 = 250_000_000;

/// Ticks granted at a time while the planner waits on the robot: it notices
/// the end of a motion at most 20 ms of robot time late, and a grant's round
/// trip (about 0.1 ms of wall time) is small beside the 20 ticks it buys.
pub const CLOCK_CHUNK: u64 = 20;

/// The planner's side of the held clock.
struct HeldClock {
    grant: Publisher<Ipc, ClockGrant, ()>,
    held: Subscriber<Ipc, ClockHeld, ()>,
    /// The state before which the simulator last said it holds.
    held_at: u64,
}

impl HeldClock {
    fn receive(&mut self) -> Result<()> {
        while let Some(h) = self.held.receive().map_err(ipc("clock held receive"))? {
            self.held_at = self.held_at.max(h.next_seq);
        }
        Ok(())
    }
}

/// What the controller's guards did, as the planner saw it: motions ended
/// other than as asked, by cause; reflexes seen in the robot's state; and
/// the controller's own count of ticks its watchdog held the arm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct GuardCounts {
    /// Motions aborted on a tracking error (a collision assumed).
    pub tracking_error: u32,
    /// Motions stopped by the watchdog (no fresh state or no heartbeat).
    pub watchdog: u32,
    /// Motions stopped by a joint position or velocity limit guard.
    pub limit_guard: u32,
    /// Motions refused because the robot was in reflex mode.
    pub robot_not_ready: u32,
    /// Motions refused or failed otherwise (invalid, out of limits, no
    /// trajectory, a stop).
    pub other: u32,
    /// Times the robot's state entered reflex mode.
    pub reflexes: u32,
    /// Motions refused in reflex mode that the planner sent again once the
    /// robot was ready (the reflex cleared), instead of ending the episode.
    pub recoveries: u32,
    /// Ticks the controller's watchdog held the arm (its health message).
    pub controller_watchdog_ticks: u64,
}

impl GuardCounts {
    fn motion_ended(&mut self, error: MotionError) {
        match error {
            MotionError::None => {}
            MotionError::TrackingError => self.tracking_error += 1,
            MotionError::Watchdog => self.watchdog += 1,
            MotionError::LimitGuard => self.limit_guard += 1,
            MotionError::RobotNotReady => self.robot_not_ready += 1,
            MotionError::InvalidRequest
            | MotionError::TargetOutOfLimits
            | MotionError::TrajectoryFailed
            | MotionError::Stopped => self.other += 1,
        }
    }
}

/// Ports to the controller, the simulator (or robot) and perception.
pub struct Robot {
    node: Node<Ipc>,
    state: Subscriber<Ipc, JointState, ()>,
    requests: Publisher<Ipc, MotionRequest, ()>,
    status: Subscriber<Ipc, MotionStatus, ()>,
    gripper: Publisher<Ipc, GripperCommand, ()>,
    camera: Publisher<Ipc, CameraRequest, ()>,
    scenes: Subscriber<Ipc, SceneEstimate, ()>,
    refusals: Subscriber<Ipc, FrameRefusal, ()>,
    health: Subscriber<Ipc, ControllerStatus, ()>,
    actions: Publisher<Ipc, PlannerAction, ()>,
    last: Option<JointState>,
    guards: GuardCounts,
    next_id: u64,
    gripper_seq: u64,
    camera_seq: u64,
    /// `CLOCK_MONOTONIC` when the last scene estimate arrived.
    received_ns: u64,
    /// Wall-clock limit on any one wait.
    pub timeout: Duration,
    /// SIGINT or SIGTERM arrived (sticky; see `check_signal`).
    interrupted: bool,
    /// Service-name prefix (the peers' node names carry it).
    prefix: String,
    /// Peers seen alive so far, by [`PEERS`] index: only a peer once seen can
    /// be missed (a real cell runs no simulator).
    seen: [bool; PEERS.len()],
    /// When the node registry was last read.
    peers_read: Option<Instant>,
    /// The planner-held clock, when it holds it.
    clock: Option<HeldClock>,
    /// Why the last motion failed (`None` if it did not).
    last_motion_error: MotionError,
}

/// Times a motion refused in reflex mode is sent again (see [`Robot::move_to`]).
pub const NOT_READY_RETRIES: u32 = 3;
/// Robot time a refused motion waits for the robot to be ready (ns).
pub const READY_WAIT_NS: u64 = 2_000_000_000;
/// Frames refused in a row before a capture gives up.
const CAPTURE_TRIES: u32 = 3;
/// The processes the planner waits on.
const PEERS: [&str; 3] = ["duqim-sim", "duqim-controller", "duqim-perception"];
/// A wait this long (wall time) starts reading the node registry, once a
/// second, for a peer that died or stopped.
const PEER_CHECK_AFTER: Duration = Duration::from_secs(2);

impl core::fmt::Debug for Robot {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Robot")
            .field("next_id", &self.next_id)
            .finish_non_exhaustive()
    }
}

impl Robot {
    /// Opens every port under `prefix`.
    pub fn open(prefix: &str) -> Result<Self> {
        let node = services::process_node("duqim-planner", prefix)?;
        let state = services::subscriber(&node, prefix, &services::PANDA_STATE)?;
        let requests = services::publisher(&node, prefix, &services::MOTION_REQUEST)?;
        let status = services::subscriber(&node, prefix, &services::MOTION_STATUS)?;
        let gripper = services::publisher(&node, prefix, &services::GRIPPER_COMMAND)?;
        let camera = services::publisher(&node, prefix, &services::CAMERA_REQUEST)?;
        let scenes = services::subscriber(&node, prefix, &services::SCENE)?;
        let refusals = services::subscriber(&node, prefix, &services::FRAME_REFUSAL)?;
        let health = services::subscriber(&node, prefix, &services::CONTROLLER_STATUS)?;
        let actions = services::publisher(&node, prefix, &services::PLANNER_ACTION)?;
        Ok(Self {
            node,
            state,
            requests,
            status,
            gripper,
            camera,
            scenes,
            refusals,
            health,
            actions,
            last: None,
            guards: GuardCounts::default(),
            next_id: 1,
            gripper_seq: 0,
            camera_seq: 0,
            received_ns: 0,
            timeout: Duration::from_secs(60),
            interrupted: false,
            prefix: prefix.to_owned(),
            seen: [false; PEERS.len()],
            peers_read: None,
            clock: None,
            last_motion_error: MotionError::None,
        })
    }

    /// Holds the simulator's clock from now on (`duqim-sim run
    /// --planner-clock`): the simulator runs only while the planner waits on
    /// the robot.
    pub fn hold_clock(&mut self) -> Result<()> {
        let mut clock = HeldClock {
            grant: services::publisher(&self.node, &self.prefix, &services::CLOCK_GRANT)?,
            held: services::subscriber(&self.node, &self.prefix, &services::CLOCK_HELD)?,
            held_at: 0,
        };
        clock.receive()?;
        self.clock = Some(clock);
        Ok(())
    }

    /// Between two looks of a wait begun at `since` for `what` from
    /// `process`: errors on a signal, a peer that died, or the timeout.
    fn keep_waiting(
        &mut self,
        since: Instant,
        what: &'static str,
        process: &'static str,
    ) -> Result<()> {
        self.check_signal()?;
        self.check_peers(since)?;
        if since.elapsed() > self.timeout {
            return Err(PlannerError::Timeout {
                what,
                seconds: since.elapsed().as_secs_f64(),
                process,
            });
        }
        Ok(())
    }

    /// One step of a wait on the robot (`since`: when the wait began).
    /// Holding the clock: grants the next [`CLOCK_CHUNK`] ticks and returns
    /// once the simulator holds again, with every message of those ticks in.
    /// Otherwise: a short sleep while the robot runs on.
    fn advance(&mut self, since: Instant, what: &'static str) -> Result<()> {
        let Some(clock) = &mut self.clock else {
            std::thread::sleep(Duration::from_micros(200));
            return Ok(());
        };
        clock.receive()?;
        let until = clock.held_at + CLOCK_CHUNK;
        clock
            .grant
            .send_copy(ClockGrant { until_seq: until })
            .map_err(ipc("clock grant send"))?;
        loop {
            if let Some(clock) = &mut self.clock {
                clock.receive()?;
                if clock.held_at >= until {
                    return Ok(());
                }
            }
            self.keep_waiting(since, what, "duqim-sim (holding for the planner's clock)")?;
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    /// During a wait begun at `since`: once it has lasted
    /// [`PEER_CHECK_AFTER`], reads the node registry (at most once a second)
    /// and names a peer that was seen alive and has died or stopped, so that
    /// the planner stops within seconds instead of at its timeout.
    fn check_peers(&mut self, since: Instant) -> Result<()> {
        if since.elapsed() < PEER_CHECK_AFTER && self.seen.iter().any(|&s| s) {
            return Ok(());
        }
        if self
            .peers_read
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return Ok(());
        }
        self.peers_read = Some(Instant::now());
        let states = services::peers(&self.prefix, &PEERS)?;
        // A killed peer first: the others may be stopping because of it.
        for (want, how) in [
            (services::Peer::Dead, "died"),
            (services::Peer::Absent, "stopped"),
        ] {
            if let Some(i) = (0..PEERS.len()).find(|&i| self.seen[i] && states[i] == want) {
                return Err(PlannerError::PeerGone {
                    process: PEERS[i],
                    how,
                });
            }
        }
        for (seen, state) in self.seen.iter_mut().zip(&states) {
            *seen |= *state == services::Peer::Alive;
        }
        Ok(())
    }

    /// Errors with [`PlannerError::Interrupted`] once SIGINT/SIGTERM arrived,
    /// and on every call after that: iceoryx2 reports a signal once, and a
    /// caller that carries on after one failed step (a set-down that stopped
    /// early) must not drive the arm on. The first time, it also asks the
    /// controller to brake, so a stop always ends motion.
    fn check_signal(&mut self) -> Result<()> {
        if self.interrupted {
            return Err(PlannerError::Interrupted);
        }
        if !services::keep_running(&self.node, Duration::ZERO) {
            self.interrupted = true;
            let stop = MotionRequest {
                id: self.next_id,
                kind: MotionKind::Stop.code(),
                _pad: 0,
                q_target: self.last.map_or([0.0; 7], |s| s.q),
                velocity_scale: 1.0,
                acceleration_scale: 1.0,
            };
            self.next_id += 1;
            // Best effort: the controller's heartbeat watchdog brakes anyway.
            let _ = self.requests.send_copy(stop);
            return Err(PlannerError::Interrupted);
        }
        Ok(())
    }

    /// Whether SIGINT or SIGTERM has arrived.
    pub fn interrupted(&self) -> bool {
        self.interrupted
    }

    /// Reads every waiting state; returns the newest seen so far.
    fn poll_state(&mut self) -> Result<Option<JointState>> {
        let reflex = RobotMode::Reflex.code();
        while let Some(s) = self.state.receive().map_err(ipc("state receive"))? {
            let s = *s.payload();
            if s.robot_mode == reflex && self.last.is_none_or(|l| l.robot_mode != reflex) {
                self.guards.reflexes += 1;
            }
            self.last = Some(s);
        }
        Ok(self.last)
    }

    /// What the guards did so far.
    pub fn guards(&mut self) -> Result<GuardCounts> {
        while let Some(h) = self
            .health
            .receive()
            .map_err(ipc("controller status receive"))?
        {
            self.guards.controller_watchdog_ticks = h.watchdog_ticks;
        }
        Ok(self.guards)
    }

    /// The newest joint state, waiting for a first one.
    pub fn state(&mut self) -> Result<JointState> {
        let t = Instant::now();
        loop {
            if let Some(s) = self.poll_state()? {
                return Ok(s);
            }
            self.keep_waiting(t, "a joint state", "duqim-sim (or the robot link)")?;
            self.advance(t, "a joint state")?;
        }
    }

    /// Waits until `pred` holds for a fresh state, or `robot_ns` of robot time pass.
    fn wait_robot_time(
        &mut self,
        robot_ns: u64,
        what: &'static str,
        mut pred: impl FnMut(&JointState) -> bool,
    ) -> Result<JointState> {
        let start = self.state()?.stamp_ns;
        let t = Instant::now();
        loop {
            let s = self.state()?;
            if pred(&s) || s.stamp_ns.saturating_sub(start) >= robot_ns {
                return Ok(s);
            }
            self.keep_waiting(t, what, "duqim-sim")?;
            self.advance(t, what)?;
        }
    }

    /// Moves to `q` and waits until the controller reports the end; the state then.
    ///
    /// A motion refused because the robot is in reflex mode (in realtime, a
    /// communication reflex: the robot braked on late commands and clears it
    /// once they come on time again) is sent again once the robot reports
    /// ready, up to [`NOT_READY_RETRIES`] times; a reflex that does not clear
    /// within [`READY_WAIT_NS`] of robot time ends the motion with an error
    /// that says so.
    pub fn move_to(&mut self, q: &Joints, speed: f64) -> Result<JointState> {
        let mut refused = 0;
        loop {
            self.last_motion_error = MotionError::None;
            match self.move_once(q, speed) {
                Err(e @ PlannerError::Motion { .. })
                    if self.last_motion_error == MotionError::RobotNotReady =>
                {
                    if refused == NOT_READY_RETRIES {
                        return Err(e);
                    }
                    refused += 1;
                    let s = self.wait_robot_time(READY_WAIT_NS, "the robot to be ready", |s| {
                        matches!(s.mode(), Ok(RobotMode::Idle | RobotMode::Move))
                    })?;
                    if !matches!(s.mode(), Ok(RobotMode::Idle | RobotMode::Move)) {
                        return Err(PlannerError::Motion {
                            id: self.next_id - 1,
                            reason: format!(
                                "RobotNotReady: the robot stayed in mode {:?} for {} s; remove \
                                 the cause and clear the reflex (a Franka: duqim-controller \
                                 run --recover), then start again",
                                s.mode(),
                                READY_WAIT_NS / 1_000_000_000
                            ),
                            contact: false,
                        });
                    }
                    self.guards.recoveries += 1;
                    tracing::warn!(
                        "motion refused in reflex mode; the robot is ready again: resent"
                    );
                }
                r => return r,
            }
        }
    }

    fn move_once(&mut self, q: &Joints, speed: f64) -> Result<JointState> {
        self.check_signal()?;
        let id = self.next_id;
        self.next_id += 1;
        let req = MotionRequest {
            id,
            kind: MotionKind::JointTarget.code(),
            _pad: 0,
            q_target: *q,
            velocity_scale: speed,
            acceleration_scale: speed,
        };
        req.validate()?;
        let send = |p: &Publisher<Ipc, MotionRequest, ()>| -> Result<()> {
            p.send_copy(req).map_err(ipc("motion request send"))?;
            Ok(())
        };
        send(&self.requests)?;
        let mut last_beat = self.state()?.stamp_ns;
        let t = Instant::now();
        loop {
            while let Some(st) = self
                .status
                .receive()
                .map_err(ipc("motion status receive"))?
            {
                if st.request_id != id {
                    continue;
                }
                let (state, error) = st.decode()?;
                if matches!(state, MotionState::Failed | MotionState::Aborted)
                    || (error != MotionError::None && state != MotionState::Running)
                {
                    self.guards.motion_ended(error);
                    self.last_motion_error = error;
                }
                match state {
                    MotionState::Finished => return self.state(),
                    MotionState::Failed | MotionState::Aborted => {
                        return Err(PlannerError::Motion {
                            id,
                            reason: format!("{state:?}: {error:?}"),
                            contact: state == MotionState::Aborted
                                && error == MotionError::TrackingError,
                        });
                    }
                    MotionState::Idle | MotionState::Running => {}
                }
                if error != MotionError::None && state != MotionState::Running {
                    return Err(PlannerError::Motion {
                        id,
                        reason: format!("{error:?}"),
                        contact: false,
                    });
                }
            }
            if let Some(s) = self.poll_state()?
                && s.stamp_ns.saturating_sub(last_beat) >= HEARTBEAT_NS
            {
                send(&self.requests)?;
                last_beat = s.stamp_ns;
            }
            self.keep_waiting(t, "the end of a motion", "duqim-controller")?;
            self.advance(t, "the end of a motion")?;
        }
    }

    /// Sends a hand command and waits until the hand is idle again; returns the final state.
    /// For `Grasp`, the hand reports "grasped" if the fingers stop within
    /// `[width − eps.0, width + eps.1]`.
    pub fn hand(
        &mut self,
        action: GripperAction,
        width: f64,
        force: f64,
        eps: (f64, f64),
    ) -> Result<JointState> {
        self.check_signal()?;
        self.gripper_seq += 1;
        let mut cmd = GripperCommand::new(self.gripper_seq, action, width, 0.08, force);
        cmd.epsilon_inner = eps.0;
        cmd.epsilon_outer = eps.1;
        cmd.validate()?;
        self.gripper.send_copy(cmd).map_err(ipc("gripper send"))?;
        // The state does not echo the command: wait until the hand is busy (or
        // its width changes), then until it is idle again.
        let before = self.state()?.gripper_width;
        self.wait_robot_time(300_000_000, "the hand to start", |s| {
            s.gripper_busy != 0 || (s.gripper_width - before).abs() > 0.002
        })?;
        self.wait_robot_time(4_000_000_000, "the hand to finish", |s| s.gripper_busy == 0)
    }

    /// Robot time (ns) of the newest joint state received, 0 before the first.
    pub fn robot_ns(&self) -> u64 {
        self.last.map_or(0, |s| s.stamp_ns)
    }

    /// Publishes an action taken, for recordings; nobody decides on it.
    pub fn publish_action(&self, action: &PlannerAction) -> Result<()> {
        let sample = self
            .actions
            .loan_uninit()
            .map_err(ipc("planner action loan"))?;
        sample
            .write_payload(*action)
            .send()
            .map_err(ipc("planner action send"))?;
        Ok(())
    }

    /// Lets `robot_ns` of robot time pass (e.g. for the arm to settle).
    pub fn pause(&mut self, robot_ns: u64) -> Result<JointState> {
        self.wait_robot_time(robot_ns, "robot time to pass", |_| false)
    }

    /// `CLOCK_MONOTONIC` (ns) when the last [`Robot::capture`] received its estimate.
    pub fn last_received_ns(&self) -> u64 {
        self.received_ns
    }

    /// Takes a picture now and waits for perception's estimate of it.
    pub fn capture(&mut self) -> Result<SceneEstimate> {
        // A refused frame may be a passing fault (a non-finite output); a
        // camera the models cannot take refuses every one: then say why.
        let mut refused = 0;
        loop {
            match self.capture_once()? {
                Ok(scene) => return Ok(scene),
                Err((frame, reason)) => {
                    refused += 1;
                    tracing::warn!("duqim-perception refused frame {frame}: {reason}");
                    if refused == CAPTURE_TRIES {
                        return Err(PlannerError::FrameRefused {
                            tries: refused,
                            frame,
                            reason,
                        });
                    }
                }
            }
        }
    }

    /// One frame: its estimate, or perception's refusal (frame, reason).
    fn capture_once(&mut self) -> Result<core::result::Result<SceneEstimate, (u64, String)>> {
        let since = self.state()?.stamp_ns;
        while self
            .scenes
            .receive()
            .map_err(ipc("scene receive"))?
            .is_some()
        {}
        while self
            .refusals
            .receive()
            .map_err(ipc("refusal receive"))?
            .is_some()
        {}
        self.camera_seq += 1;
        self.camera
            .send_copy(CameraRequest {
                seq: self.camera_seq,
            })
            .map_err(ipc("camera request send"))?;
        let t = Instant::now();
        // Holding the clock: the frame is taken in the first granted tick, and
        // no robot time passes while perception works on it.
        if self.clock.is_some() {
            self.advance(t, "a camera frame")?;
        }
        loop {
            while let Some(s) = self.scenes.receive().map_err(ipc("scene receive"))? {
                if s.source_stamp_ns >= since {
                    self.received_ns = monotonic_ns();
                    s.validate()?;
                    return Ok(Ok(*s.payload()));
                }
            }
            while let Some(r) = self.refusals.receive().map_err(ipc("refusal receive"))? {
                if r.frame_stamp_ns >= since {
                    return Ok(Err((r.frame_seq, r.reason().to_owned())));
                }
            }
            // Keep the state fresh (and the sim's queue drained) while waiting.
            if self.clock.is_none() {
                self.poll_state()?;
            }
            self.keep_waiting(t, "a scene estimate", "duqim-perception")?;
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}
