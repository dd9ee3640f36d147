//! The Franka Control Interface link (`--robot fci`): the same controller
//! drives a real Panda/FR3, or an FCI server such as franka-sim, through the
//! pure-Rust `franka-rs` client (FCI v10 for the FR3, v5 for the Panda).
//!
//! What differs from the simulator, and is handled here rather than in the
//! control code: the robot compensates gravity itself (FCI torques are
//! gravity-free), it reports `tau_J_d` (the torque it applies, the base of
//! rate limiting), and the gripper is a separate TCP/UDP service (the Franka
//! Hand protocol) whose calls block, so it runs on its own thread.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use duqim_shared::clock::monotonic_ns;
use duqim_shared::msg::{GripperAction, GripperCommand, JointState, RobotMode, TorqueCommand};
use franka::{ActiveTorqueControl, Gripper, RealtimeConfig, Robot, RobotOptions, Torques};

use crate::error::{ControllerError, Result};
use crate::link::RobotLink;

/// How to reach the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct FciConfig {
    /// The control box's address (`172.16.0.2`, or `127.0.0.1` for franka-sim).
    pub address: String,
    /// Have franka-rs demand a real-time kernel and SCHED_FIFO, as on the
    /// robot's PC (its `RealtimeConfig::Enforce`); it refuses to connect
    /// without one.
    pub realtime: bool,
    /// Clear a reflex (automatic error recovery) before starting; never implicit.
    pub recover: bool,
    /// Drive the Franka Hand too.
    pub gripper: bool,
}

fn fci(what: &'static str) -> impl Fn(franka::FrankaError) -> ControllerError {
    move |e| ControllerError::Fci {
        what,
        detail: e.to_string(),
    }
}

/// The shared robot-mode code for an FCI mode.
pub fn robot_mode(mode: franka::RobotMode) -> RobotMode {
    match mode {
        franka::RobotMode::Idle => RobotMode::Idle,
        franka::RobotMode::Move => RobotMode::Move,
        franka::RobotMode::Reflex => RobotMode::Reflex,
        franka::RobotMode::UserStopped => RobotMode::UserStopped,
        franka::RobotMode::Guiding
        | franka::RobotMode::AutomaticErrorRecovery
        | franka::RobotMode::Other => RobotMode::Other,
    }
}

/// The gripper as last read by its thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperReading {
    /// Opening (m).
    pub width: f64,
    /// Holding an object within the grasp tolerance.
    pub grasped: bool,
    /// A command is executing.
    pub busy: bool,
}

/// A robot state from FCI as the shared [`JointState`]: `tau_commanded` is
/// `tau_J_d`, the gravity-free torque the robot applies.
pub fn joint_state(
    s: &franka::RobotState,
    seq: u64,
    stamp_ns: u64,
    g: &GripperReading,
) -> JointState {
    JointState {
        seq,
        stamp_ns,
        q: s.q,
        dq: s.dq,
        tau_measured: s.tau_J,
        tau_commanded: s.tau_J_d,
        gripper_width: g.width,
        robot_mode: robot_mode(s.robot_mode).code(),
        gripper_grasped: u8::from(g.grasped),
        gripper_busy: u8::from(g.busy),
        _pad: [0; 2],
    }
}

/// Why the robot may not be driven now, if it may not.
pub fn refuse_mode(mode: franka::RobotMode, errors: &franka::Errors) -> Option<String> {
    match mode {
        franka::RobotMode::Idle => None,
        franka::RobotMode::Reflex => Some(format!(
            "the robot is in reflex mode (errors: {}); remove the cause, then start with --recover",
            errors.names().join(", ")
        )),
        franka::RobotMode::UserStopped => {
            Some("the user stop is pressed; release it (and unlock the brakes) first".into())
        }
        franka::RobotMode::Move => {
            Some("another controller is driving the robot; stop it first".into())
        }
        franka::RobotMode::Guiding => {
            Some("the robot is in hand-guiding mode; leave it first".into())
        }
        franka::RobotMode::AutomaticErrorRecovery | franka::RobotMode::Other => Some(format!(
            "the robot is not ready ({mode:?}); unlock the brakes and activate FCI in Desk"
        )),
    }
}

