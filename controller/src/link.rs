//! The robot link: what plays the robot, behind one interface, chosen at
//! start-up, so the control code does not change when hardware is swapped in.
//!
//! [`SimLink`] talks to `duqim-sim` over iceoryx2 (either clock: the simulator
//! decides). [`crate::fci::FciLink`] (`--robot fci`, feature `fci`) drives a
//! real Franka through the same trait.

use std::time::{Duration, Instant};

use duqim_shared::msg::{GripperCommand, JointState, TorqueCommand};
use duqim_shared::services::{self, Ipc, ipc};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::{ControllerError, Result};
use crate::wait::{self, Woken};

/// Anything that plays the robot: states in, torques out.
pub trait RobotLink {
    /// The next state, busy-polling up to `timeout`; `None` when none came.
    fn receive_state(&mut self, timeout: Duration) -> Result<Option<JointState>>;
    /// Sends the torque command answering a state.
    fn send_torque(&mut self, command: &TorqueCommand) -> Result<()>;
    /// A short name for logs and reports.
    fn name(&self) -> &'static str;
    /// True when the robot removes gravity itself (FCI torques are
    /// gravity-free); the control law then leaves out g(q).
    fn robot_compensates_gravity(&self) -> bool {
        false
    }
    /// True when the robot side publishes its states for the other processes
    /// (the simulator does); otherwise the controller republishes them.
    fn publishes_state(&self) -> bool {
        true
    }
    /// The local process that plays the robot and sends the states, for the
    /// controller to watch (the simulator); `None` for a robot whose link
    /// watches itself (FCI).
    fn state_peer(&self) -> Option<crate::liveness::Peer> {
        None
    }
    /// Passes a gripper command on, where the link owns the gripper (FCI);
    /// the simulator takes gripper commands itself.
    fn gripper(&mut self, _command: &GripperCommand) -> Result<()> {
        Err(ControllerError::RobotNotReady(format!(
            "the {} link takes no gripper commands from the controller",
            self.name()
        )))
    }
    /// Ends control cleanly (FCI: a last command marked finished).
    fn close(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Which link to build (the `--robot` option).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LinkKind {
    /// `duqim-sim` over iceoryx2.
    Sim,
    /// A Franka over the Franka Control Interface.
    Fci,
}

/// The simulator over iceoryx2 shared memory.
pub struct SimLink {
    state: Subscriber<Ipc, JointState, ()>,
    torque: Publisher<Ipc, TorqueCommand, ()>,
    /// Sleeping: wait on the simulator's "state out" event between ticks;
    /// `None` spins.
    wake: Option<Listener<Ipc>>,
    /// Lockstep, sleeping: say "answered" with ours, so that the simulator
    /// can sleep too.
    answered: Option<Notifier<Ipc>>,
}

/// How long a sleeping sim link spins for a state before it sleeps on the
/// simulator's event (a lockstep physics step takes about 0.1 ms).
const SPIN_FOR_STATE: Duration = Duration::from_micros(10);

impl SimLink {
    /// Opens the robot services under `prefix` on `node`: spinning for each
    /// state, or with `sleep` sleeping between the simulator's steps, woken by
    /// the event it sends with each state, so that the controller leaves the
    /// core to others between ticks. `lockstep`: the simulator waits for our
    /// torque; a sleeping link then also says "answered" with an event, so
    /// that a lockstep pair takes about one core, not two.
    pub fn open(node: &Node<Ipc>, prefix: &str, sleep: bool, lockstep: bool) -> Result<Self> {
        let wake = if sleep {
            Some(services::listener(node, prefix, &services::STATE_READY)?)
        } else {
            None
        };
        let answered = if sleep && lockstep {
            Some(services::notifier(node, prefix, &services::TORQUE_READY)?)
        } else {
            None
        };
        Ok(Self {
            state: services::subscriber(node, prefix, &services::PANDA_STATE)?,
            torque: services::publisher(node, prefix, &services::TORQUE_COMMAND)?,
            wake,
            answered,
        })
    }
}

/// Sleeps until `listener` has a notification or `timeout` passes, and takes
/// what it has; false when a signal cut the sleep short.
///
/// Not iceoryx2's `timed_wait`: it sleeps in `recv` with `SO_RCVTIMEO`,
/// which the kernel counts in jiffies, so a 1 ms wait lasted 6–8 ms here
/// (HZ 250), and a controller starved of states saw its stale cycles, and a
/// dead peer, that much later. `ppoll(2)` on the listener's socket sleeps on
/// a high-resolution timer.
fn wait_readable(listener: &Listener<Ipc>, timeout: Duration) -> Result<bool> {
    // SAFETY: the listener owns the descriptor for as long as it lives, and
    // it outlives this call; ppoll only reads it.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let woken = wait::wait(&mut [wait::readable(fd)], timeout).map_err(|e| {
        ControllerError::Process(format!("waiting for the simulator's state event: {e}"))
    })?;
    match woken {
        Woken::Interrupted => return Ok(false),
        Woken::TimedOut => {}
        Woken::Ready(_) => match listener.try_wait(|_| {}) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(ipc("state event take")(e).into()),
        },
    }
    Ok(true)
}

impl RobotLink for SimLink {
    fn receive_state(&mut self, timeout: Duration) -> Result<Option<JointState>> {
        let start = Instant::now();
        loop {
            // Only the newest state matters: answer it, drop what we missed.
            let mut newest = None;
            while let Some(s) = self.state.receive().map_err(ipc("state receive"))? {
                newest = Some(*s.payload());
            }
            if newest.is_some() {
                return Ok(newest);
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Ok(None);
            }
            match &self.wake {
                Some(listener) if waited >= SPIN_FOR_STATE => {
                    // Notifications latch: one sent since the look above
                    // ends this wait at once.
                    if !wait_readable(listener, timeout - waited)? {
                        // A signal cut the sleep short: no state yet, and the
                        // process loop tells a stop from a SIGCONT.
                        return Ok(None);
                    }
                }
                _ => core::hint::spin_loop(),
            }
        }
    }

    fn send_torque(&mut self, command: &TorqueCommand) -> Result<()> {
        let sample = self.torque.loan_uninit().map_err(ipc("loan torque"))?;
        sample
            .write_payload(*command)
            .send()
            .map_err(ipc("send torque"))?;
        if let Some(answered) = &self.answered {
            answered.notify().map_err(ipc("torque event notify"))?;
        }
        Ok(())
    }

    fn name(&self) -> &'static str {
        "sim"
    }

    fn state_peer(&self) -> Option<crate::liveness::Peer> {
        Some(crate::liveness::SIMULATOR)
    }
}
