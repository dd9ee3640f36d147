//! Grasp labels from ground truth, for training and scoring the grasp network.
//!
//! Per pixel: the best top-down Franka Hand grasp centred on the object surface
//! seen there, from the objects' true shapes and poses. A grasp closes across
//! a pair of near-vertical faces (boxes), across a lying cylinder's axis, or
//! in any direction on an upright one; the object must fit the 80 mm stroke
//! with 3 mm to spare a side. Vertical rays through the true geometry then say
//! whether the pads find free space down to a useful contact depth and
//! whether the hand's housing clears everything under it (neighbours, walls).
//! Quality is 1 on the object's centre line and falls off towards the band's
//! edges (the middle third of the opening, the pads mostly on the object), as
//! in the Cornell and Jacquard labels GR-ConvNet trains on; it is lower near
//! the end of the stroke. Also listed: whole grasp rectangles along each
//! object's centre lines, the ground truth of the rectangle metric.
//!
//! Ground truth: written beside the data set, never sent to a running process.

use duqim_shared::grasp::{ImageGrasp, closing_direction, image_angle, image_rectangle};
use duqim_shared::panda::limits::{
    FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH, FINGERTIP_BELOW_TCP, GRASP_OPENING_MARGIN,
    GRIPPER_MAX_WIDTH, HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH,
};
use glam::{DAffine3, DVec2, DVec3, Vec3A};

use crate::camera::trace::Shape;
use crate::camera::{CameraConfig, Frame, Snapshot};
use crate::world::environment::Tag;

/// Faces within this tilt of vertical are contact faces (a friction cone of μ ≈ 0.36).
const MAX_FACE_TILT_DEG: f64 = 20.0;
/// Clearance the object leaves at each end of the stroke (m).
const STROKE_SPARE: f64 = 0.003;
/// Commanded width over the object's size (m), as the analytic detector.
const WIDTH_MARGIN: f64 = 0.012;
/// Deepest the fingertips go below the object's top (m).
const MAX_CONTACT: f64 = 0.02;
/// Shallowest contact that holds (m).
const MIN_CONTACT: f64 = 0.007;
/// Free height kept under the fingertips and the housing (m).
const CLEARANCE: f64 = 0.003;
/// Pixels this far below the object's top are its sides, not a grasp centre (m).
const TOP_BAND: f64 = 0.01;

/// One way to close on an object.
#[derive(Debug, Clone, Copy)]
struct Axis {
    /// Horizontal unit closing direction (base frame); for symmetric objects, unused.
    closing: DVec2,
    /// The object's extent along it (m).
    size: f64,
    /// Its extent across it, where the pads sit (m).
    length: f64,
    /// Any closing direction works (an upright cylinder).
    symmetric: bool,
}

/// What the labels need of one object.
#[derive(Debug, Clone)]
struct Object {
    centre: DVec3,
    top: f64,
    axes: Vec<Axis>,
}

/// A listed grasp rectangle and the object it holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelledGrasp {
    /// Scene object index.
    pub object: usize,
    /// The rectangle in the image.
    pub rect: ImageGrasp,
    /// Commanded opening (m).
    pub width: f64,
}

/// Per-pixel grasp labels of one view (row-major, the frame's size).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspLabels {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Grasp quality in [0, 1]; 0 where no grasp is centred.
    pub quality: Vec<f32>,
    /// Image angle of the closing direction (rad, (−π/2, π/2]); 0 where quality is 0.
    pub angle: Vec<f32>,
    /// Commanded opening (m); 0 where quality is 0.
    pub opening: Vec<f32>,
    /// Whole grasps per object (the rectangle metric's ground truth).
    pub rectangles: Vec<LabelledGrasp>,
}

