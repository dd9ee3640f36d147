//! `duqim-sim run`: the simulator as a robot on iceoryx2.
//!
//! Every tick it publishes the joint and gripper state and applies the torque
//! command answering it, like the Franka Control Interface. Two clocks:
//! - **lockstep**: each tick waits for the command that answers its state, so
//!   the simulator and controller are deterministic and as fast as the
//!   processes allow. With the planner holding the clock
//!   (`planner_clock`), simulated time also stops while perception and the
//!   planner think: the simulator runs only the ticks the planner granted
//!   (`duqim/v1/sim/clock_grant`), then holds and says so
//!   (`duqim/v1/sim/clock_held`), so an episode repeats exactly at any load.
//!   Without it, simulated time passes (the arm holding) while they work;
//! - **realtime**: wall-clock 1 kHz. A late or missing command is handled as
//!   the robot does: the last torque is held; after `max_missed` ticks in a
//!   row the arm brakes (gravity plus damping), the state reports `Reflex`, and
//!   a communication error is counted. On-time commands resume motion.
//!
//! Camera frames go out every `camera_period` ticks of simulated time and on
//! request; in realtime mode they render on a worker thread from a geometry
//! snapshot so the 1 kHz loop never waits for them. Ground truth goes out with
//! every frame and at 10 Hz. SIGINT/SIGTERM end the loop cleanly.

use std::time::{Duration, Instant};

use duqim_shared::logging::{Logged, OffPathLog};
use duqim_shared::msg::{
    CameraRequest, ClockGrant, ClockHeld, GripperCommand, GroundTruth, JointState, RobotMode,
    TorqueCommand,
};
use duqim_shared::panda::{self, JOINTS, Joints, PandaModel};
use duqim_shared::services::{self, Ipc, ipc};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::camera::{CameraConfig, frame_header};
use crate::error::{Result, SimError};
use crate::frames::{self, CameraThread, FramePublisher};
use crate::world::World;

/// Wall time a lockstep simulator waits for the controller's next command,
/// once commands flowed, before it reports the controller gone.
const COMMAND_LOST: Duration = Duration::from_secs(5);

/// Lockstep: how long the simulator spins for the controller's answer before
/// it sleeps on the controller's event (a sleeping controller's wake-up takes
/// about 20 µs).
const SPIN_FOR_ANSWER: Duration = Duration::from_micros(50);

/// A hold this long (wall time) starts reading the node registry, once a
/// second, for a planner that died or stopped.
const PLANNER_CHECK_AFTER: Duration = Duration::from_secs(2);

/// The clock the simulator runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Each tick waits for its command.
    Lockstep,
    /// Wall-clock 1 kHz.
    Realtime,
}

/// How to serve.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Service name prefix (namespace); `""` in production.
    pub prefix: String,
    /// Lockstep or realtime.
    pub clock: Clock,
    /// Camera parameters.
    pub camera: CameraConfig,
    /// Ticks between camera frames; 0 sends frames only on request.
    pub camera_period: u64,
    /// Consecutive missed commands before braking (libfranka's limit is 20).
    pub max_missed: u32,
    /// Stop after this many ticks (`None`: until a signal).
    pub max_ticks: Option<u64>,
    /// Damping (N·m·s/rad) while braking.
    pub brake_damping: f64,
    /// Lockstep only: run just the ticks the planner grants, and hold between
    /// grants (camera requests are served in the granted ticks).
    pub planner_clock: bool,
    /// Lockstep only: sleep while the controller computes, woken by its
    /// event (`duqim-controller run --lockstep-sleep`), instead of spinning;
    /// for episodes side by side.
    pub lockstep_sleep: bool,
    /// Realtime only: the loop asks for SCHED_FIFO (after starting the
    /// camera thread, which must not inherit it).
    pub rt: bool,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            prefix: String::new(),
            clock: Clock::Lockstep,
            camera: CameraConfig::default(),
            camera_period: 100,
            max_missed: 20,
            max_ticks: None,
            brake_damping: 20.0,
            planner_clock: false,
            lockstep_sleep: false,
            rt: false,
        }
    }
}

