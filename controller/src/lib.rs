//! `duqim-controller`: the 1 kHz Panda joint controller.
//!
//! - [`law`]: joint impedance with gravity (and inertia feed-forward) from
//!   `duqim_shared::panda`, torque saturation and Franka's rate limit.
//! - [`trajectory`]: ruckig motions computed on a worker and sampled into
//!   preallocated segments, so the tick never allocates.
//! - [`controller`]: the tick, motion requests, guards and watchdogs.
//! - [`link`]: the robot link, chosen at start-up: the simulator over
//!   iceoryx2, or (feature `fci`) [`fci`], a Franka over FCI with franka-rs.
//! - [`liveness`]: the planner and the simulator watched through pidfds, so
//!   that the arm holds within a cycle of one disappearing.
//! - [`node`]: the process loop: ports, tick, requests, status, the bridge.
//! - [`rehearsal`] (feature `fci`): the hardware-in-the-loop scenarios.
//! - [`stats`]: tick-time and latency histograms.

pub mod controller;
pub mod error;
#[cfg(feature = "fci")]
pub mod fci;
pub mod law;
pub mod link;
pub mod liveness;
pub mod node;
#[cfg(feature = "fci")]
pub mod rehearsal;
pub mod stats;
pub mod trajectory;
mod wait;

pub use error::{ControllerError, Result};
