//! The Franka Emika Panda, from Franka's published data: modified (Craig) DH
//! parameters, limits, link inertias (Gaz et al. 2019, as in franka_ros'
//! `inertial.yaml`), forward kinematics, Jacobian, Newton–Euler dynamics and IK.
//!
//! Frames: `base` = `panda_link0` (z up); link frame `i` is DH frame `i`, whose
//! z axis is joint `i`'s axis; `flange` = `panda_link8`; `tcp` = the Franka
//! Hand's tool centre point, 0.1034 m beyond the flange and turned −45° about z
//! (fingers close along TCP y). Computation is in `f64`.

mod dynamics;
mod ik;
mod kinematics;
pub mod limits;

pub use dynamics::{Inertial, PandaModel};
pub use ik::{IkConfig, IkSolution, solve_ik};
pub use kinematics::{
    CAMERA_IN_TCP, DH, FLANGE_D, Jacobian, LinkPoses, TCP_D, TCP_YAW, camera_pose,
    flange_to_camera, flange_to_tcp, forward, jacobian, tcp_pose,
};

/// Degrees of freedom of the arm.
pub const JOINTS: usize = 7;

/// One value per joint.
pub type Joints = [f64; JOINTS];

/// Franka's "ready" pose (Desk, franka_ros' `ready` / MoveIt's `ready`).
pub const READY: Joints = [
    0.0,
    -core::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * core::f64::consts::FRAC_PI_4,
    0.0,
    core::f64::consts::FRAC_PI_2,
    core::f64::consts::FRAC_PI_4,
];

/// Standard gravity (m/s²), acting along −z of the base frame.
pub const GRAVITY: f64 = 9.81;
