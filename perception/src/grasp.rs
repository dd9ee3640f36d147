//! Analytic top-down grasps from depth, up to two candidates per detected object.
//!
//! The alternative to the grasp network ([`crate::grasp_net`]), with the same
//! contract; its hand-fit check ([`hand_fits`]) also vets the network's grasps. The frame's depth becomes a
//! base-frame height map; for each box, the object is the connected region of
//! the map above the fingertip height that contains the top of the box. For
//! closing directions every 8° and along each narrowest side, and a few fingertip depths, the fingers
//! (the Franka Hand's pads, opened [`GRASP_OPENING_MARGIN`] wider than the
//! grasp width) must fit the 80 mm stroke and find free space down to their
//! tips, and the 20 cm housing above them must clear everything under it (bin
//! walls, taller neighbours); quality falls near the end of the stroke, with a
//! shallow contact, pads only partly on the object and unseen space under them.

use std::collections::VecDeque;

use duqim_shared::msg::{BoundingBox, GraspCandidate, Pose};
use duqim_shared::panda::limits::{
    FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH, FINGERTIP_BELOW_TCP, GRASP_OPENING_MARGIN,
    GRIPPER_MAX_WIDTH, HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH,
};
use glam::{DAffine3, DMat3, DVec2, DVec3};

use duqim_shared::workcell;

use crate::frame::FrameView;

/// Tunables of the analytic grasp detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspConfig {
    /// Points within this height (m) of the highest one seed the object.
    pub top_band: f64,
    /// Clearance added to the measured width (m).
    pub width_margin: f64,
    /// Pixel stride when sampling a box.
    pub stride: usize,
    /// Deepest the fingertips go below the top surface (m).
    pub max_depth: f64,
    /// Shallowest useful contact (m).
    pub min_depth: f64,
    /// Free height the fingertips need above anything under them (m).
    pub clearance: f64,
    /// Height-map cell size (m).
    pub cell: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            top_band: 0.006,
            width_margin: 0.012,
            stride: 2,
            max_depth: 0.04,
            min_depth: 0.007,
            clearance: 0.003,
            cell: 0.003,
        }
    }
}

/// Largest height map side (cells); a frame seeing more is cropped around its centre.
const MAX_CELLS: usize = 400;
/// The object region grows at most this far (m) from its top: beyond, nothing fits the hand.
const MAX_REACH: f64 = 0.09;

/// The highest surface seen in each cell of a horizontal grid (base frame).
#[derive(Debug, Clone)]
pub struct HeightMap {
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    z: Vec<f32>,
}

impl HeightMap {
    /// Bins every depth reading of `frame` into cells of `cell` metres; `None`
    /// if the frame has no depth.
    pub fn from_frame(frame: &FrameView<'_>, cell: f64) -> Option<Self> {
        let pts: Vec<DVec3> = (0..frame.height())
            .flat_map(|v| (0..frame.width()).map(move |u| (u, v)))
            .filter_map(|(u, v)| frame.point(u, v))
            .collect();
        if pts.is_empty() || !cell.is_finite() || cell <= 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (DVec2::splat(f64::MAX), DVec2::splat(f64::MIN));
        for p in &pts {
            lo = lo.min(p.truncate());
            hi = hi.max(p.truncate());
        }
        let span = MAX_CELLS as f64 * cell;
        let mid = 0.5 * (lo + hi);
        let lo = lo.max(mid - DVec2::splat(0.5 * span));
        let hi = hi.min(mid + DVec2::splat(0.5 * span));
        let nx = (((hi.x - lo.x) / cell) as usize + 1).min(MAX_CELLS);
        let ny = (((hi.y - lo.y) / cell) as usize + 1).min(MAX_CELLS);
        let mut map = Self {
            origin: lo,
            cell,
            nx,
            ny,
            z: vec![f32::NEG_INFINITY; nx * ny],
        };
        for p in &pts {
            if let Some(i) = map.index(p.truncate()) {
                map.z[i] = map.z[i].max(p.z as f32);
            }
        }
        Some(map)
    }

