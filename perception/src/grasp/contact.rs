//! Where the pads meet the object: a parallel grasp holds a curved object
//! only if the pads reach its widest section. Closed above it (on the
//! shoulder of a lying bottle or can), the pads press on a surface that faces
//! upwards, squeeze the object down and out, and the grasp slips in the lift
//! or drops in the carry. In the simulator (`sim/examples/grasp_probe.rs`, a
//! lying 46 mm bottle, 40 N) a grasp held through lift and carry when the
//! fingertips were 1 mm or more below the widest section and failed from
//! 5 mm above it; the pads' 44 mm length leaves the depth free below it.
//!
//! Seen from above, the widest section is where the surface turns vertical,
//! which no camera above sees directly. The profile across the grasp tells it
//! apart: a flat top keeps its height out to the edge (a box: any depth
//! reaches its vertical side), while a profile that falls away towards its
//! edge is curved, and a round section's widest point lies as far below its
//! top as its edge lies from its middle.

use duqim_shared::panda::limits;
use glam::{DVec2, DVec3};

use crate::frame::FrameView;

/// Half width (m) of the strip along the closing line whose depth readings
/// make the profile.
const STRIP: f64 = 0.002;
/// A height change (m) between neighbouring readings larger than this leaves
/// the object (onto what lies under or beside it).
const JUMP: f64 = 0.006;
/// Readings farther apart than this (m) along the line: the edge is hidden.
const GAP: f64 = 0.004;
/// A profile falling by more than this fraction of its half width from the
/// top to its edge is taken for a curved one.
const CURVED: f64 = 0.25;
/// The fingertips may end this much (m) above the estimated widest section:
/// the estimate's own error at 320×240 and 45 cm is about a pixel (1.5 mm).
pub(crate) const WIDEST_TOLERANCE: f64 = 0.002;

/// How far (m) above the widest section the factor of [`widest_factor`]
/// falls to [`SHOULDER_QUALITY`].
const SHOULDER_SPAN: f64 = 0.01;
/// The quality factor of a grasp closing on the shoulder, well above the
/// widest section: tried only when nothing better is offered (a lying bottle
/// wedged between neighbours has no other), since it fails more often than not.
pub(crate) const SHOULDER_QUALITY: f64 = 0.15;

/// The quality factor of fingertips at `tip_z` on the object whose top is
/// `top`, grasped at `centre` closing along `a` with `width`: 1 where they
/// reach its widest section (or the frame cannot tell), falling linearly to
/// [`SHOULDER_QUALITY`] [`SHOULDER_SPAN`] above it.
pub(crate) fn widest_factor(
    frame: &FrameView<'_>,
    centre: DVec2,
    a: DVec2,
    width: f64,
    top: f64,
    tip_z: f64,
) -> f64 {
    let opening = limits::opening(width);
    widest_height(frame, centre, a, top, 0.5 * opening).map_or(1.0, |w| {
        let above = (tip_z - w - WIDEST_TOLERANCE).max(0.0);
        (1.0 - (1.0 - SHOULDER_QUALITY) * above / SHOULDER_SPAN).max(SHOULDER_QUALITY)
    })
}

/// Farthest (m) along the pads' width the object's length is looked for.
const LENGTH_REACH: f64 = 0.10;
/// The quality factor of a grasp at one end of a long object.
pub(crate) const END_QUALITY: f64 = 0.3;

/// The quality factor of a grasp at `centre` closing along `a` on the object
/// whose top is `top`, for where it holds the object along its length (the
/// pads' width direction): 1 at the middle, falling linearly to
/// [`END_QUALITY`] at an end. Held off its middle, a long object turns about
/// the closing axis in the lift, and pads on a round one resist that little
/// (`sim/examples/grasp_probe.rs`: a lying bottle held 4 cm off its middle
/// turned in the lift and was lost in one carry of three, held at its
/// middle in all). 1 where the frame cannot tell, or where the object is no
/// longer than the pads are wide.
pub(crate) fn balance_factor(frame: &FrameView<'_>, centre: DVec2, a: DVec2, top: f64) -> f64 {
    let along = a.perp();
    let Some(profile) = profile(frame, centre, along, top, LENGTH_REACH) else {
        return 1.0;
    };
    let reach = |s: f64| {
        let mut pts: Vec<(f64, f64)> = profile
            .iter()
            .map(|&(x, z)| (s * x, z))
            .filter(|&(x, _)| x >= -0.5 * GAP)
            .collect();
        pts.sort_by(|p, q| p.0.total_cmp(&q.0));
        connected_end(&pts, top).map(|(x, _)| x.max(0.0))
    };
    let (Some(plus), Some(minus)) = (reach(1.0), reach(-1.0)) else {
        return 1.0;
    };
    let half = 0.5 * (plus + minus);
    if half <= 0.5 * duqim_shared::panda::limits::FINGER_PAD_WIDTH {
        return 1.0;
    }
    let off = (0.5 * (plus - minus)).abs() / half;
    (1.0 - (1.0 - END_QUALITY) * off).clamp(END_QUALITY, 1.0)
}

/// The last reading `(distance out, height)` of the surface connected to the
/// top, from readings sorted outwards: `None` if none is near the top.
fn connected_end(pts: &[(f64, f64)], top: f64) -> Option<(f64, f64)> {
    let mut last: Option<(f64, f64)> = None;
    for &(x, z) in pts {
        match last {
            None if (z - top).abs() <= JUMP => last = Some((x, z)),
            None => {}
            Some((lx, lz)) => {
                if x - lx > GAP || (z - lz).abs() > JUMP {
                    break;
                }
                last = Some((x, z));
            }
        }
    }
    last
}

