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
//! Two scopes ([`LabelScope`]): `Scene` labels what the hand meets in the
//! cell (neighbours, walls, the rim); `Object` labels each object from its
//! own geometry and the bin's floor only, as Cornell's and Jacquard's labels
//! come from one object alone on a table. A network trained on `Object`
//! labels knows nothing of what rests on an object (GR-ConvNet's view).
//!
//! Ground truth: written beside the data set, never sent to a running process.

use duqim_shared::grasp::{ImageGrasp, closing_direction, image_angle, image_rectangle};
use duqim_shared::panda::limits::{
    self, FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH, FINGERTIP_BELOW_TCP, GRIPPER_MAX_WIDTH,
    HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH,
};
use duqim_shared::workcell::Container;
use glam::{DAffine3, DVec2, DVec3, Vec3A};

use crate::camera::{CameraConfig, Frame};
use crate::world::Snapshot;
use crate::world::environment::Tag;
use crate::world::snapshot::Shape;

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
/// A pixel is on the object's top when nothing of it lies this much higher
/// straight above the point seen (m); otherwise it is a side face.
const TOP_SLACK: f64 = 0.004;
/// Offsets are measured this far below the surface, where the pads hold (m).
const CONTACT_DEPTH: f64 = 0.01;
/// Spacing of the rays that sample the housing's footprint (m).
const HOUSING_STEP: f64 = 0.01;

/// What a label's hand must clear.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelScope {
    /// Everything in the cell: neighbours, what rests on the object, the
    /// bin's walls and rim.
    Scene,
    /// The object itself and the bin's floor only (Cornell, Jacquard).
    Object,
}

/// Vertical rays through the geometry a label considers.
#[derive(Clone, Copy)]
struct Rays<'a> {
    snap: &'a Snapshot,
    /// The bin the scene stands in.
    bin: &'a Container,
    /// `Some(i)`: only object `i`, over the bin's floor.
    only: Option<usize>,
}

impl Rays<'_> {
    /// The first surface a vertical ray meets at `xy`: its height (m) and what it is.
    fn surface_hit(&self, xy: DVec2) -> Option<(f64, Tag)> {
        const FROM: f32 = 2.0;
        let origin = Vec3A::new(xy.x as f32, xy.y as f32, FROM);
        match self.only {
            None => self
                .snap
                .nearest(origin, Vec3A::NEG_Z, 10.0)
                .map(|h| (f64::from(FROM - h.t), self.snap.primitives[h.index].tag)),
            Some(i) => Some(
                self.snap
                    .nearest_where(origin, Vec3A::NEG_Z, 10.0, |p| p.tag == Tag::Object(i))
                    .map_or((self.bin.centre.z, Tag::Container), |h| {
                        (f64::from(FROM - h.t), Tag::Object(i))
                    }),
            ),
        }
    }

    /// Height of the first surface a vertical ray meets at `xy` (m), −∞ for none.
    fn surface(&self, xy: DVec2) -> f64 {
        self.surface_hit(xy).map_or(f64::NEG_INFINITY, |h| h.0)
    }

    /// The top of object `i` straight above `xy`, if that is what is seen from above there.
    fn top_of(&self, xy: DVec2, i: usize) -> Option<f64> {
        self.surface_hit(xy)
            .and_then(|(z, tag)| (tag == Tag::Object(i)).then_some(z))
    }
}

/// One way to close on an object.
#[derive(Debug, Clone, Copy)]
struct Axis {
    /// Unit direction the offset from the centre is measured along: the
    /// contact faces' normal (boxes), the horizontal normal to the axis
    /// (lying round bodies), along the axis (a lying cylinder's flat ends),
    /// or the body's axis itself (upright round bodies, `symmetric`).
    normal: DVec3,
    /// Horizontal unit closing direction (base frame); unused when symmetric.
    closing: DVec2,
    /// The object's extent along it (m).
    size: f64,
    /// Its extent across it, where the pads sit (m).
    length: f64,
    /// Any closing direction works (an upright round body).
    symmetric: bool,
}

/// What the labels need of one object.
#[derive(Debug, Clone)]
struct Object {
    /// A point on the body's mid-planes (boxes) or axis (round bodies).
    centre: DVec3,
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
    let sin_tilt = MAX_FACE_TILT_DEG.to_radians().sin();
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
        let centre = match p.shape {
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
                        normal: n,
                        closing: d,
                        size: extent(h, d.extend(0.0)),
                        length: extent(h, d.perp().extend(0.0)),
                        symmetric: false,
                    });
                }
                origin
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                let (rad, hh) = (f64::from(radius), f64::from(half_height));
                round_axes(&mut axes, r[1], rad, 2.0 * hh, true, sin_tilt);
                origin
            }
            Shape::Capsule { a, b, radius } => {
                let (pa, pb) = (
                    dvec(p.to_world.transform_point3a(a)),
                    dvec(p.to_world.transform_point3a(b)),
                );
                let Some(axis) = (pb - pa).try_normalize() else {
                    continue;
                };
                // Rounded ends: no grasp along the axis.
                round_axes(
                    &mut axes,
                    axis,
                    f64::from(radius),
                    pa.distance(pb),
                    false,
                    sin_tilt,
                );
                0.5 * (pa + pb)
            }
        };
        axes.retain(|a| a.size + 2.0 * STROKE_SPARE <= GRIPPER_MAX_WIDTH);
        out[i] = Some(Object { centre, axes });
    }
    out
}