    pub(crate) fn index(&self, p: DVec2) -> Option<usize> {
        let c = (p - self.origin) / self.cell;
        if c.x < 0.0 || c.y < 0.0 {
            return None;
        }
        let (i, j) = (c.x as usize, c.y as usize);
        (i < self.nx && j < self.ny).then_some(j * self.nx + i)
    }

    fn centre(&self, i: usize) -> DVec2 {
        self.origin + (DVec2::new((i % self.nx) as f64, (i / self.nx) as f64) + 0.5) * self.cell
    }

    /// Highest reading (m) at `p`, `None` where nothing was seen.
    pub fn height(&self, p: DVec2) -> Option<f64> {
        let z = self.z[self.index(p)?];
        z.is_finite().then_some(f64::from(z))
    }

    /// Highest reading inside the rectangle centred at `c` with half sizes
    /// `half_a` along `a` and `half_b` across it, and the fraction of its
    /// cells that saw anything.
    pub(crate) fn max_in(&self, c: DVec2, a: DVec2, half_a: f64, half_b: f64) -> (f64, f64) {
        let b = a.perp();
        // Samples one cell apart in the rectangle's own axes.
        let (na, nb) = ((half_a / self.cell) as i64, (half_b / self.cell) as i64);
        let (mut top, mut known, mut all) = (f64::MIN, 0usize, 0usize);
        for j in -nb..=nb {
            for i in -na..=na {
                let p = c + a * (i as f64 * self.cell) + b * (j as f64 * self.cell);
                all += 1;
                if let Some(z) = self.height(p) {
                    known += 1;
                    top = top.max(z);
                }
            }
        }
        (top, known as f64 / all.max(1) as f64)
    }

    /// Whether every reading in the rectangle centred at `c` (half sizes
    /// `half.0` along `a`, `half.1` across) is at most `limit`; stops at the
    /// first one above.
    fn all_below(&self, c: DVec2, a: DVec2, half: (f64, f64), limit: f64) -> bool {
        let b = a.perp();
        let (na, nb) = ((half.0 / self.cell) as i64, (half.1 / self.cell) as i64);
        (-nb..=nb).all(|j| {
            (-na..=na).all(|i| {
                let p = c + a * (i as f64 * self.cell) + b * (j as f64 * self.cell);
                self.height(p).is_none_or(|z| z <= limit)
            })
        })
    }

    /// Cells connected to `seeds` (4-neighbours) with heights in `z`, among
    /// the window's allowed ones, no farther than `reach` from the first seed.
    fn region(
        &self,
        seeds: &[usize],
        win: &Window,
        z: core::ops::Range<f64>,
        reach: f64,
    ) -> Vec<usize> {
        let Some(&first) = seeds.first() else {
            return Vec::new();
        };
        let origin = self.centre(first);
        let mut seen = vec![false; win.allowed.len()];
        let mut queue: VecDeque<usize> = VecDeque::new();
        let mut out = Vec::new();
        let mut visit = |i: usize, queue: &mut VecDeque<usize>| {
            if let Some(l) = win.local(i, self.nx)
                && !seen[l]
                && win.allowed[l]
                && z.contains(&f64::from(self.z[i]))
                && self.centre(i).distance(origin) <= reach
            {
                seen[l] = true;
                queue.push_back(i);
            }
        };
        for &s in seeds {
            visit(s, &mut queue);
        }
        while let Some(i) = queue.pop_front() {
            out.push(i);
            let (x, y) = (i % self.nx, i / self.nx);
            if x > 0 {
                visit(i - 1, &mut queue);
            }
            if x + 1 < self.nx {
                visit(i + 1, &mut queue);
            }
            if y > 0 {
                visit(i - self.nx, &mut queue);
            }
            if y + 1 < self.ny {
                visit(i + self.nx, &mut queue);
            }
        }
        out
    }
}

/// The cells of the map seen through one box: a rectangle of the grid with
/// a mask, so per-object work does not touch the whole map.
struct Window {
    i0: usize,
    j0: usize,
    w: usize,
    h: usize,
    allowed: Vec<bool>,
}

