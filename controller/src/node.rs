//! The controller as a process node: its ports, and the loop that receives a
//! state, ticks, sends the torque and, outside the tick, serves motion
//! requests, status, health, the gripper bridge and signals. `main.rs` picks
//! the robot link and calls [`run`]; the same loop drives the simulator and a
//! real Franka.

use std::time::{Duration, Instant};

use duqim_shared::clock::monotonic_ns;
use duqim_shared::logging::{Logged, OffPathLog};
use duqim_shared::msg::{
    ControllerStatus, GripperCommand, JointState, MotionRequest, MotionStatus,
};
use duqim_shared::panda::PandaModel;
use duqim_shared::services::{self, Ipc, ipc};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;

use crate::controller::{Controller, GuardEvent, SafetyConfig, Source};
use crate::law::{Gains, Gravity};
use crate::link::RobotLink;
use crate::liveness::{self, Gone, PeerWatch};
use crate::stats::LoopStats;
use crate::{ControllerError, Result};

/// How the loop runs.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Service-name prefix.
    pub prefix: String,
    /// Marks the health message: whether SCHED_FIFO is on.
    pub realtime: bool,
    /// Lockstep with the simulator: wait (bounded) for a due plan before a tick.
    pub lockstep: bool,
    /// Stop at this instant (the latency tool); `None` runs until a signal.
    pub until: Option<Instant>,
}

/// A real robot publishes nothing on our buses: the controller passes its
/// states on to the planner, and the planner's gripper commands to it.
struct Bridge {
    states: Publisher<Ipc, JointState, ()>,
    gripper: Subscriber<Ipc, GripperCommand, ()>,
    last_gripper_seq: u64,
}

/// The node's ports.
struct Ports {
    requests: Subscriber<Ipc, MotionRequest, ()>,
    status: Publisher<Ipc, MotionStatus, ()>,
    health: Publisher<Ipc, ControllerStatus, ()>,
    bridge: Option<Bridge>,
}

impl Ports {
    fn open(node: &iceoryx2::node::Node<Ipc>, prefix: &str, bridged: bool) -> Result<Self> {
        let bridge = if bridged {
            Some(Bridge {
                states: services::publisher(node, prefix, &services::PANDA_STATE)?,
                gripper: services::subscriber(node, prefix, &services::GRIPPER_COMMAND)?,
                last_gripper_seq: 0,
            })
        } else {
            None
        };
        Ok(Self {
            requests: services::subscriber(node, prefix, &services::MOTION_REQUEST)?,
            status: services::publisher(node, prefix, &services::MOTION_STATUS)?,
            health: services::publisher(node, prefix, &services::CONTROLLER_STATUS)?,
            bridge,
        })
    }
}

impl Bridge {
    /// The state out to the planner, the planner's new gripper commands in.
    fn pass(&mut self, state: JointState, link: &mut dyn RobotLink) -> Result<()> {
        let sample = self.states.loan_uninit().map_err(ipc("loan state"))?;
        sample
            .write_payload(state)
            .send()
            .map_err(ipc("send state"))?;
        while let Some(c) = self
            .gripper
            .receive()
            .map_err(ipc("gripper command receive"))?
        {
            if c.seq != self.last_gripper_seq {
                self.last_gripper_seq = c.seq;
                if let Err(e) = link.gripper(c.payload()) {
                    tracing::warn!("gripper command {}: {e}", c.seq);
                }
            }
        }
        Ok(())
    }
}

/// Runs the controller on `link` until a signal, `cfg.until`, or a lost link;
/// returns the ticks run. Closes nothing: the caller owns the link.
pub fn run(
    node: &iceoryx2::node::Node<Ipc>,
    link: &mut dyn RobotLink,
    cfg: &NodeConfig,
    stats: &mut LoopStats,
) -> Result<u64> {
    let mut ports = Ports::open(node, &cfg.prefix, !link.publishes_state())?;
    let gravity = if link.robot_compensates_gravity() {
        Gravity::Robot
    } else {
        Gravity::Controller
    };
    let mut ctl = Controller::new(
        PandaModel::default(),
        Gains::default(),
        SafetyConfig::default(),
    )
    .with_gravity(gravity);
    let mut peers = vec![liveness::PLANNER];
    peers.extend(link.state_peer());
    let watch = PeerWatch::start(&cfg.prefix, &peers)?;
    tracing::info!("ready (robot link: {})", link.name());
    control_loop(node, link, &mut ctl, cfg, stats, &mut ports, &watch)
}