/// What a run did, for the exit report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeReport {
    /// Ticks simulated.
    pub ticks: u64,
    /// Camera frames published.
    pub frames: u64,
    /// Realtime: ticks whose command did not arrive in time.
    pub missed_commands: u64,
    /// Realtime: times `max_missed` was exceeded (the robot braked).
    pub communication_errors: u64,
    /// Malformed commands rejected (NaN, over limits, unknown codes).
    pub rejected_commands: u64,
}

struct Ports {
    node: Node<Ipc>,
    state: Publisher<Ipc, JointState, ()>,
    truth: Publisher<Ipc, GroundTruth, ()>,
    torque: Subscriber<Ipc, TorqueCommand, ()>,
    gripper: Subscriber<Ipc, GripperCommand, ()>,
    camera_request: Subscriber<Ipc, CameraRequest, ()>,
    /// Lockstep: wakes the controller for each state.
    state_ready: Notifier<Ipc>,
    /// Lockstep: the controller's "answered".
    torque_ready: Listener<Ipc>,
}

/// What the simulated robot's own safety did, logged as it happens (off the
/// tick, through [`OffPathLog`]).
enum RobotEvent {
    /// A communication reflex: `missed` ticks in a row without a torque
    /// command; the arm brakes.
    Reflex { tick: u64, missed: u32 },
    /// Commands came back after a reflex of `missed` ticks.
    Resumed { tick: u64, missed: u32 },
    /// The controller's first command: the robot was waiting until then.
    FirstCommand { tick: u64 },
}

impl Logged for RobotEvent {
    fn log(&self) {
        match *self {
            Self::Reflex { tick, missed } => tracing::warn!(
                "reflex: no torque command for {missed} ticks in a row at tick {tick}; braking (communication error)"
            ),
            Self::Resumed { tick, missed } => {
                tracing::info!("reflex over: commands back at tick {tick} after {missed} missed")
            }
            Self::FirstCommand { tick } => {
                tracing::info!("first torque command at tick {tick}: the robot follows it")
            }
        }
    }
}

/// The simulator's side of the planner-held clock.
struct HeldClock {
    grants: Subscriber<Ipc, ClockGrant, ()>,
    held: Publisher<Ipc, ClockHeld, ()>,
    /// First state not granted yet.
    until: u64,
    /// A planner took the clock (granted ticks) or its node was seen alive:
    /// only then can it be missed.
    planner_seen: bool,
}

impl HeldClock {
    fn open(node: &Node<Ipc>, prefix: &str) -> Result<Self> {
        Ok(Self {
            grants: services::subscriber(node, prefix, &services::CLOCK_GRANT)?,
            held: services::publisher(node, prefix, &services::CLOCK_HELD)?,
            until: 0,
            planner_seen: false,
        })
    }

    fn receive(&mut self) -> Result<()> {
        while let Some(g) = self.grants.receive().map_err(ipc("clock grant receive"))? {
            self.until = self.until.max(g.until_seq);
            self.planner_seen = true;
        }
        Ok(())
    }

    /// Before state `seq`: returns at once if it was granted; otherwise says
    /// where it holds and sleeps (watching for signals) until the planner
    /// grants more. `false`: a signal arrived. A planner that dies while the
    /// clock is held is named instead of waited on for ever.
    fn hold(&mut self, seq: u64, ports: &Ports, prefix: &str) -> Result<bool> {
        self.receive()?;
        if seq < self.until {
            return Ok(true);
        }
        self.held
            .send_copy(ClockHeld { next_seq: seq })
            .map_err(ipc("clock held send"))?;
        let since = Instant::now();
        let mut registry_read: Option<Instant> = None;
        let mut cycles = 0u32;
        loop {
            // Short holds are the planner's grants; long ones its thinking
            // or perception's, which need the cores more than we need to
            // wake within 50 µs.
            // The planner's next grant comes within about 0.1 ms: watch for
            // it (yielding the core) that long, then nap.
            let held_for = since.elapsed();
            let nap = if held_for < Duration::from_micros(200) {
                Duration::ZERO
            } else if held_for < Duration::from_millis(5) {
                Duration::from_micros(50)
            } else {
                Duration::from_micros(500)
            };
            if nap.is_zero() {
                std::thread::yield_now();
            }
            if !services::keep_running(&ports.node, nap) {
                return Ok(false);
            }
            // iceoryx2 hands a late subscriber its history when the publisher
            // next acts: nothing is sent while held, so connect them here (a
            // planner or scorer that starts while the clock is held).
            if cycles.is_multiple_of(20) {
                self.held
                    .update_connections()
                    .map_err(ipc("clock held connections"))?;
                ports
                    .truth
                    .update_connections()
                    .map_err(ipc("ground truth connections"))?;
                ports
                    .state
                    .update_connections()
                    .map_err(ipc("state connections"))?;
            }
            cycles = cycles.wrapping_add(1);
            self.receive()?;
            if seq < self.until {
                return Ok(true);
            }
            if since.elapsed() > PLANNER_CHECK_AFTER
                && registry_read.is_none_or(|t| t.elapsed() > Duration::from_secs(1))
            {
                registry_read = Some(Instant::now());
                // A planner that stopped cleanly ended its episode: hold on
                // (another may take the clock) until told to stop.
                match services::peers(prefix, &["duqim-planner"])?[0] {
                    services::Peer::Alive => self.planner_seen = true,
                    services::Peer::Dead if self.planner_seen => {
                        return Err(SimError::PeerGone(format!(
                            "duqim-planner died while it held the clock before tick {seq} (lockstep, planner clock)"
                        )));
                    }
                    _ => {}
                }
            }
        }
    }
}