fn dvec(v: Vec3A) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// The scene objects' grasp geometry, from the snapshot's primitives.
fn objects(snap: &Snapshot, n: usize) -> Vec<Option<Object>> {
    let (sin_tilt, cos_tilt) = MAX_FACE_TILT_DEG.to_radians().sin_cos();
    let mut out = vec![None; n];
    for p in &snap.primitives {
        let Tag::Object(i) = p.tag else { continue };
        if i >= n {
            continue;
        }
        let r = [
            dvec(p.to_world.matrix3.x_axis),
            dvec(p.to_world.matrix3.y_axis),
            dvec(p.to_world.matrix3.z_axis),
        ];
        let origin = dvec(p.to_world.translation);
        let extent =
            |h: [f64; 3], dir: DVec3| 2.0 * (0..3).map(|k| h[k] * r[k].dot(dir).abs()).sum::<f64>();
        let mut axes = Vec::new();
        let (centre, top) = match p.shape {
            Shape::Cuboid(h) => {
                let h = [f64::from(h.x), f64::from(h.y), f64::from(h.z)];
                for n in r {
                    if n.z.abs() > sin_tilt {
                        continue;
                    }
                    let Some(d) = n.truncate().try_normalize() else {
                        continue;
                    };
                    axes.push(Axis {
                        closing: d,
                        size: extent(h, d.extend(0.0)),
                        length: extent(h, d.perp().extend(0.0)),
                        symmetric: false,
                    });
                }
                (origin, origin.z + 0.5 * extent(h, DVec3::Z))
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                let (rad, hh) = (f64::from(radius), f64::from(half_height));
                round_axes(&mut axes, r[1], rad, 2.0 * hh, sin_tilt, cos_tilt);
                let top =
                    origin.z + hh * r[1].z.abs() + rad * (1.0 - r[1].z.powi(2)).max(0.0).sqrt();
                (origin, top)
            }
            Shape::Capsule { a, b, radius } => {
                let (pa, pb) = (
                    dvec(p.to_world.transform_point3a(a)),
                    dvec(p.to_world.transform_point3a(b)),
                );
                let rad = f64::from(radius);
                let Some(axis) = (pb - pa).try_normalize() else {
                    continue;
                };
                round_axes(
                    &mut axes,
                    axis,
                    rad,
                    pa.distance(pb) + 2.0 * rad,
                    sin_tilt,
                    cos_tilt,
                );
                (0.5 * (pa + pb), pa.z.max(pb.z) + rad)
            }
        };
        axes.retain(|a| a.size + 2.0 * STROKE_SPARE <= GRIPPER_MAX_WIDTH);
        out[i] = Some(Object { centre, top, axes });
    }
    out
}

/// Closing options on a round body along `axis`: any direction when it
/// stands, across the axis when it lies.
fn round_axes(
    axes: &mut Vec<Axis>,
    axis: DVec3,
    radius: f64,
    full_length: f64,
    sin_tilt: f64,
    cos_tilt: f64,
) {
    if axis.z.abs() >= cos_tilt {
        axes.push(Axis {
            closing: DVec2::X,
            size: 2.0 * radius,
            length: 2.0 * radius,
            symmetric: true,
        });
    } else if axis.z.abs() <= sin_tilt
        && let Some(along) = axis.truncate().try_normalize()
    {
        axes.push(Axis {
            closing: along.perp(),
            size: 2.0 * radius,
            length: full_length * axis.truncate().length() + 2.0 * radius * axis.z.abs(),
            symmetric: false,
        });
    }
}

/// Height of the first surface a vertical ray meets at `xy` (m), −∞ for none.
fn surface(snap: &Snapshot, xy: DVec2) -> f64 {
    const FROM: f32 = 2.0;
    snap.nearest(
        Vec3A::new(xy.x as f32, xy.y as f32, FROM),
        Vec3A::NEG_Z,
        10.0,
    )
    .map_or(f64::NEG_INFINITY, |h| f64::from(FROM - h.t))
}

/// Commanded opening for an object `size` wide.
fn commanded(size: f64) -> f64 {
    (size + WIDTH_MARGIN).min(GRIPPER_MAX_WIDTH)
}

/// Whether the hand fits a grasp centred at `c` (base xy) closing along
/// `d` on an object whose top is at `top`: the pads reach a contact of at
/// least [`MIN_CONTACT`] above whatever is under them, and the housing clears
/// everything in its footprint.
fn fits(snap: &Snapshot, c: DVec2, d: DVec2, width: f64, top: f64) -> bool {
    let e = d.perp();
    let opening = (width + GRASP_OPENING_MARGIN).min(GRIPPER_MAX_WIDTH);
    let mut under: f64 = f64::NEG_INFINITY;
    for side in [-1.0, 1.0] {
        for along in [0.0, 1.0] {
            for across in [-0.5, 0.0, 0.5] {
                let p = c
                    + d * side * (0.5 * opening + along * FINGER_PAD_THICKNESS)
                    + e * across * FINGER_PAD_WIDTH;
                under = under.max(surface(snap, p));
            }
        }
    }
    let tip = (top - MAX_CONTACT).max(under + CLEARANCE);
    if top - tip < MIN_CONTACT {
        return false;
    }
    let housing = tip + FINGERTIP_BELOW_TCP + HAND_BODY_ABOVE_TCP - CLEARANCE;
    (-3..=3).all(|i| {
        (-1..=1).all(|j| {
            let p = c
                + d * (f64::from(i) / 3.0 * HAND_BODY_HALF_LENGTH)
                + e * (f64::from(j) * HAND_BODY_HALF_WIDTH);
            surface(snap, p) <= housing
        })
    })
}

/// Quality for closing an object `size` wide: 1 except near the end of the stroke.
fn stroke_fit(size: f64) -> f64 {
    1.0 - (size / GRIPPER_MAX_WIDTH).powi(8)
}

