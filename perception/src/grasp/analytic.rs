//! The analytic detector: for each box, the object is the connected region of
//! the height map above the fingertip height that contains the top of the
//! box; fingers are tried across it every 8° and along each narrowest side,
//! at a few depths, and kept where the hand fits.

use duqim_shared::msg::{BoundingBox, GraspCandidate};
use duqim_shared::panda::limits::{FINGER_PAD_WIDTH, GRIPPER_MAX_WIDTH};
use glam::{DVec2, DVec3};

use super::contact::widest_factor;
use super::hand::{Placement, candidate, hand_fits};
use super::height_map::Window;
use super::{GraspConfig, HeightMap};
use crate::frame::FrameView;

/// The object region grows at most this far (m) from its top: beyond, nothing fits the hand.
const MAX_REACH: f64 = 0.09;

/// Top-down grasps on the object in `b` that fit the hand (at most two, at
/// least 30° apart), best first.
pub fn candidates_in_box(
    frame: &FrameView<'_>,
    map: &HeightMap,
    b: &BoundingBox,
    object: i32,
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let mut places = placements(frame, map, b, cfg);
    places.sort_by(|x, y| y.quality.total_cmp(&x.quality));
    let mut chosen: Vec<Placement> = Vec::with_capacity(2);
    for p in places {
        if chosen.len() == 2 {
            break;
        }
        // Directions are lines: 30° apart means |cos| below cos 30°.
        if chosen
            .iter()
            .all(|c| c.closing.dot(p.closing).abs() < 0.866)
        {
            chosen.push(p);
        }
    }
    chosen
        .iter()
        .filter_map(|p| candidate(frame, p, object))
        .collect()
}

/// Every feasible placement on the object in `b`.
fn placements(
    frame: &FrameView<'_>,
    map: &HeightMap,
    b: &BoundingBox,
    cfg: &GraspConfig,
) -> Vec<Placement> {
    let Some((top, seeds)) = top_seeds(frame, map, b, cfg) else {
        return Vec::new();
    };
    let window = seen_through(frame, map, b);
    let mut out = Vec::new();
    // Deepest first (40, 32, 24, 17, 12, 7 mm by default): a support or
    // neighbour close below the top leaves room only for a shallower grasp.
    let depths = [1.0, 0.8, 0.6, 0.43, 0.3]
        .map(|f| cfg.max_depth * f)
        .into_iter()
        .chain(std::iter::once(cfg.min_depth));
    // Each direction keeps its deepest feasible depth.
    let mut placed = [false; 180];
    for depth in depths.filter(|d| *d >= cfg.min_depth) {
        let tip_z = top - depth;
        // Anything higher than the top (a wall, a taller neighbour) is not the object.
        let cells = map.region(&seeds, &window, tip_z..top + 0.005, MAX_REACH);
        if cells.len() < 3 {
            continue;
        }
        // Extents along any direction are those of the convex hull.
        let xy = convex_hull(cells.iter().map(|&i| map.centre(i)).collect());
        let extent = |axis: DVec2| {
            xy.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                let s = p.dot(axis);
                (lo.min(s), hi.max(s))
            })
        };
        // The object's size across every direction in 1° steps; fingers are
        // tried every 8° and at each locally narrowest direction (a long
        // board closed a few degrees off its axis is held by two corners).
        let axis = |k: usize| DVec2::from_angle(k as f64 * std::f64::consts::PI / 180.0);
        let sizes: Vec<f64> = (0..180)
            .map(|k| {
                let (lo, hi) = extent(axis(k));
                hi - lo
            })
            .collect();
        let narrowest = |k: usize| {
            (1..=4)
                .all(|d| sizes[k] <= sizes[(k + d) % 180] && sizes[k] <= sizes[(k + 180 - d) % 180])
        };
        let tried: Vec<usize> = (0..180)
            .filter(|&k| !placed[k] && (k % 8 == 0 || narrowest(k)))
            .collect();
        for k in tried {
            let a = axis(k);
            let across = a.perp();
            let (lo, hi) = extent(a);
            let size = hi - lo + map.cell;
            // Near the stroke the margins shrink: 3 mm a side is the least.
            if size + 0.006 > GRIPPER_MAX_WIDTH {
                continue;
            }
            let width = (size + cfg.width_margin).min(GRIPPER_MAX_WIDTH);
            let (blo, bhi) = extent(across);
            let centre = a * (0.5 * (lo + hi)) + across * (0.5 * (blo + bhi));
            let Ok((floor, worst_known)) = hand_fits(map, centre, a, width, tip_z, cfg) else {
                continue;
            };
            // The deepest fit in this direction (shallower ones reach the
            // widest section less).
            let reach = widest_factor(frame, centre, a, width, top, tip_z);
            // Only the last centimetres of the stroke cost quality (alignment
            // errors there put a pad on the object); pads fully on the object
            // hold better than on a narrow strip.
            let fit = 1.0 - (size / GRIPPER_MAX_WIDTH).powi(8);
            let cover = ((bhi - blo + map.cell) / FINGER_PAD_WIDTH).min(1.0);
            // Closing across faces, not corners: the size should be the
            // narrowest within ±20° (a cube closed 20° off its axis is held by
            // two edges).
            let local_min = (0..=40)
                .map(|d| sizes[(k + 160 + d) % 180])
                .fold(f64::MAX, f64::min);
            let align = ((local_min + map.cell) / size).min(1.0).powi(6);
            let contact = (depth / (0.6 * cfg.max_depth)).min(1.0);
            let seen = 0.3 + 0.7 * worst_known;
            // Unseen under both pads: assume the object may reach 5 cm down.
            let support = if floor > f64::MIN {
                floor
            } else {
                tip_z - 0.05
            };
            placed[k] = true;
            out.push(Placement {
                centre,
                closing: a,
                tip_z,
                support,
                width,
                quality: (fit * contact * reach * seen * align * (0.5 + 0.5 * cover))
                    .clamp(0.0, 1.0),
            });
        }
    }
    out
}

