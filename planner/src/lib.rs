//! `duqim-planner`: DUQIM-Net's action selection and grasp execution.
//!
//! - [`decision`]: Alg. 1 (grasp when H_max ≤ H_th, else view) and the baseline.
//! - [`views`]: reachable viewpoints and their information gain.
//! - [`association`]: matching objects across views before fusion (eq. 4).
//! - [`workcell`]: the cell's geometry and IK for the fixed poses.
//! - [`robot`]: motions, hand, camera and scene estimates over iceoryx2.
//! - [`episode`]: one bin-clearing episode (the loop that decides).
//! - [`skills`]: what the arm does: grasp, push, recover.
//! - [`score`]: the SCORER (ground truth, for the figures only).
//! - [`table`]: Table III from many episodes.
//! - [`latency`]: the live frame → estimate → decision latency probe.

pub mod association;
pub mod decision;
pub mod episode;
pub mod error;
pub mod latency;
pub mod robot;
pub mod score;
pub mod skills;
pub mod table;
pub mod views;
pub mod workcell;

pub use error::{PlannerError, Result};