/// Gripper state shared with its thread without locks (f64 as bits).
#[derive(Default)]
struct GripperShared {
    width_bits: AtomicU64,
    grasped: AtomicBool,
    busy: AtomicBool,
    failures: AtomicU32,
    stop: AtomicBool,
}

type CommandQueue = heapless::spsc::Queue<GripperCommand, 8>;

/// The Franka Hand on its own thread: commands go in through a lock-free
/// queue, readings come back through atomics.
struct GripperBridge {
    commands: heapless::spsc::Producer<'static, GripperCommand>,
    shared: Arc<GripperShared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl GripperBridge {
    fn start(address: &str) -> Result<Self> {
        let gripper = Gripper::new(address).map_err(fci("gripper connect"))?;
        // The hand must know its width range: home once at start-up.
        gripper.homing().map_err(fci("gripper homing"))?;
        let shared = Arc::new(GripperShared::default());
        let first = gripper.read_once().map_err(fci("gripper read"))?;
        shared
            .width_bits
            .store(first.width.to_bits(), Ordering::Relaxed);
        // One queue for the process's life: leaked so both ends are 'static.
        let queue: &'static mut CommandQueue = Box::leak(Box::new(CommandQueue::new()));
        let (commands, mut pending) = queue.split();
        let worker = shared.clone();
        let thread = std::thread::Builder::new()
            .name("fci-gripper".into())
            .spawn(move || {
                // The hand's client waits on its own socket: below the
                // control loop, which must answer the robot every 1 ms.
                duqim_shared::sched::normal();
                while !worker.stop.load(Ordering::Relaxed) {
                    // Busy before the queue empties: no reading sees neither.
                    if pending.peek().is_some() {
                        worker.busy.store(true, Ordering::Relaxed);
                    }
                    if let Some(c) = pending.dequeue() {
                        let done = match GripperAction::try_from(c.action) {
                            Ok(GripperAction::Move) => gripper.move_gripper(c.width, c.speed),
                            Ok(GripperAction::Grasp) => gripper.grasp(
                                c.width,
                                c.speed,
                                c.force,
                                c.epsilon_inner,
                                c.epsilon_outer,
                            ),
                            Ok(GripperAction::Stop) => gripper.stop(),
                            Ok(GripperAction::Homing) => gripper.homing(),
                            Err(_) => Ok(false),
                        };
                        if !matches!(done, Ok(true)) && c.action != GripperAction::Grasp.code() {
                            worker.failures.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    match gripper.read_once() {
                        Ok(s) => {
                            worker
                                .width_bits
                                .store(s.width.to_bits(), Ordering::Relaxed);
                            worker.grasped.store(s.is_grasped, Ordering::Relaxed);
                        }
                        Err(_) => {
                            worker.failures.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    worker.busy.store(false, Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
            .map_err(|e| {
                ControllerError::Process(format!("cannot start the gripper thread: {e}"))
            })?;
        Ok(Self {
            commands,
            shared,
            thread: Some(thread),
        })
    }

    fn reading(&self) -> GripperReading {
        GripperReading {
            width: f64::from_bits(self.shared.width_bits.load(Ordering::Relaxed)),
            grasped: self.shared.grasped.load(Ordering::Relaxed),
            busy: self.shared.busy.load(Ordering::Relaxed) || !self.commands.is_empty(),
        }
    }
}

impl Drop for GripperBridge {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Per-cycle figures of the link: what FCI itself reports about the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FciCounters {
    /// States received.
    pub cycles: u64,
    /// Cycles the robot reported between states beyond one (lost packets).
    pub lost: u64,
    /// Lowest `control_command_success_rate` seen while commanding.
    pub min_success_rate: f64,
    /// Sum of the success rates (for the mean).
    pub success_rate_sum: f64,
    /// Gripper commands that failed, and gripper reads that failed.
    pub gripper_failures: u32,
}

/// The robot over FCI, commanded in torque.
pub struct FciLink {
    // Declared first: the motion ends before the connection it borrows.
    control: Option<ActiveTorqueControl<'static>>,
    robot: &'static Robot,
    gripper: Option<GripperBridge>,
    last_tau: [f64; 7],
    seq: u64,
    counters: FciCounters,
}

impl FciLink {
    /// Connects, refuses a robot that is not ready (a reflex is cleared only
    /// with `recover`), and starts torque control.
    pub fn connect(cfg: &FciConfig) -> Result<Self> {
        let options = RobotOptions::new(if cfg.realtime {
            RealtimeConfig::Enforce
        } else {
            RealtimeConfig::Ignore
        });
        // The connection lives as long as the process: leaked, so the torque
        // control handle that borrows it can sit beside it in this struct.
        let robot: &'static Robot = Box::leak(Box::new(
            Robot::with_options(&cfg.address, options).map_err(fci("connect"))?,
        ));
        let mut state = robot.read_once().map_err(fci("first state"))?;
        if state.robot_mode == franka::RobotMode::Reflex && cfg.recover {
            tracing::info!(
                "clearing the reflex ({}) as asked (--recover)",
                state.current_errors.names().join(", ")
            );
            robot
                .automatic_error_recovery()
                .map_err(fci("automatic error recovery"))?;
            state = robot.read_once().map_err(fci("state after recovery"))?;
        }
        if let Some(why) = refuse_mode(state.robot_mode, &state.current_errors) {
            return Err(ControllerError::RobotNotReady(why));
        }
        let gripper = if cfg.gripper {
            Some(GripperBridge::start(&cfg.address)?)
        } else {
            None
        };
        let control = robot
            .start_torque_control()
            .map_err(fci("start torque control"))?;
        Ok(Self {
            control: Some(control),
            robot,
            gripper,
            last_tau: [0.0; 7],
            seq: 0,
            counters: FciCounters {
                min_success_rate: 1.0,
                ..FciCounters::default()
            },
        })
    }

    /// The loop's figures so far.
    pub fn counters(&self) -> FciCounters {
        let mut c = self.counters;
        c.gripper_failures = self
            .gripper
            .as_ref()
            .map_or(0, |g| g.shared.failures.load(Ordering::Relaxed));
        c
    }

    /// The FCI version the robot speaks (10: FR3, 5: Panda).
    pub fn protocol_version(&self) -> u16 {
        self.robot.server_version()
    }
}

impl RobotLink for FciLink {
    fn receive_state(&mut self, _timeout: Duration) -> Result<Option<JointState>> {
        // FCI sends a state every millisecond; read_once blocks for it and a
        // silent robot is a network error, not a timeout.
        let control = self
            .control
            .as_mut()
            .ok_or_else(|| ControllerError::RobotNotReady("torque control has ended".into()))?;
        let (s, period) = control.read_once().map_err(fci("read state"))?;
        let stamp = monotonic_ns();
        self.seq += 1;
        let c = &mut self.counters;
        c.cycles += 1;
        let ms = period.as_millis();
        if c.cycles > 1 && ms > 1 {
            c.lost += ms - 1;
        }
        if c.cycles > 1 {
            c.min_success_rate = c.min_success_rate.min(s.control_command_success_rate);
            c.success_rate_sum += s.control_command_success_rate;
        }
        let g = self.gripper.as_ref().map_or(
            GripperReading {
                width: 0.0,
                grasped: false,
                busy: false,
            },
            GripperBridge::reading,
        );
        Ok(Some(joint_state(&s, self.seq, stamp, &g)))
    }

    fn send_torque(&mut self, command: &TorqueCommand) -> Result<()> {
        let control = self
            .control
            .as_mut()
            .ok_or_else(|| ControllerError::RobotNotReady("torque control has ended".into()))?;
        self.last_tau = command.tau;
        control
            .write_once(&Torques::new(command.tau))
            .map_err(fci("send torque"))
    }

    fn name(&self) -> &'static str {
        "fci"
    }

    fn robot_compensates_gravity(&self) -> bool {
        true
    }

    fn publishes_state(&self) -> bool {
        false
    }

    fn gripper(&mut self, command: &GripperCommand) -> Result<()> {
        command.validate()?;
        let bridge = self.gripper.as_mut().ok_or_else(|| {
            ControllerError::RobotNotReady(
                "the gripper is not connected (started without it)".into(),
            )
        })?;
        bridge.commands.enqueue(*command).map_err(|_| {
            ControllerError::RobotNotReady(
                "the gripper is still busy with earlier commands; wait".into(),
            )
        })
    }

    fn close(&mut self) -> Result<()> {
        // End the motion the way FCI expects: a last command marked finished.
        if let Some(mut control) = self.control.take() {
            control
                .write_once(&franka::motion_finished(Torques::new(self.last_tau)))
                .map_err(fci("finish motion"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
