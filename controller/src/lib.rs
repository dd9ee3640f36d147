//! `duqim-controller`: the 1 kHz Panda joint controller.
//!
//! - [`law`]: joint impedance with gravity (and inertia feed-forward) from
//!   `duqim_shared::panda`, torque saturation and Franka's rate limit.
//! - [`trajectory`]: ruckig motions computed on a worker and sampled into
//!   preallocated segments, so the tick never allocates.
//! - [`controller`]: the tick, motion requests, guards and watchdogs.
//! - [`link`]: the robot link: the simulator over iceoryx2 now, a Franka FCI
//!   link later, chosen at start-up.
//! - [`stats`]: tick-time and latency histograms.

pub mod controller;
pub mod error;
pub mod law;
pub mod link;
pub mod stats;
pub mod trajectory;

pub use error::{ControllerError, Result};