/// The height (m) of the object's widest section on the line through
/// `centre` along the unit closing direction `a`, within `reach` of the
/// centre: the lower of the two sides'. `top` is the object's top there.
/// `None` where the frame shows too little of the line to tell.
pub(crate) fn widest_height(
    frame: &FrameView<'_>,
    centre: DVec2,
    a: DVec2,
    top: f64,
    reach: f64,
) -> Option<f64> {
    let profile = profile(frame, centre, a, top, reach)?;
    let side = |s: f64| {
        let mut pts: Vec<(f64, f64)> = profile
            .iter()
            .map(|&(x, z)| (s * x, z))
            .filter(|&(x, _)| x >= -0.5 * GAP)
            .collect();
        pts.sort_by(|p, q| p.0.total_cmp(&q.0));
        widest_on_side(&pts, top)
    };
    match (side(1.0), side(-1.0)) {
        (Some(l), Some(r)) => Some(l.min(r)),
        (l, r) => l.or(r),
    }
}

/// One side's widest height from its readings `(distance out, height)`,
/// sorted outwards: walk out while the surface stays connected, then judge
/// the part walked.
fn widest_on_side(pts: &[(f64, f64)], top: f64) -> Option<f64> {
    let (edge, edge_z) = connected_end(pts, top)?;
    let half = edge.max(0.0);
    let fall = top - edge_z;
    Some(if fall > CURVED * half {
        // Round: the widest point as far below the top as the edge is out.
        edge_z.min(top - half)
    } else {
        edge_z
    })
}

/// The readings within [`STRIP`] of the line, as (signed distance along `a`,
/// height), from the pixels around where the line's middle projects.
fn profile(
    frame: &FrameView<'_>,
    centre: DVec2,
    a: DVec2,
    top: f64,
    reach: f64,
) -> Option<Vec<(f64, f64)>> {
    let h = frame.header();
    let camera = *frame.camera();
    let inv = camera.inverse();
    let mid = DVec3::new(centre.x, centre.y, top);
    let (u0, v0) = h.intrinsics.project(inv.transform_point3(mid))?;
    // The window covers the line at the top's height with room for parallax
    // down to the bin floor.
    let radius = [a, -a, a.perp(), -a.perp()]
        .iter()
        .filter_map(|d| {
            let p = mid + (*d * reach).extend(0.0);
            let (u, v) = h.intrinsics.project(inv.transform_point3(p))?;
            Some((u - u0).hypot(v - v0))
        })
        .fold(0.0, f64::max)
        * 1.5
        + 4.0;
    let (w, hgt) = (frame.width() as f64, frame.height() as f64);
    let clamp = |x: f64, hi: f64| x.clamp(0.0, hi - 1.0) as usize;
    let (ulo, uhi) = (clamp(u0 - radius, w), clamp(u0 + radius, w));
    let (vlo, vhi) = (clamp(v0 - radius, hgt), clamp(v0 + radius, hgt));
    let across = a.perp();
    let mut out = Vec::new();
    for v in vlo..=vhi {
        for u in ulo..=uhi {
            let Some(p) = frame.point(u, v) else {
                continue;
            };
            let d = p.truncate() - centre;
            let x = d.dot(a);
            if d.dot(across).abs() <= STRIP && x.abs() <= reach {
                out.push((x, p.z));
            }
        }
    }
    (out.len() >= 4).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extent_ends_where_the_surface_drops() {
        let mut pts: Vec<(f64, f64)> = (0..30).map(|k| (k as f64 * 0.0015, 0.045)).collect();
        pts.push((0.046, 0.01));
        pts.push((0.05, 0.045));
        let (e, z) = connected_end(&pts, 0.045).unwrap();
        assert!((e - 29.0 * 0.0015).abs() < 1e-9 && z == 0.045, "{e} {z}");
    }

    fn circle(r: f64, axis_z: f64, step: f64) -> Vec<(f64, f64)> {
        let mut pts = Vec::new();
        let mut x = 0.0;
        while x < r {
            pts.push((x, axis_z + (r * r - x * x).sqrt()));
            x += step;
        }
        // Past the edge: the floor under it.
        pts.push((r + 0.5 * step, axis_z - r));
        pts.push((r + 1.5 * step, axis_z - r));
        pts
    }

    #[test]
    fn a_lying_cylinder_is_widest_at_its_axis() {
        let (r, axis) = (0.023, 0.033);
        let w = widest_on_side(&circle(r, axis, 0.0015), axis + r).unwrap();
        assert!((w - axis).abs() < 0.003, "widest at {w}, axis at {axis}");
    }

    #[test]
    fn a_flat_top_is_reached_at_any_depth() {
        let mut pts: Vec<(f64, f64)> = (0..15).map(|k| (k as f64 * 0.0015, 0.05)).collect();
        pts.push((0.0235, 0.01));
        let w = widest_on_side(&pts, 0.05).unwrap();
        assert!((w - 0.05).abs() < 1e-9, "{w}");
    }

    #[test]
    fn a_taller_neighbour_ends_the_object_not_the_profile() {
        let mut pts: Vec<(f64, f64)> = (0..10).map(|k| (k as f64 * 0.0015, 0.04)).collect();
        pts.push((0.016, 0.09));
        let w = widest_on_side(&pts, 0.04).unwrap();
        assert!((w - 0.04).abs() < 1e-9, "{w}");
    }

    #[test]
    fn nothing_near_the_top_tells_nothing() {
        assert!(widest_on_side(&[(0.001, 0.0), (0.002, 0.0)], 0.05).is_none());
    }
}