impl Ports {
    fn open(prefix: &str) -> Result<Self> {
        let node = services::process_node("duqim-sim", prefix)?;
        Ok(Self {
            state: services::publisher(&node, prefix, &services::PANDA_STATE)?,
            truth: services::publisher(&node, prefix, &services::GROUND_TRUTH)?,
            torque: services::subscriber(&node, prefix, &services::TORQUE_COMMAND)?,
            gripper: services::subscriber(&node, prefix, &services::GRIPPER_COMMAND)?,
            camera_request: services::subscriber(&node, prefix, &services::CAMERA_REQUEST)?,
            state_ready: services::notifier(&node, prefix, &services::STATE_READY)?,
            torque_ready: services::listener(&node, prefix, &services::TORQUE_READY)?,
            node,
        })
    }

    /// False once SIGINT/SIGTERM arrived.
    fn alive(&self) -> bool {
        services::keep_running(&self.node, Duration::ZERO)
    }

    fn publish_state(&self, s: &JointState) -> Result<()> {
        let sample = self.state.loan_uninit().map_err(ipc("loan state"))?;
        sample.write_payload(*s).send().map_err(ipc("send state"))?;
        Ok(())
    }

    fn publish_truth(&self, t: &GroundTruth) -> Result<()> {
        let sample = self.truth.loan_uninit().map_err(ipc("loan ground truth"))?;
        sample
            .write_payload(*t)
            .send()
            .map_err(ipc("send ground truth"))?;
        Ok(())
    }
}

/// Where frames render and go out (see [`crate::frames`]).
enum FrameOut {
    /// Lockstep: on the loop, through the simulator's own publisher.
    Here(FramePublisher),
    /// Realtime: on the camera thread.
    Thread(CameraThread),
}

