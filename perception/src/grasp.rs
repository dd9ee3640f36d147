//! Analytic top-down grasps from depth, one candidate per detected object.
//!
//! Until a learned grasp map exists (issue 9), this fills the scene
//! estimate's grasp list with the same contract: for each box, the points of
//! the highest surface inside it (depth back-projected into the base frame)
//! give a centre and the closing direction (across the narrowest side). Quality falls with the opening needed (the hand's stroke is
//! 80 mm), with a small or ragged top surface, and with anything tall where
//! the fingers must go down.

use duqim_shared::msg::{BoundingBox, GraspCandidate, Pose};
use duqim_shared::panda::limits::GRIPPER_MAX_WIDTH;
use glam::{DAffine3, DMat3, DVec2, DVec3};

use crate::frame::FrameView;

/// Tunables of the analytic grasp detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspConfig {
    /// Points within this height (m) of the highest one form the top surface.
    pub top_band: f64,
    /// Clearance added to the measured width (m).
    pub width_margin: f64,
    /// Pixel stride when sampling a box.
    pub stride: usize,
    /// Deepest the fingertips go below the top surface (m).
    pub max_depth: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            top_band: 0.012,
            width_margin: 0.012,
            stride: 2,
            max_depth: 0.025,
        }
    }
}

/// Top-down grasps on the object in `b` that fit the hand (at most two), best first.
pub fn candidates_in_box(
    frame: &FrameView<'_>,
    b: &BoundingBox,
    object: i32,
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let (w, h) = (frame.width(), frame.height());
    // A 10 % inset keeps background at the box edges out.
    let (bw, bh) = (b.x_max - b.x_min, b.y_max - b.y_min);
    let u0 = ((b.x_min + 0.1 * bw).max(0.0) as usize).min(w);
    let u1 = ((b.x_max - 0.1 * bw).max(0.0) as usize).min(w);
    let v0 = ((b.y_min + 0.1 * bh).max(0.0) as usize).min(h);
    let v1 = ((b.y_max - 0.1 * bh).max(0.0) as usize).min(h);
    let mut pts = Vec::new();
    for v in (v0..v1).step_by(cfg.stride.max(1)) {
        for u in (u0..u1).step_by(cfg.stride.max(1)) {
            if let Some(p) = frame.point(u, v) {
                pts.push(p);
            }
        }
    }
    if pts.len() < 6 {
        return Vec::new();
    }
    // The whole box (no inset) for the width: an inset cuts the object's sides.
    let mut full = Vec::new();
    let (fu0, fu1) = (
        (b.x_min.max(0.0) as usize).min(w),
        (b.x_max.max(0.0) as usize + 1).min(w),
    );
    let (fv0, fv1) = (
        (b.y_min.max(0.0) as usize).min(h),
        (b.y_max.max(0.0) as usize + 1).min(h),
    );
    for v in (fv0..fv1).step_by(cfg.stride.max(1)) {
        for u in (fu0..fu1).step_by(cfg.stride.max(1)) {
            if let Some(p) = frame.point(u, v) {
                full.push(p);
            }
        }
    }
    let top = pts.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let mut zs: Vec<f64> = pts.iter().map(|p| p.z).collect();
    zs.sort_by(f64::total_cmp);
    let floor = zs[zs.len() / 10];
    let surface: Vec<DVec3> = pts
        .iter()
        .copied()
        .filter(|p| p.z > top - cfg.top_band)
        .collect();
    if surface.len() < 4 {
        return Vec::new();
    }
    let n = surface.len() as f64;
    let c = surface.iter().copied().sum::<DVec3>() / n;
    // Closing direction: the horizontal axis across which the top surface is
    // narrowest (a caliper search in 5° steps; principal axes are arbitrary for
    // squares and circles).
    let extent = |axis: DVec2| {
        surface.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            let s = DVec2::new(p.x - c.x, p.y - c.y).dot(axis);
            (lo.min(s), hi.max(s))
        })
    };
    let minor = (0..36)
        .map(|k| {
            let a = (k as f64 * 5.0).to_radians();
            DVec2::new(a.cos(), a.sin())
        })
        .min_by(|a, b| {
            let (la, ha) = extent(*a);
            let (lb, hb) = extent(*b);
            (ha - la).total_cmp(&(hb - lb))
        })
        .unwrap_or(DVec2::X);
    let major = DVec2::new(minor.y, -minor.x);
    let mut out = Vec::with_capacity(2);
    // Across the narrowest side first; the perpendicular closing direction, if
    // it fits the hand, as an alternative (e.g. when a wall is in the way).
    let height = (top - floor).max(0.0);
    let depth = (0.5 * height).clamp(0.008, cfg.max_depth);
    let grasp_z = top - depth;
    // Everything of the object above the fingertips lies between the fingers:
    // the width is measured on that slice (a lying can's crest is narrow, its
    // body is not).
    let slice: Vec<DVec3> = pts
        .iter()
        .copied()
        .filter(|p| p.z > grasp_z - 0.003)
        .collect();
    let slice_extent = |axis: DVec2| {
        slice.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            let s = DVec2::new(p.x - c.x, p.y - c.y).dot(axis);
            (lo.min(s), hi.max(s))
        })
    };
    for (minor, major) in [(minor, major), (major, minor)] {
        let (lo, hi) = slice_extent(minor);
        let width = hi - lo + cfg.width_margin;
        if width > GRIPPER_MAX_WIDTH {
            continue;
        }
        let (mlo, mhi) = extent(major);
        // Mid-extent, not the centroid: an oblique view sees more of the near side.
        let centre2 =
            DVec2::new(c.x, c.y) + minor * (0.5 * (lo + hi)) + major * (0.5 * (mlo + mhi));
        // Where the fingers go down: anything there above their tips is a collision.
        let camera_inv = frame.header.camera_pose.to_affine().inverse();
        let mut blocked = 0usize;
        let mut probes = 0usize;
        for side in [-1.0, 1.0] {
            for along in [-0.01, 0.0, 0.01] {
                let at = centre2 + minor * side * (0.5 * width + 0.01) + major * along;
                let p = camera_inv.transform_point3(DVec3::new(at.x, at.y, grasp_z));
                let Some((u, v)) = frame.header.intrinsics.project(p) else {
                    continue;
                };
                if u < 0.0 || v < 0.0 {
                    continue;
                }
                if let Some(q) = frame.point(u as usize, v as usize) {
                    probes += 1;
                    if q.z > grasp_z + 0.005 {
                        blocked += 1;
                    }
                }
            }
        }
        let coverage = (n / pts.len() as f64).clamp(0.0, 1.0);
        let fit = 1.0 - (width / GRIPPER_MAX_WIDTH).powi(4);
        let clear = if probes == 0 {
            0.5
        } else {
            1.0 - blocked as f64 / probes as f64
        };
        let quality = (coverage.sqrt() * fit * (0.2 + 0.8 * clear)).clamp(0.0, 1.0);
        // TCP: z down (approach), y along the closing direction.
        let z = DVec3::NEG_Z;
        let y = DVec3::new(minor.x, minor.y, 0.0);
        let x = y.cross(z);
        let position = DVec3::new(centre2.x, centre2.y, grasp_z);
        let pose = DAffine3::from_mat3_translation(DMat3::from_cols(x, y, z), position);
        let pc = camera_inv.transform_point3(DVec3::new(centre2.x, centre2.y, top));
        let pa = camera_inv.transform_point3(DVec3::new(
            centre2.x + 0.02 * minor.x,
            centre2.y + 0.02 * minor.y,
            top,
        ));
        let (Some((u, v)), Some((ua, va))) = (
            frame.header.intrinsics.project(pc),
            frame.header.intrinsics.project(pa),
        ) else {
            continue;
        };
        let mut angle = (va - v).atan2(ua - u);
        if angle <= -std::f64::consts::FRAC_PI_2 {
            angle += std::f64::consts::PI;
        } else if angle > std::f64::consts::FRAC_PI_2 {
            angle -= std::f64::consts::PI;
        }
        out.push(GraspCandidate {
            pose: Pose::from_affine(&pose),
            u: u as f32,
            v: v as f32,
            angle: angle as f32,
            width: width as f32,
            quality: quality as f32,
            object,
        });
    }
    out.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    out
}

