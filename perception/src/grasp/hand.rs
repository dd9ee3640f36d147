//! The Franka Hand against the height map: whether a top-down placement fits
//! (pads inside the bin or above its rim and free down to their tips, housing
//! clear of what is under it) and its message form. The analytic detector and
//! the grasp network's decoder both go through here, so both propose only
//! grasps the hand can make.

use duqim_shared::msg::{GraspCandidate, Pose};
use duqim_shared::panda::limits::{
    self, FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH, FINGERTIP_BELOW_TCP, HAND_BODY_ABOVE_TCP,
    HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH,
};
use glam::{DAffine3, DMat3, DVec2, DVec3};

use super::{GraspConfig, HeightMap};
use crate::frame::FrameView;

/// Why the hand does not fit a placement, in the order [`hand_fits`] checks:
/// what a grasp search that found nothing reports for each object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Misfit {
    /// The grasp pixel has no depth reading, or its angle does not map onto the base frame.
    Unseen,
    /// The grasp pixel sees a surface lower than the fingertips could reach
    /// on the top beside it: the pixel lies off the object, and the pads
    /// would close on its edge.
    BesideTop,
    /// A pad's outer face would cross a wall of the bin below its rim.
    PadOutsideBin,
    /// Something stands above the fingertips where a pad comes down.
    PadOnSomething,
    /// The housing reaches over a wall lower than the rim.
    HousingBelowRim,
    /// Something stands higher than the housing's underside under it.
    HousingOnSomething,
}

impl Misfit {
    /// Every reason, in check order.
    pub const ALL: [Misfit; 6] = [
        Misfit::Unseen,
        Misfit::BesideTop,
        Misfit::PadOutsideBin,
        Misfit::PadOnSomething,
        Misfit::HousingBelowRim,
        Misfit::HousingOnSomething,
    ];

    /// A short name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Misfit::Unseen => "unseen",
            Misfit::BesideTop => "pixel beside the top",
            Misfit::PadOutsideBin => "pad outside the bin",
            Misfit::PadOnSomething => "pad on something",
            Misfit::HousingBelowRim => "housing below the rim",
            Misfit::HousingOnSomething => "housing on something",
        }
    }
}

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
/// [`limits::GRASP_OPENING_MARGIN`] wider) inside the bin or above its rim, free of
/// anything above the tips, and the housing clear of everything under it (the
/// rim where it reaches over a wall). Returns the highest surface seen under the pads
/// (`f64::MIN` if none was seen) and the smaller of the pads' seen fractions,
/// or the first check that failed.
pub(crate) fn hand_fits(
    map: &HeightMap,
    centre: DVec2,
    a: DVec2,
    width: f64,
    tip_z: f64,
    cfg: &GraspConfig,
) -> Result<(f64, f64), Misfit> {
    let across = a.perp();
    let opening = limits::opening(width);
    // The bin is part of the cell, known without seeing it: pads whose
    // outer faces would cross a wall below the rim are not tried (a wall
    // hidden behind the object reads as free in the height map).
    if !cfg.bin.pads_clear(centre, a, opening, tip_z) {
        return Err(Misfit::PadOutsideBin);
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
            return Err(Misfit::PadOnSomething);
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
        return Err(Misfit::HousingBelowRim);
    }
    if !map.all_below(
        centre,
        a,
        (HAND_BODY_HALF_LENGTH + 0.005, HAND_BODY_HALF_WIDTH + 0.005),
        housing - cfg.clearance,
    ) {
        return Err(Misfit::HousingOnSomething);
    }
    Ok((floor, worst_known))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The bin's floor (z = 0.01) seen everywhere inside its walls, with a
    /// 5 × 5 cm block `tall` metres tall centred at `block` if given.
    fn bin_map(block: Option<DVec2>, tall: f64) -> HeightMap {
        let bin = GraspConfig::default().bin;
        let lo = bin.centre.truncate() - DVec2::new(bin.half_inner[0], bin.half_inner[1]);
        let (nx, ny) = (
            (2.0 * bin.half_inner[0] / 0.003) as usize,
            (2.0 * bin.half_inner[1] / 0.003) as usize,
        );
        HeightMap::from_fn(lo, 0.003, (nx, ny), |p| {
            let on_block = block.is_some_and(|b| (p - b).abs().max_element() < 0.025);
            bin.centre.z + if on_block { tall } else { 0.0 }
        })
    }

    #[test]
    fn each_misfit_names_the_first_check_that_failed() {
        let cfg = GraspConfig::default();
        let mid = cfg.bin.centre.truncate();
        let floor = cfg.bin.centre.z;
        let (width, tip) = (0.04, floor + 0.02);
        // An empty bin's middle: the hand fits, the pads over the floor.
        let (under, seen) =
            hand_fits(&bin_map(None, 0.0), mid, DVec2::X, width, tip, &cfg).unwrap();
        assert!(
            (under - floor).abs() < 1e-6 && seen > 0.99,
            "{under} {seen}"
        );
        // Closing towards the near wall, 2 cm from it: a pad would cross it.
        let wall = DVec2::new(cfg.bin.centre.x - cfg.bin.half_inner[0] + 0.02, 0.0);
        assert_eq!(
            hand_fits(&bin_map(None, 0.0), wall, DVec2::X, width, tip, &cfg),
            Err(Misfit::PadOutsideBin)
        );
        // The same with the fingertips above the rim: the pads pass over it.
        let over = cfg.bin.rim_z() + 0.005;
        assert!(hand_fits(&bin_map(None, 0.0), wall, DVec2::X, width, over, &cfg).is_ok());
        // Along the wall instead, deep: the housing reaches over the rim below it.
        assert_eq!(
            hand_fits(
                &bin_map(None, 0.0),
                wall,
                DVec2::Y,
                width,
                floor + 0.004,
                &cfg
            ),
            Err(Misfit::HousingBelowRim)
        );
        // A block where a pad comes down.
        let pad = mid + DVec2::X * (0.5 * (width + limits::GRASP_OPENING_MARGIN) + 0.005);
        assert_eq!(
            hand_fits(
                &bin_map(Some(pad + DVec2::X * 0.02), 0.04),
                mid,
                DVec2::X,
                width,
                tip,
                &cfg
            ),
            Err(Misfit::PadOnSomething)
        );
        // A block 10 cm tall beside the grasp: under the housing, clear of the pads.
        let beside = bin_map(Some(mid + DVec2::Y * 0.045), 0.1);
        assert_eq!(
            hand_fits(&beside, mid, DVec2::X, width, tip, &cfg),
            Err(Misfit::HousingOnSomething)
        );
        assert_eq!(Misfit::ALL.len(), 6);
        assert!(Misfit::ALL.windows(2).all(|w| w[0] < w[1]));
    }
}
