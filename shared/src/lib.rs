//! Contracts and math shared by every DUQIM-Net process.
//!
//! This crate holds no process logic. It is the one place where the processes
//! (`duqim-sim`, `duqim-controller`, `duqim-perception`, `duqim-planner`) agree:
//!
//! - [`msg`]: every payload that crosses a process boundary, as fixed-size
//!   `#[repr(C)]` + [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend) types.
//! - [`services`]: every iceoryx2 service, with its versioned name, payload and QoS.
//! - [`adjacency`]: the paper's matrix algebra (eqs. 3, 4, 7, moments, relations).
//! - [`grasp`]: top-down grasps between the image and the base frame (grasp maps).
//! - [`panda`]: the Franka Emika Panda model (kinematics, dynamics, limits, IK).
//! - [`workcell`]: the bin and the drop-off box.
//! - [`exit`]: the exit codes every binary uses; [`logging`]: how every process logs.
//! - [`report`]: the percentiles and table rows every latency figure is reported with.
//!
//! Conventions, everywhere: SI units and radians; the base frame is `panda_link0`
//! with z up; poses are "child expressed in parent" (`base_T_child`); quaternions
//! are stored `[x, y, z, w]`; stamps are nanoseconds of a monotonic clock (the
//! simulator's clock in lockstep mode).

pub mod adjacency;
pub mod clock;
pub mod error;
pub mod exit;
pub mod grasp;
pub mod logging;
pub mod msg;
pub mod panda;
pub mod report;
pub mod sched;
pub mod services;
pub mod validate;
pub mod workcell;

pub use error::{Error, Result};

/// The most objects one scene estimate, matrix or ground-truth message holds.
pub const MAX_OBJECTS: usize = 32;

/// The things most users of the crate need.
pub mod prelude {
    pub use crate::MAX_OBJECTS;
    pub use crate::adjacency::{Adjacency, Posterior, Relation};
    pub use crate::error::{Error, Result};
    pub use crate::msg::*;
    pub use crate::panda::{JOINTS, Joints, PandaModel};
    pub use crate::services::ServiceSpec;
}
