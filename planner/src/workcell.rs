//! Where things are: the bin, the drop-off box and the arm's fixed poses.
//!
//! The cell's geometry is the shared contract ([`duqim_shared::workcell`]);
//! this module adds the arm's poses in it.

use duqim_shared::msg::look_at;
use duqim_shared::panda::{self, IkConfig, Joints, READY};
use duqim_shared::workcell::CARRY_ABOVE_WALLS;
use glam::{DAffine3, DMat3, DVec3};

use crate::error::{PlannerError, Result};

pub use duqim_shared::workcell::{Container, Workcell};

/// A TCP pose pointing straight down at `p`, fingers closing along `closing`.
pub fn top_down(p: DVec3, closing: DVec3) -> DAffine3 {
    let z = DVec3::NEG_Z;
    let y = DVec3::new(closing.x, closing.y, 0.0).normalize_or(DVec3::Y);
    DAffine3::from_mat3_translation(DMat3::from_cols(y.cross(z), y, z), p)
}

/// IK settings: solutions stay 0.05 rad inside the joint limits, well clear
/// of the controller's limit guard.
pub fn ik_config() -> IkConfig {
    IkConfig {
        limit_margin: 0.05,
        ..IkConfig::default()
    }
}

/// IK for a TCP pose, trying the gripper's two symmetric yaws (0 and π about
/// the approach); returns the solution closest to `seed`.
pub fn solve_tcp(target: &DAffine3, seed: &Joints) -> Result<Joints> {
    let cfg = ik_config();
    let flipped = *target * DAffine3::from_rotation_z(core::f64::consts::PI);
    let mut best: Option<(f64, Joints)> = None;
    for t in [target, &flipped] {
        if let Ok(sol) = panda::solve_ik(t, seed, &cfg) {
            let d: f64 = sol.q.iter().zip(seed).map(|(a, b)| (a - b).abs()).sum();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, sol.q));
            }
        }
    }
    best.map(|b| b.1).ok_or_else(|| {
        PlannerError::Unreachable(format!(
            "no IK solution for the TCP at {:?}",
            target.translation.to_array()
        ))
    })
}

/// Joints that put the camera at `eye` looking at `target`.
pub fn camera_joints(eye: DVec3, target: DVec3, seed: &Joints) -> Result<Joints> {
    let camera = look_at(eye, target);
    let tcp = camera * panda::flange_to_camera().inverse() * panda::flange_to_tcp();
    panda::solve_ik(&tcp, seed, &ik_config())
        .map(|s| s.q)
        .map_err(|_| PlannerError::Unreachable(format!("no IK solution for a camera at {eye}")))
}

/// The fixed poses of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poses {
    /// The camera looks down into the bin from above.
    pub observe: Joints,
    /// The TCP above the drop-off box.
    pub drop: Joints,
}

impl Poses {
    /// Solves the fixed poses for `cell`.
    pub fn new(cell: &Workcell) -> Result<Self> {
        let c = cell.bin.centre;
        let observe = camera_joints(c + DVec3::new(-0.05, 0.0, 0.52), c, &READY)?;
        let d = cell.drop_off.centre
            + DVec3::new(0.0, 0.0, cell.drop_off.wall_height + CARRY_ABOVE_WALLS);
        // Seeded from where every carry starts, over the bin: seeded from
        // READY, a 38 × 34 cm tote's drop pose fell on the other wrist branch
        // and each carry turned joint 7 by 3.4 rad, swinging the object out
        // of the fingers (drops in the carry 1 -> 6 in 20 dev episodes).
        let drop = solve_tcp(&top_down(d, DVec3::Y), &observe)?;
        Ok(Self { observe, drop })
    }
}