/// Guard trips and lost peers on their way to the logging thread.
const GUARD_QUEUE: usize = 64;

/// What the loop hands the logging thread.
enum Note {
    /// A guard stopped motion (or held the arm).
    Guard(GuardEvent),
    /// A peer went; `stopped`: a motion was under way and stopped;
    /// `held_ns`: when the loop had made the arm hold (`CLOCK_MONOTONIC`).
    Gone {
        gone: Gone,
        stopped: bool,
        held_ns: u64,
    },
}

impl Logged for Note {
    fn log(&self) {
        match self {
            Self::Guard(e) if e.request == 0 => tracing::info!("guard: {e}"),
            Self::Guard(e) => tracing::warn!("guard: {e}"),
            Self::Gone {
                gone,
                stopped,
                held_ns,
            } => {
                let what = if *stopped {
                    "the motion under way stopped and the arm held"
                } else {
                    "no motion was under way; the arm held"
                };
                tracing::warn!(
                    "peer: {} (pid {}) is gone at monotonic {:.6} s, {} with it; {what} at monotonic {:.6} s ({:.3} ms later)",
                    gone.peer.process,
                    gone.pid,
                    gone.at_ns as f64 * 1e-9,
                    gone.peer.source,
                    *held_ns as f64 * 1e-9,
                    held_ns.saturating_sub(gone.at_ns) as f64 * 1e-6,
                );
            }
        }
    }
}

/// Outside the tick: new motion requests in, the motion status out (when it
/// changed, and every 100 ticks). `ticks` counts the tick just run.
fn serve_requests(ports: &mut Ports, ctl: &mut Controller, ticks: u64) -> Result<()> {
    while let Some(r) = ports
        .requests
        .receive()
        .map_err(ipc("motion request receive"))?
    {
        if let Err(e) = ctl.request(r.payload()) {
            tracing::warn!("{e}");
        }
    }
    let (status, changed) = ctl.take_status();
    if changed || ticks.is_multiple_of(100) {
        ports
            .status
            .send_copy(status)
            .map_err(ipc("motion status send"))?;
    }
    Ok(())
}

/// Wall time without a joint state, once they flowed, after which the
/// controller gives up on its robot link (the simulator or robot is gone).
const STATE_LOST: Duration = Duration::from_secs(2);