/// The object's top (98th percentile of the heights seen in the inset box) and
/// the map cells within [`GraspConfig::top_band`] of it, the seeds of its
/// region; `None` with too few readings.
fn top_seeds(
    frame: &FrameView<'_>,
    map: &HeightMap,
    b: &BoundingBox,
    cfg: &GraspConfig,
) -> Option<(f64, Vec<usize>)> {
    let (w, h) = (frame.width(), frame.height());
    // A 10 % inset keeps background at the box edges out of the seeds.
    let (bw, bh) = (b.x_max - b.x_min, b.y_max - b.y_min);
    let u0 = ((b.x_min + 0.1 * bw).max(0.0) as usize).min(w);
    let u1 = ((b.x_max - 0.1 * bw).max(0.0) as usize).min(w);
    let v0 = ((b.y_min + 0.1 * bh).max(0.0) as usize).min(h);
    let v1 = ((b.y_max - 0.1 * bh).max(0.0) as usize).min(h);
    let stride = cfg.stride.max(1);
    let pts: Vec<DVec3> = (v0..v1)
        .step_by(stride)
        .flat_map(|v| (u0..u1).step_by(stride).map(move |u| (u, v)))
        .filter_map(|(u, v)| frame.point(u, v))
        .collect();
    if pts.len() < 6 {
        return None;
    }
    let mut zs: Vec<f64> = pts.iter().map(|p| p.z).collect();
    zs.sort_by(f64::total_cmp);
    // The 98th percentile: one noisy reading does not set the top.
    let top = zs[(zs.len() * 49) / 50];
    let mut seeds: Vec<usize> = pts
        .iter()
        .filter(|p| p.z > top - cfg.top_band)
        .filter_map(|p| map.index(p.truncate()))
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    if seeds.len() < 3 {
        return None;
    }
    Some((top, seeds))
}

/// The map cells seen through `b` (3 px slack): the object lies among them,
/// which keeps a touching neighbour of the same height out of its extent.
fn seen_through(frame: &FrameView<'_>, map: &HeightMap, b: &BoundingBox) -> Window {
    let (w, h) = (frame.width(), frame.height());
    let mut seen_cells = Vec::new();
    let (fu0, fu1) = (
        (b.x_min - 3.0).max(0.0) as usize,
        ((b.x_max + 4.0).max(0.0) as usize).min(w),
    );
    let (fv0, fv1) = (
        (b.y_min - 3.0).max(0.0) as usize,
        ((b.y_max + 4.0).max(0.0) as usize).min(h),
    );
    for v in fv0..fv1 {
        for u in fu0..fu1 {
            if let Some(i) = frame.point(u, v).and_then(|p| map.index(p.truncate())) {
                seen_cells.push(i);
            }
        }
    }
    Window::around(&seen_cells, map.nx)
}

/// The convex hull of `pts` (Andrew's monotone chain), counter-clockwise.
fn convex_hull(mut pts: Vec<DVec2>) -> Vec<DVec2> {
    if pts.len() < 3 {
        return pts;
    }
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hull_keeps_the_extreme_points_only() {
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..5 {
                pts.push(DVec2::new(i as f64, j as f64));
            }
        }
        let hull = convex_hull(pts.clone());
        assert_eq!(hull.len(), 4, "{hull:?}");
        for axis in [DVec2::X, DVec2::Y, DVec2::new(0.6, 0.8)] {
            let ext = |v: &[DVec2]| {
                v.iter()
                    .map(|p| p.dot(axis))
                    .fold((f64::MAX, f64::MIN), |(lo, hi), s| (lo.min(s), hi.max(s)))
            };
            assert_eq!(ext(&hull), ext(&pts));
        }
        assert_eq!(convex_hull(vec![DVec2::ZERO]).len(), 1);
    }
}