/// Serves `world` (which must have an arm) until a signal or `max_ticks`.
pub fn serve(mut world: World, model: &PandaModel, cfg: &ServerConfig) -> Result<ServeReport> {
    if world.arm_state().is_none() {
        return Err(SimError::ImpossibleScene(
            "serve needs a world with the arm".into(),
        ));
    }
    let ports = Ports::open(&cfg.prefix)?;
    let frames = match cfg.clock {
        Clock::Lockstep => FrameOut::Here(services::slice_publisher(
            &ports.node,
            &cfg.prefix,
            &services::CAMERA_FRAME,
        )?),
        Clock::Realtime => FrameOut::Thread(CameraThread::start(&cfg.prefix, cfg.camera)?),
    };
    if cfg.rt && cfg.clock == Clock::Realtime {
        match duqim_shared::sched::fifo(70) {
            Ok(()) => tracing::info!("real-time scheduling on (SCHED_FIFO 70)"),
            Err(e) => tracing::warn!("{e}; running best-effort"),
        }
    }
    let mut clock = match (cfg.clock, cfg.planner_clock) {
        (Clock::Lockstep, true) => Some(HeldClock::open(&ports.node, &cfg.prefix)?),
        (Clock::Realtime, true) => {
            return Err(SimError::Config(
                "the planner can hold only a lockstep clock: drop --planner-clock or --realtime"
                    .into(),
            ));
        }
        (_, false) => None,
    };
    let mut report = ServeReport::default();
    let mut tau: Joints = world
        .arm_state()
        .map(|(q, _)| model.gravity(&q))
        .unwrap_or([0.0; JOINTS]);
    let mut mode = RobotMode::Idle;
    let mut missed: u32 = 0;
    let mut commanded = false;
    let mut last_gripper_seq = 0;
    let mut frame_seq = 0u64;
    let start = Instant::now();
    let mut next_tick = start;
    let mut rendering = false;
    let mut seq = 0u64;
    let mut events = OffPathLog::<RobotEvent, 16>::start("robot-log");
    // Ground truth once at start, for the scorer and the oracle.
    ports.publish_truth(&world.ground_truth())?;
    loop {
        if cfg.max_ticks.is_some_and(|m| seq >= m) {
            break;
        }
        if let Some(clock) = &mut clock
            && !clock.hold(seq, &ports, &cfg.prefix)?
        {
            return Ok(finish(report, seq));
        }
        let (q, dq) = world.arm_state().unwrap_or(([0.0; JOINTS], [0.0; JOINTS]));
        let (width, grasped, busy) = world.gripper_state().unwrap_or((0.0, false, false));
        let stamp = match cfg.clock {
            Clock::Lockstep => world.tick() * 1_000_000,
            Clock::Realtime => duqim_shared::clock::monotonic_ns(),
        };
        let state = JointState {
            seq,
            stamp_ns: stamp,
            q,
            dq,
            tau_measured: tau,
            tau_commanded: tau,
            gripper_width: width,
            robot_mode: mode.code(),
            gripper_grasped: u8::from(grasped),
            gripper_busy: u8::from(busy),
            _pad: [0; 2],
        };
        ports.publish_state(&state)?;
        // Wakes a controller that sleeps for its states: in lockstep with
        // --lockstep-sleep, and always in realtime (a controller there sleeps
        // unless it spins on an isolated core; the event costs a few µs).
        if cfg.lockstep_sleep || cfg.clock == Clock::Realtime {
            ports
                .state_ready
                .notify()
                .map_err(ipc("state event notify"))?;
        }

        // The command answering this state.
        let command = match cfg.clock {
            Clock::Lockstep => {
                let waiting = Instant::now();
                let mut checked = waiting;
                loop {
                    if let Some(c) = newest_answer(&ports.torque, seq, &mut report)? {
                        break Some(c);
                    }
                    // An awake controller answers within microseconds; one
                    // that slept through the step needs a wake-up first.
                    // Sleeping: spin that long, then sleep until it says it
                    // answered, leaving the core to others (episodes side by
                    // side).
                    if !cfg.lockstep_sleep || waiting.elapsed() < SPIN_FOR_ANSWER {
                        core::hint::spin_loop();
                    } else {
                        ports
                            .torque_ready
                            .timed_wait(|_| {}, Duration::from_millis(1))
                            .map_err(ipc("torque event wait"))?;
                    }
                    if checked.elapsed() >= Duration::from_millis(1) {
                        checked = Instant::now();
                        if !ports.alive() {
                            return Ok(finish(report, seq));
                        }
                        // Commands flowed and then stopped: the controller is
                        // gone. (Before the first one it may still be starting.)
                        if seq > 0 && waiting.elapsed() > COMMAND_LOST {
                            let report = finish(report, seq);
                            return Err(SimError::PeerGone(format!(
                                "no torque command from duqim-controller for {} s after tick {seq} in lockstep; it is gone (last report: {report:?})",
                                COMMAND_LOST.as_secs()
                            )));
                        }
                        // Hands the waiting state (history) to subscribers that
                        // connected after it was sent: a controller started late.
                        ports
                            .state
                            .update_connections()
                            .map_err(ipc("state connections"))?;
                    }
                }
            }
            Clock::Realtime => {
                next_tick += Duration::from_millis(1);
                let now = Instant::now();
                if next_tick > now + Duration::from_micros(200) {
                    // Sleep (watching for signals), then spin the last stretch.
                    if !services::keep_running(
                        &ports.node,
                        next_tick - now - Duration::from_micros(150),
                    ) {
                        return Ok(finish(report, seq));
                    }
                }
                while Instant::now() < next_tick {
                    core::hint::spin_loop();
                }
                newest_answer(&ports.torque, seq, &mut report)?
            }
        };
        match command {
            Some(c) => {
                if !commanded {
                    commanded = true;
                    events.push(RobotEvent::FirstCommand { tick: seq });
                }
                tau = c.tau;
                if missed > cfg.max_missed {
                    events.push(RobotEvent::Resumed { tick: seq, missed });
                }
                missed = 0;
                mode = RobotMode::Move;
            }
            // Before the first command no controller runs yet: the robot
            // waits, braked, as a Franka waits for a control loop to start;
            // nothing is missed and no reflex trips.
            None if !commanded => {
                mode = RobotMode::Idle;
                let g = model.gravity(&q);
                tau = core::array::from_fn(|i| g[i] - cfg.brake_damping * dq[i]);
            }
            None => {
                report.missed_commands += 1;
                missed += 1;
                if missed == cfg.max_missed + 1 {
                    report.communication_errors += 1;
                    events.push(RobotEvent::Reflex { tick: seq, missed });
                }
                if missed > cfg.max_missed {
                    // Brake: hold against gravity and damp the motion.
                    mode = RobotMode::Reflex;
                    let g = model.gravity(&q);
                    tau = core::array::from_fn(|i| g[i] - cfg.brake_damping * dq[i]);
                }
            }
        }
        world.set_torques(&tau)?;

        // Gripper: the newest new command.
        while let Some(s) = ports.gripper.receive().map_err(ipc("gripper receive"))? {
            let c = *s.payload();
            if c.seq != last_gripper_seq {
                last_gripper_seq = c.seq;
                if world.gripper_command(&c).is_err() {
                    report.rejected_commands += 1;
                }
            }
        }
        let mut wants_frame = cfg.camera_period > 0 && seq.is_multiple_of(cfg.camera_period);
        while ports
            .camera_request
            .receive()
            .map_err(ipc("camera request receive"))?
            .is_some()
        {
            wants_frame = true;
        }

        world.step()?;
        seq += 1;

        if wants_frame {
            let (q_now, _) = world.arm_state().unwrap_or((q, dq));
            frame_seq += 1;
            let header = frame_header(
                &cfg.camera,
                frame_seq,
                stamp,
                seq,
                &panda::camera_pose(&q_now),
            );
            match &frames {
                FrameOut::Here(publisher) => {
                    let truth = frames::render_and_send(
                        publisher,
                        &world.snapshot(),
                        &header,
                        &cfg.camera,
                    )?;
                    report.frames += 1;
                    ports.publish_truth(&truth.seen(world.ground_truth(), header.seq))?;
                }
                // One frame in flight at a time; a frame due meanwhile is skipped.
                FrameOut::Thread(camera) if !rendering => {
                    rendering = camera.request(world.snapshot(), header);
                }
                FrameOut::Thread(_) => {}
            }
        }
        if let FrameOut::Thread(camera) = &frames
            && let Some(done) = camera.finished()
        {
            rendering = false;
            let (header, truth) = done?;
            report.frames += 1;
            ports.publish_truth(&truth.seen(world.ground_truth(), header.seq))?;
        }
        if seq.is_multiple_of(100) {
            ports.publish_truth(&world.ground_truth())?;
        }
    }
    if events.dropped() > 0 {
        tracing::warn!(
            "{} robot events were not logged: the log queue was full (the counts above include them)",
            events.dropped()
        );
    }
    Ok(finish(report, seq))
}

fn finish(mut report: ServeReport, ticks: u64) -> ServeReport {
    report.ticks = ticks;
    report
}

/// The newest command that answers state `seq`; stale and malformed ones are dropped.
fn newest_answer(
    sub: &Subscriber<Ipc, TorqueCommand, ()>,
    seq: u64,
    report: &mut ServeReport,
) -> Result<Option<TorqueCommand>> {
    let mut answer = None;
    while let Some(s) = sub.receive().map_err(ipc("torque receive"))? {
        let c = *s.payload();
        if c.state_seq != seq {
            continue;
        }
        if c.validate().is_err() {
            report.rejected_commands += 1;
            continue;
        }
        answer = Some(c);
    }
    Ok(answer)
}