/// The best grasp on the object in `b`, if one fits the hand.
pub fn grasp_in_box(
    frame: &FrameView<'_>,
    b: &BoundingBox,
    object: i32,
    cfg: &GraspConfig,
) -> Option<GraspCandidate> {
    candidates_in_box(frame, b, object, cfg).into_iter().next()
}

/// One grasp per box (where one fits), best quality first.
pub fn grasps(
    frame: &FrameView<'_>,
    boxes: &[BoundingBox],
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let mut out: Vec<GraspCandidate> = boxes
        .iter()
        .enumerate()
        .flat_map(|(i, b)| candidates_in_box(frame, b, i as i32, cfg))
        .collect();
    out.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    out
}

/// A base-frame point for the object in `b`: the median x and y of the points
/// seen inside the (inset) box and the 90th-percentile height, robust to
/// background at the edges. `None` without enough depth readings.
pub fn object_position(frame: &FrameView<'_>, b: &BoundingBox) -> Option<DVec3> {
    let (w, h) = (frame.width(), frame.height());
    let (bw, bh) = (b.x_max - b.x_min, b.y_max - b.y_min);
    let u0 = ((b.x_min + 0.2 * bw).max(0.0) as usize).min(w);
    let u1 = ((b.x_max - 0.2 * bw).max(0.0) as usize).min(w);
    let v0 = ((b.y_min + 0.2 * bh).max(0.0) as usize).min(h);
    let v1 = ((b.y_max - 0.2 * bh).max(0.0) as usize).min(h);
    let (mut xs, mut ys, mut zs) = (Vec::new(), Vec::new(), Vec::new());
    for v in (v0..v1.max(v0 + 1)).step_by(2) {
        for u in (u0..u1.max(u0 + 1)).step_by(2) {
            if let Some(p) = frame.point(u, v) {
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