fn control_loop(
    node: &iceoryx2::node::Node<Ipc>,
    link: &mut dyn RobotLink,
    ctl: &mut Controller,
    cfg: &NodeConfig,
    stats: &mut LoopStats,
    ports: &mut Ports,
    watch: &PeerWatch,
) -> Result<u64> {
    let mut ticks = 0u64;
    let mut last_state_ns = 0u64;
    let mut waited = Instant::now();
    let mut idle = false;
    let mut notes = OffPathLog::<Note, GUARD_QUEUE>::start("guard-log");
    // Hands the controller's guard trips to the logging thread, stamped with
    // when the loop took them.
    let forward = |ctl: &mut Controller, notes: &mut OffPathLog<Note, GUARD_QUEUE>| {
        while let Some(mut e) = ctl.take_event() {
            e.at_ns = monotonic_ns();
            notes.push(Note::Guard(e));
        }
    };
    loop {
        if cfg.until.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        // A peer gone: hold now, whatever the next state brings (one atomic
        // load a cycle while none is).
        if let Some(gone) = watch.take_gone() {
            let stopped = ctl.source_lost(gone.peer.source);
            let held_ns = monotonic_ns();
            forward(ctl, &mut notes);
            notes.push(Note::Gone {
                gone,
                stopped,
                held_ns,
            });
            if gone.peer.source == Source::States {
                // Nothing will answer: one braking command for whoever still
                // listens, then the process ends (exit 3, naming the peer).
                let _ = link.send_torque(&ctl.stale_tick());
                return Err(ControllerError::PeerGone {
                    process: gone.peer.process,
                    pid: gone.pid,
                });
            }
        }
        // Lockstep, once a wait has outlasted one 2 ms look: the simulator
        // holds (the planner thinks, perception works), so look and nap
        // instead, leaving the cores to them. On the wall clock one look is
        // one cycle: a state missing for a cycle is a stale tick (twenty
        // brake, as the robot's own reflex), and a peer gone is seen within
        // about a cycle even while no state comes.
        let look = match (cfg.lockstep, idle) {
            (true, true) => Duration::ZERO,
            (true, false) => Duration::from_millis(2),
            (false, _) => Duration::from_millis(1),
        };
        let Some(state) = link.receive_state(look)? else {
            if cfg.lockstep {
                // The simulator waits for us, and holds while the planner
                // thinks: nothing moves, so a wall-clock gap is no stale
                // state.
                idle = true;
                if !services::keep_running(node, Duration::from_micros(500)) {
                    break;
                }
            } else {
                ctl.stale_tick();
                forward(ctl, &mut notes);
                if !services::keep_running(node, Duration::ZERO) {
                    break;
                }
            }
            // No state at all, or states stopped after they had flowed: the
            // robot (or the simulator) is gone. The stale ticks above already
            // hold the arm.
            let limit = if ticks == 0 {
                Duration::from_secs(30)
            } else {
                STATE_LOST
            };
            if waited.elapsed() > limit {
                // In lockstep the simulator may be holding for the planner:
                // the node registry tells holding from gone.
                if cfg.lockstep
                    && services::peers(&cfg.prefix, &["duqim-sim"])?[0] == services::Peer::Alive
                {
                    waited = Instant::now();
                    continue;
                }
                tracing::warn!(
                    "no joint state for {} ms after tick {ticks}; the robot link is gone, stopping",
                    limit.as_millis()
                );
                return Err(ControllerError::NoState {
                    ms: limit.as_millis() as u64,
                });
            }
            continue;
        };
        idle = false;
        let t0 = monotonic_ns();
        if cfg.lockstep && !ctl.wait_for_due_plan(Duration::from_secs(5)) {
            tracing::warn!("the trajectory planner did not answer within 5 s");
        }
        let cmd = ctl.tick(&state);
        let t1 = monotonic_ns();
        forward(ctl, &mut notes);
        // In lockstep the torque is the simulator's signal that this tick is
        // done, so the requests and status that belong to it go first: a
        // planner holding the clock then sees every status of the ticks run,
        // and a request it sends while the clock is held takes effect at the
        // next tick, whatever the load. In realtime the torque goes first.
        if cfg.lockstep {
            serve_requests(ports, ctl, ticks + 1)?;
        }
        link.send_torque(&cmd)?;
        let sent = monotonic_ns();
        ticks += 1;
        if !cfg.lockstep {
            serve_requests(ports, ctl, ticks)?;
        }
        if let Some(bridge) = &mut ports.bridge {
            bridge.pass(state, link)?;
        }
        LoopStats::record(&mut stats.compute, t1 - t0);
        // Stamps share CLOCK_MONOTONIC only in realtime mode (lockstep stamps
        // are simulated time, far from the monotonic clock).
        if let Some(latency) = sent
            .checked_sub(state.stamp_ns)
            .filter(|&l| l < 1_000_000_000)
        {
            LoopStats::record(&mut stats.latency, latency);
            if latency > 1_000_000 {
                stats.missed_deadlines += 1;
            }
            if last_state_ns != 0 {
                LoopStats::record(
                    &mut stats.jitter,
                    (state.stamp_ns.abs_diff(last_state_ns)).abs_diff(1_000_000),
                );
            }
            last_state_ns = state.stamp_ns;
        }
        // Outside the tick: health, signals.
        if ticks.is_multiple_of(1000) {
            let health = ControllerStatus {
                stamp_ns: sent,
                ticks,
                missed_deadlines: stats.missed_deadlines,
                watchdog_ticks: ctl.watchdog_ticks(),
                tick_ns: LoopStats::summary(&stats.compute),
                latency_ns: LoopStats::summary(&stats.latency),
                realtime: u8::from(cfg.realtime),
                _pad: [0; 7],
            };
            ports
                .health
                .send_copy(health)
                .map_err(ipc("controller status send"))?;
            if !services::keep_running(node, Duration::ZERO) {
                break;
            }
        }
        waited = Instant::now();
    }
    let unlogged = ctl.dropped_events() + notes.dropped();
    if unlogged > 0 {
        tracing::warn!(
            "{unlogged} guard events were not logged: the queue was full (each abort still reached its motion's status)"
        );
    }
    Ok(ticks)
}