/// Closing options on a round body of `radius` whose straight part runs
/// `length` along `axis`: any direction when it stands; across the axis when
/// it lies, and along it too if its ends are `flat` (a cylinder, not a capsule).
fn round_axes(
    axes: &mut Vec<Axis>,
    axis: DVec3,
    radius: f64,
    length: f64,
    flat: bool,
    sin_tilt: f64,
) {
    let axis = if axis.z < 0.0 { -axis } else { axis };
    let (horizontal, vertical) = (axis.truncate().length(), axis.z);
    if horizontal <= sin_tilt {
        axes.push(Axis {
            normal: axis,
            closing: DVec2::X,
            size: 2.0 * radius,
            length: 2.0 * radius,
            symmetric: true,
        });
    } else if vertical <= sin_tilt
        && let Some(along) = axis.truncate().try_normalize()
    {
        // Horizontal extent along the axis: tilted flat ends add r·|a_z| a
        // side, rounded ends r.
        let span = length * horizontal + 2.0 * radius * if flat { vertical } else { 1.0 };
        axes.push(Axis {
            normal: along.perp().extend(0.0),
            closing: along.perp(),
            size: 2.0 * radius,
            length: span,
            symmetric: false,
        });
        if flat {
            axes.push(Axis {
                normal: along.extend(0.0),
                closing: along,
                size: span,
                length: 2.0 * radius,
                symmetric: false,
            });
        }
    }
}

/// Commanded opening for an object `size` wide.
fn commanded(size: f64) -> f64 {
    (size + WIDTH_MARGIN).min(GRIPPER_MAX_WIDTH)
}

