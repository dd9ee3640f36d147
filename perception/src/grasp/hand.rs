//! The Franka Hand against the height map: whether a top-down placement fits
//! (pads inside the bin and free down to their tips, housing clear of what is
//! under it) and its message form. The analytic detector and the grasp
//! network's decoder both go through here, so both propose only grasps the
//! hand can make.

use duqim_shared::msg::{GraspCandidate, Pose};
use duqim_shared::panda::limits::{
    FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH, FINGERTIP_BELOW_TCP, GRASP_OPENING_MARGIN,
    GRIPPER_MAX_WIDTH, HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH,
};
use glam::{DAffine3, DMat3, DVec2, DVec3};

use super::{GraspConfig, HeightMap};
use crate::frame::FrameView;

/// One feasible finger placement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placement {
    /// Grasp centre (base xy).
    pub centre: DVec2,
    /// Horizontal unit closing direction.
    pub closing: DVec2,
    /// Fingertip height (m).
    pub tip_z: f64,
    /// Highest surface seen under the pads (m).
    pub support: f64,
    /// Commanded width (m).
    pub width: f64,
    /// Quality in [0, 1].
    pub quality: f64,
}

/// Whether the Franka Hand fits a top-down grasp at `centre` (base xy)
/// closing along `a` with `width`, fingertips at `tip_z`: both pads (opened
/// [`GRASP_OPENING_MARGIN`] wider) inside the bin and free of anything above
/// the tips, and the housing clear of everything under it (the rim where it
/// reaches over a wall). Returns the highest surface seen under the pads
/// (`f64::MIN` if none was seen) and the smaller of the pads' seen fractions.
pub(crate) fn hand_fits(
    map: &HeightMap,
    centre: DVec2,
    a: DVec2,
    width: f64,
    tip_z: f64,
    cfg: &GraspConfig,
) -> Option<(f64, f64)> {
    let across = a.perp();
    let opening = (width + GRASP_OPENING_MARGIN).min(GRIPPER_MAX_WIDTH);
    // The bin is part of the cell, known without seeing it: pads whose
    // outer faces would cross a wall are not tried (a wall hidden
    // behind the object reads as free in the height map).
    if !cfg.bin.pads_inside(centre, a, opening) {
        return None;
    }
    // Each pad: its thickness beyond the opening, its width across, 2 mm slack.
    let mut worst_known: f64 = 1.0;
    let mut floor = f64::MIN;
    for side in [-1.0, 1.0] {
        let c = centre + a * side * (0.5 * opening + 0.5 * FINGER_PAD_THICKNESS);
        let (z, known) = map.max_in(
            c,
            a,
            0.5 * FINGER_PAD_THICKNESS + 0.002,
            0.5 * FINGER_PAD_WIDTH + 0.002,
        );
        if known > 0.0 && z > tip_z - cfg.clearance {
            return None;
        }
        floor = floor.max(z);
        worst_known = worst_known.min(known);
    }
    // The hand's housing comes down to HAND_BODY_ABOVE_TCP over the TCP;
    // where it reaches over a wall it must clear the rim.
    let housing = tip_z + FINGERTIP_BELOW_TCP + HAND_BODY_ABOVE_TCP;
    let over_wall = [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
        .into_iter()
        .any(|(u, v)| {
            let corner = centre
                + a * u * (HAND_BODY_HALF_LENGTH + 0.005)
                + across * v * (HAND_BODY_HALF_WIDTH + 0.005);
            !cfg.bin.contains_xy(corner.extend(0.0), 0.0)
        });
    if over_wall && housing < cfg.bin.rim_z() + cfg.clearance {
        return None;
    }
    map.all_below(
        centre,
        a,
        (HAND_BODY_HALF_LENGTH + 0.005, HAND_BODY_HALF_WIDTH + 0.005),
        housing - cfg.clearance,
    )
    .then_some((floor, worst_known))
}

/// The message form of a placement: TCP pose (z down, y along the closing
/// direction) and its pixel and image angle.
pub(crate) fn candidate(
    frame: &FrameView<'_>,
    p: &Placement,
    object: i32,
) -> Option<GraspCandidate> {
    let z = DVec3::NEG_Z;
    let y = DVec3::new(p.closing.x, p.closing.y, 0.0);
    let x = y.cross(z);
    let tcp_z = p.tip_z + FINGERTIP_BELOW_TCP;
    let position = DVec3::new(p.centre.x, p.centre.y, tcp_z);
    let pose = DAffine3::from_mat3_translation(DMat3::from_cols(x, y, z), position);
    let camera_inv = frame.camera().inverse();
    let pc = camera_inv.transform_point3(position);
    let pa = camera_inv.transform_point3(position + 0.02 * y);
    let (u, v) = frame.header().intrinsics.project(pc)?;
    let (ua, va) = frame.header().intrinsics.project(pa)?;
    let mut angle = (va - v).atan2(ua - u);
    if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    } else if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    }
    Some(GraspCandidate {
        pose: Pose::from_affine(&pose),
        u: u as f32,
        v: v as f32,
        angle: angle as f32,
        width: p.width as f32,
        quality: p.quality as f32,
        object,
        standoff: (tcp_z - p.support).max(0.0) as f32,
        _pad: 0,
    })
}
