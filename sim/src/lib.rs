//! `duqim-sim`: the rapier3d stand-in for the Panda, its bins and its camera.
//!
//! Module tree:
//! - [`scene`]: object catalogue, the TOML scene format and the seeded
//!   generators of the two experiment families (orderly stacks, random piles).
//! - [`camera`]: the eye-in-hand RGB-D camera (ray casting, shading, noise).
//! - `frames`: camera frames rendered straight into the camera service's
//!   loans, on the loop in lockstep and on a camera thread in realtime.
//! - [`grasp_labels`]: per-pixel grasp labels from ground truth (data sets only).
//! - [`world`]: the physics world (table, bin, drop-off box, objects) and its
//!   ground truth (direct-support graph from contacts, events).
//!
//! Only the scorer and the labelled oracle may read ground truth; every other
//! process sees what a real robot would.

pub mod camera;
pub mod dataset;
pub mod error;
mod frames;
pub mod grasp_labels;
pub mod probe;
pub mod scene;
pub mod server;
pub mod world;

#[cfg(test)]
mod testing;

pub use error::{Result, SimError};
