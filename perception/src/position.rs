//! Where a detected object is: a base-frame point from the depth seen through
//! its box, for associating objects across views and for the planner's pushes.

use duqim_shared::msg::BoundingBox;
use duqim_shared::workcell::{Container, PAD_WALL_CLEARANCE};
use glam::DVec3;

use crate::frame::FrameView;

/// Points this close to the bin floor (m) are the floor, not an object.
const ABOVE_FLOOR: f64 = 0.004;

/// A base-frame point for the object in `b`: the median x and y of the points
/// seen inside the (inset) box and the 90th-percentile height, robust to
/// background at the edges. Points of the known cell (`bin`'s floor and
/// walls, anything outside it) are left out, so a detection of the bin
/// itself has no position. `None` without enough readings of an object.
pub fn object_position(frame: &FrameView<'_>, b: &BoundingBox, bin: &Container) -> Option<DVec3> {
    let (w, h) = (frame.width(), frame.height());
    let (bw, bh) = (b.x_max - b.x_min, b.y_max - b.y_min);
    let u0 = ((b.x_min + 0.2 * bw).max(0.0) as usize).min(w);
    let u1 = ((b.x_max - 0.2 * bw).max(0.0) as usize).min(w);
    let v0 = ((b.y_min + 0.2 * bh).max(0.0) as usize).min(h);
    let v1 = ((b.y_max - 0.2 * bh).max(0.0) as usize).min(h);
    let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
    for v in (v0..v1.max(v0 + 1)).step_by(2) {
        for u in (u0..u1.max(u0 + 1)).step_by(2) {
            if let Some(p) = frame.point(u, v)
                && bin.contains_xy(p, PAD_WALL_CLEARANCE)
                && p.z > bin.centre.z + ABOVE_FLOOR
            {
                xs.push(p.x);
                ys.push(p.y);
                zs.push(p.z);
            }
        }
    }
    if xs.len() < 3 {
        return None;
    }
    for s in [&mut xs, &mut ys, &mut zs] {
        s.sort_by(f64::total_cmp);
    }
    let n = xs.len();
    Some(DVec3::new(xs[n / 2], ys[n / 2], zs[(n * 9) / 10]))
}