impl Window {
    /// The window around `cells` (global indices), each allowed.
    fn around(cells: &[usize], nx: usize) -> Self {
        let (mut i0, mut j0, mut i1, mut j1) = (usize::MAX, usize::MAX, 0, 0);
        for &c in cells {
            let (i, j) = (c % nx, c / nx);
            (i0, j0, i1, j1) = (i0.min(i), j0.min(j), i1.max(i), j1.max(j));
        }
        if cells.is_empty() {
            (i0, j0) = (0, 0);
        }
        let (w, h) = (i1 + 1 - i0.min(i1 + 1), j1 + 1 - j0.min(j1 + 1));
        let mut win = Self {
            i0,
            j0,
            w,
            h,
            allowed: vec![false; w * h],
        };
        for &c in cells {
            if let Some(l) = win.local(c, nx) {
                win.allowed[l] = true;
            }
        }
        win
    }

    fn local(&self, global: usize, nx: usize) -> Option<usize> {
        let (i, j) = (global % nx, global / nx);
        let (li, lj) = (i.checked_sub(self.i0)?, j.checked_sub(self.j0)?);
        (li < self.w && lj < self.h).then_some(lj * self.w + li)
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
        return Vec::new();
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
        return Vec::new();
    }
    // The object lies in cells seen through its box (3 px slack): this keeps a
    // touching neighbour of the same height out of its extent.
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
    let window = Window::around(&seen_cells, map.nx);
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
            let Some((floor, worst_known)) = hand_fits(map, centre, a, width, tip_z, cfg) else {
                continue;
            };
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
                quality: (fit * contact * seen * align * (0.5 + 0.5 * cover)).clamp(0.0, 1.0),
            });
        }
    }
    out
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
    if !workcell::pads_inside_bin(centre, a, opening) {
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
            !workcell::BIN.contains_xy(corner.extend(0.0), 0.0)
        });
    if over_wall && housing < workcell::BIN.rim_z() + cfg.clearance {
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
    let camera_inv = frame.header.camera_pose.to_affine().inverse();
    let pc = camera_inv.transform_point3(position);
    let pa = camera_inv.transform_point3(position + 0.02 * y);
    let (u, v) = frame.header.intrinsics.project(pc)?;
    let (ua, va) = frame.header.intrinsics.project(pa)?;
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

/// The best grasp on the object in `b`, if one fits the hand (builds the
/// height map; use [`grasps`] for several boxes of one frame).
pub fn grasp_in_box(
    frame: &FrameView<'_>,
    b: &BoundingBox,
    object: i32,
    cfg: &GraspConfig,
) -> Option<GraspCandidate> {
    let map = HeightMap::from_frame(frame, cfg.cell)?;
    candidates_in_box(frame, &map, b, object, cfg)
        .into_iter()
        .next()
}

/// Up to two grasps per box (where they fit), best quality first.
pub fn grasps(
    frame: &FrameView<'_>,
    boxes: &[BoundingBox],
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let Some(map) = HeightMap::from_frame(frame, cfg.cell) else {
        return Vec::new();
    };
    let mut out: Vec<GraspCandidate> = boxes
        .iter()
        .enumerate()
        .flat_map(|(i, b)| candidates_in_box(frame, &map, b, i as i32, cfg))
        .collect();
    out.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    out
}

/// Points this close to the bin floor (m) are the floor, not an object.
const ABOVE_FLOOR: f64 = 0.004;

/// A base-frame point for the object in `b`: the median x and y of the points
/// seen inside the (inset) box and the 90th-percentile height, robust to
/// background at the edges. Points of the known cell (the bin's floor and
/// walls, anything outside it) are left out, so a detection of the bin
/// itself has no position. `None` without enough readings of an object.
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
            if let Some(p) = frame.point(u, v)
                && workcell::BIN.contains_xy(p, workcell::PAD_WALL_CLEARANCE)
                && p.z > workcell::BIN.centre.z + ABOVE_FLOOR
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