/// The labels of `frame`, rendered from `camera_pose` with `cfg`, of the
/// scene in `snap` with `n` objects.
pub fn grasp_labels(
    snap: &Snapshot,
    camera_pose: &DAffine3,
    cfg: &CameraConfig,
    frame: &Frame,
    n: usize,
) -> GraspLabels {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let k = cfg.intrinsics;
    let objs = objects(snap, n);
    let mut labels = GraspLabels {
        width: frame.width,
        height: frame.height,
        quality: vec![0.0; w * h],
        angle: vec![0.0; w * h],
        opening: vec![0.0; w * h],
        rectangles: Vec::new(),
    };
    for v in 0..h {
        for u in 0..w {
            let px = v * w + u;
            let (l, z) = (usize::from(frame.labels[px]), f64::from(frame.depth[px]));
            if l == 0 || z <= 0.0 {
                continue;
            }
            let Some(Some(o)) = objs.get(l - 1) else {
                continue;
            };
            let pixel = (u as f64 + 0.5, v as f64 + 0.5);
            let p = camera_pose.transform_point3(k.unproject(pixel.0, pixel.1, z));
            if p.z < o.top - TOP_BAND {
                continue;
            }
            let off = (p - o.centre).truncate();
            let mut best: Option<(f64, DVec2, f64)> = None;
            for a in &o.axes {
                let width = commanded(a.size);
                let (d, centred) = if a.symmetric {
                    // Any direction: the image's horizontal, so the label is a
                    // function of the image.
                    let Some(d) = closing_direction(camera_pose, &k, pixel, p.z, 0.0) else {
                        continue;
                    };
                    let tol = (a.size / 6.0).max(0.003);
                    if off.length() > tol {
                        continue;
                    }
                    (d, 1.0 - 0.5 * (off.length() / tol).powi(2))
                } else {
                    let (tol_d, tol_e) = (
                        (width / 6.0).max(0.003),
                        (0.5 * a.length - 0.25 * FINGER_PAD_WIDTH).max(0.002),
                    );
                    let (sd, se) = (off.dot(a.closing), off.dot(a.closing.perp()));
                    if sd.abs() > tol_d || se.abs() > tol_e {
                        continue;
                    }
                    (
                        a.closing,
                        (1.0 - 0.5 * (sd / tol_d).powi(2)) * (1.0 - 0.5 * (se / tol_e).powi(2)),
                    )
                };
                let q = stroke_fit(a.size) * centred;
                if q <= 0.0 || best.is_some_and(|b| b.0 >= q) {
                    continue;
                }
                if fits(snap, p.truncate(), d, width, o.top) {
                    best = Some((q, d, width));
                }
            }
            if let Some((q, d, width)) = best
                && let Some(angle) = image_angle(camera_pose, &k, p, d)
            {
                labels.quality[px] = q as f32;
                labels.angle[px] = angle as f32;
                labels.opening[px] = width as f32;
            }
        }
    }
    labels.rectangles = rectangles(snap, camera_pose, cfg, frame, &objs);
    labels
}

/// Whole grasps per object: half a jaw apart along each face pair's centre
/// line, or six directions through an upright cylinder's axis; each where it
/// is visible and fits.
fn rectangles(
    snap: &Snapshot,
    camera_pose: &DAffine3,
    cfg: &CameraConfig,
    frame: &Frame,
    objs: &[Option<Object>],
) -> Vec<LabelledGrasp> {
    let k = cfg.intrinsics;
    let w = frame.width as usize;
    let inv = camera_pose.inverse();
    let mut out = Vec::new();
    for (i, o) in objs.iter().enumerate() {
        let Some(o) = o else { continue };
        for a in &o.axes {
            let width = commanded(a.size);
            let tries: Vec<(DVec2, DVec2)> = if a.symmetric {
                (0..6)
                    .map(|s| {
                        (
                            DVec2::ZERO,
                            DVec2::from_angle(f64::from(s) * 30f64.to_radians()),
                        )
                    })
                    .collect()
            } else {
                // Along the whole centre line, half a jaw apart (Cornell's
                // annotators cover an object's graspable length likewise).
                let tol_e = (0.5 * a.length - 0.25 * FINGER_PAD_WIDTH).max(0.0);
                let n = (2.0 * tol_e / (0.5 * FINGER_PAD_WIDTH)).ceil() as usize;
                (0..=n)
                    .map(|k| {
                        let f = if n == 0 {
                            0.0
                        } else {
                            2.0 * k as f64 / n as f64 - 1.0
                        };
                        (a.closing.perp() * f * tol_e, a.closing)
                    })
                    .collect()
            };
            for (shift, d) in tries {
                let c = o.centre.truncate() + shift;
                let point = c.extend(o.top);
                // Visible: the pixel there shows this object near its top.
                let Some((u, v)) = k.project(inv.transform_point3(point)) else {
                    continue;
                };
                let (pu, pv) = (u.floor(), v.floor());
                if pu < 0.0 || pv < 0.0 || pu as u32 >= frame.width || pv as u32 >= frame.height {
                    continue;
                }
                let px = pv as usize * w + pu as usize;
                if usize::from(frame.labels[px]) != i + 1 {
                    continue;
                }
                if !fits(snap, c, d, width, o.top) {
                    continue;
                }
                if let Some(rect) =
                    image_rectangle(camera_pose, &k, point, d, width, FINGER_PAD_WIDTH)
                {
                    out.push(LabelledGrasp {
                        object: i,
                        rect,
                        width,
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests;