/// Whether the hand fits a grasp centred at `c` (base xy) closing along
/// `d` on an object whose top there is `top`: the pads stay inside the bin
/// and reach a contact of at least [`MIN_CONTACT`] above whatever is under
/// them, and the housing clears everything in its footprint (sampled every
/// [`HOUSING_STEP`]) and, where it reaches over a wall, the rim.
/// With [`LabelScope::Object`] rays see only the object and the floor, and
/// the bin's walls are not there.
fn fits(rays: Rays, c: DVec2, d: DVec2, width: f64, top: f64) -> bool {
    let e = d.perp();
    let opening = limits::opening(width);
    let walls = rays.only.is_none();
    if walls && !rays.bin.pads_inside(c, d, opening) {
        return false;
    }
    let mut under: f64 = f64::NEG_INFINITY;
    for side in [-1.0, 1.0] {
        for along in [0.0, 0.5, 1.0] {
            for across in [-0.5, 0.0, 0.5] {
                let p = c
                    + d * side * (0.5 * opening + along * FINGER_PAD_THICKNESS)
                    + e * across * FINGER_PAD_WIDTH;
                under = under.max(rays.surface(p));
            }
        }
    }
    let tip = (top - MAX_CONTACT).max(under + CLEARANCE);
    if top - tip < MIN_CONTACT {
        return false;
    }
    let housing = tip + FINGERTIP_BELOW_TCP + HAND_BODY_ABOVE_TCP;
    let (half_l, half_w) = (HAND_BODY_HALF_LENGTH, HAND_BODY_HALF_WIDTH);
    let over_wall = [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
        .into_iter()
        .any(|(u, v)| {
            !rays
                .bin
                .contains_xy((c + d * u * half_l + e * v * half_w).extend(0.0), 0.0)
        });
    if walls && over_wall && housing < rays.bin.rim_z() + CLEARANCE {
        return false;
    }
    let (nl, nw) = (
        (half_l / HOUSING_STEP).ceil() as i32,
        (half_w / HOUSING_STEP).ceil() as i32,
    );
    (-nl..=nl).all(|i| {
        (-nw..=nw).all(|j| {
            let p = c
                + d * (f64::from(i) / f64::from(nl) * half_l)
                + e * (f64::from(j) / f64::from(nw) * half_w);
            rays.surface(p) <= housing - CLEARANCE
        })
    })
}

/// Quality for closing an object `size` wide: 1 except near the end of the stroke.
fn stroke_fit(size: f64) -> f64 {
    1.0 - (size / GRIPPER_MAX_WIDTH).powi(8)
}

/// How well centred a grasp at `p` (a point on the object's top) is for
/// closing along `a`: in (0, 1] inside the band, `None` outside. Offsets are
/// measured [`CONTACT_DEPTH`] below the surface, where the pads hold, so a
/// tilted object is centred on its body, not on its top.
fn centred(o: &Object, a: &Axis, p: DVec3) -> Option<f64> {
    let width = commanded(a.size);
    let q = p - DVec3::Z * CONTACT_DEPTH - o.centre;
    if a.symmetric {
        let tol = (width / 6.0).max(0.003);
        let off = (q - a.normal * q.dot(a.normal)).length();
        return (off <= tol).then(|| 1.0 - 0.5 * (off / tol).powi(2));
    }
    let (tol_d, tol_e) = (
        (width / 6.0).max(0.003),
        (0.5 * a.length - 0.25 * FINGER_PAD_WIDTH).max(0.002),
    );
    let (sd, se) = (q.dot(a.normal), q.truncate().dot(a.closing.perp()));
    (sd.abs() <= tol_d && se.abs() <= tol_e)
        .then(|| (1.0 - 0.5 * (sd / tol_d).powi(2)) * (1.0 - 0.5 * (se / tol_e).powi(2)))
}

/// Image angles tried, in order, for an object that closes in any direction:
/// the image's horizontal first, so the label is a function of the image.
const SYMMETRIC_ANGLES_DEG: [f64; 6] = [0.0, 30.0, -30.0, 60.0, -60.0, 90.0];

/// The labels of `frame`, rendered from `camera_pose` with `cfg`, of the
/// scene in `snap` with `n` objects standing in `bin`, in `scope`.
pub fn grasp_labels(
    snap: &Snapshot,
    bin: &Container,
    camera_pose: &DAffine3,
    cfg: &CameraConfig,
    frame: &Frame,
    n: usize,
    scope: LabelScope,
) -> GraspLabels {
    let rays = |i: usize| Rays {
        snap,
        bin,
        only: (scope == LabelScope::Object).then_some(i),
    };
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
            // On the top: the object itself is what lies straight above the point.
            let rays = rays(l - 1);
            let Some(top) = rays.top_of(p.truncate(), l - 1) else {
                continue;
            };
            if p.z < top - TOP_SLACK {
                continue;
            }
            let mut best: Option<(f64, DVec2, f64)> = None;
            for a in &o.axes {
                let Some(c) = centred(o, a, p) else { continue };
                let q = stroke_fit(a.size) * c;
                if best.is_some_and(|b| b.0 >= q) {
                    continue;
                }
                let width = commanded(a.size);
                let found = if a.symmetric {
                    SYMMETRIC_ANGLES_DEG.iter().find_map(|deg| {
                        let d = closing_direction(camera_pose, &k, pixel, p.z, deg.to_radians())?;
                        fits(rays, p.truncate(), d, width, top).then_some(d)
                    })
                } else {
                    fits(rays, p.truncate(), a.closing, width, top).then_some(a.closing)
                };
                if let Some(d) = found {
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
    labels.rectangles = rectangles(&rays, camera_pose, cfg, frame, &objs);
    labels
}

/// The point of object `o`'s top near `xy` that is centred for `a` (a
/// tilted object's centre line on its top is off its centre's xy): one
/// correction along the closing direction, `None` where the object is not
/// what is seen from above.
fn on_centre_line(rays: Rays, o: &Object, i: usize, a: &Axis, xy: DVec2) -> Option<DVec3> {
    let z = rays.top_of(xy, i)?;
    let p = xy.extend(z);
    if a.symmetric {
        return Some(p);
    }
    let q = p - DVec3::Z * CONTACT_DEPTH - o.centre;
    let along = a.normal.truncate().length();
    if along < 1e-6 {
        return Some(p);
    }
    let xy = xy - a.closing * (q.dot(a.normal) / along);
    rays.top_of(xy, i).map(|z| xy.extend(z))
}

/// Whole grasps per object: half a jaw apart along each centre line, or six
/// directions through an upright round body's axis; each where it is
/// visible from the camera, seen from above and fits.
fn rectangles<'a>(
    rays: &impl Fn(usize) -> Rays<'a>,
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
        let rays = rays(i);
        for a in &o.axes {
            let width = commanded(a.size);
            let tries: Vec<(DVec2, DVec2)> = if a.symmetric {
                // The axis where it leaves the top.
                let t = if a.normal.z.abs() > 1e-6 {
                    let top = rays.top_of(o.centre.truncate(), i).unwrap_or(o.centre.z);
                    (top - o.centre.z) / a.normal.z
                } else {
                    0.0
                };
                let at = (o.centre + a.normal * t).truncate();
                (0..6)
                    .map(|s| (at, DVec2::from_angle(f64::from(s) * 30f64.to_radians())))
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
                        (
                            o.centre.truncate() + a.closing.perp() * f * tol_e,
                            a.closing,
                        )
                    })
                    .collect()
            };
            for (xy, d) in tries {
                let Some(point) = on_centre_line(rays, o, i, a, xy) else {
                    continue;
                };
                // Visible: the pixel there shows this object.
                let Some((u, v)) = k.project(inv.transform_point3(point)) else {
                    continue;
                };
                let (pu, pv) = (u.floor(), v.floor());
                if pu < 0.0 || pv < 0.0 || pu as u32 >= frame.width || pv as u32 >= frame.height {
                    continue;
                }
                if usize::from(frame.labels[pv as usize * w + pu as usize]) != i + 1 {
                    continue;
                }
                if !fits(rays, point.truncate(), d, width, point.z) {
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
