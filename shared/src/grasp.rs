//! Top-down parallel-jaw grasps between the image and the base frame.
//!
//! A grasp map (the grasp network's output, the simulator's labels) says, per
//! pixel, how good a top-down grasp centred on the surface seen there is, the
//! angle in the image of the fingers' closing direction, and the opening.
//! The closing direction of a top-down grasp is horizontal, so its image
//! angle and its base-frame direction are related through the horizontal
//! plane at the grasp's height; these functions are that relation both ways.

use glam::{DAffine3, DVec2, DVec3};

use crate::msg::Intrinsics;

/// Unit of the width map: a value of 1 is this opening (m).
pub const WIDTH_SCALE: f64 = 0.1;

/// Grasps rated below this quality are not acted on (the planner's default
/// q_th). Perception's analytic fill-in serves every object whose network
/// grasps all fall below it, so that an object the network rates poorly
/// still gets the detector's grasps beside them.
pub const Q_TH: f32 = 0.05;

/// Planes of a grasp map, in order.
pub const MAP_PLANES: usize = 4;

/// Wraps a line's angle into (−π/2, π/2] (a grasp and its flip are the same).
pub fn wrap_half_turn(angle: f64) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    let a = (angle + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2;
    if a <= -FRAC_PI_2 { a + PI } else { a }
}

/// The image angle (rad, (−π/2, π/2], image x right, y down) of the
/// horizontal closing direction `closing` for a grasp centred at `point`
/// (base frame), seen by a camera at `base_T_camera`. `None` if the point or
/// the direction does not project (behind the camera).
pub fn image_angle(
    base_t_camera: &DAffine3,
    k: &Intrinsics,
    point: DVec3,
    closing: DVec2,
) -> Option<f64> {
    let inv = base_t_camera.inverse();
    let step = 0.01 * closing.try_normalize()?;
    let (u0, v0) = k.project(inv.transform_point3(point - step.extend(0.0)))?;
    let (u1, v1) = k.project(inv.transform_point3(point + step.extend(0.0)))?;
    let (du, dv) = (u1 - u0, v1 - v0);
    (du.abs() + dv.abs() > 1e-9).then(|| wrap_half_turn(dv.atan2(du)))
}

/// The horizontal unit closing direction (base frame, up to sign) of a grasp
/// centred on pixel (`u`, `v`) at height `z` with image angle `angle`: the
/// image line through the pixel at that angle, intersected with the plane at
/// `z`. `None` if the rays miss the plane (the camera looks along it).
pub fn closing_direction(
    base_t_camera: &DAffine3,
    k: &Intrinsics,
    (u, v): (f64, f64),
    z: f64,
    angle: f64,
) -> Option<DVec2> {
    let on_plane = |u: f64, v: f64| -> Option<DVec3> {
        let origin = base_t_camera.translation;
        let dir = base_t_camera.transform_vector3(k.unproject(u, v, 1.0));
        if dir.z.abs() < 1e-9 {
            return None;
        }
        let t = (z - origin.z) / dir.z;
        (t > 0.0).then(|| origin + dir * t)
    };
    let (c, s) = (angle.cos(), angle.sin());
    let a = on_plane(u - 2.0 * c, v - 2.0 * s)?;
    let b = on_plane(u + 2.0 * c, v + 2.0 * s)?;
    (b - a).truncate().try_normalize()
}

/// Where a grasp at `point` (base frame) with horizontal closing direction
/// `closing` and opening `width` (m) appears in the image: centre pixel,
/// image angle, and the pixel lengths of the opening and of a jaw `jaw` m
/// wide across it. `None` if any of it does not project.
pub fn image_rectangle(
    base_t_camera: &DAffine3,
    k: &Intrinsics,
    point: DVec3,
    closing: DVec2,
    width: f64,
    jaw: f64,
) -> Option<ImageGrasp> {
    let inv = base_t_camera.inverse();
    let d = closing.try_normalize()?.extend(0.0);
    let e = DVec3::new(-d.y, d.x, 0.0);
    let px = |p: DVec3| {
        k.project(inv.transform_point3(p))
            .map(|(u, v)| DVec2::new(u, v))
    };
    let centre = px(point)?;
    let length = px(point + d * 0.5 * width)?.distance(px(point - d * 0.5 * width)?);
    let height = px(point + e * 0.5 * jaw)?.distance(px(point - e * 0.5 * jaw)?);
    Some(ImageGrasp {
        u: centre.x,
        v: centre.y,
        angle: image_angle(base_t_camera, k, point, closing)?,
        length,
        height,
    })
}

/// A grasp rectangle in the image (the Cornell data set's form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageGrasp {
    /// Centre column (px).
    pub u: f64,
    /// Centre row (px).
    pub v: f64,
    /// Angle of the closing direction (rad, (−π/2, π/2]).
    pub angle: f64,
    /// Opening (px), along the angle.
    pub length: f64,
    /// Jaw size (px), across it.
    pub height: f64,
}

impl ImageGrasp {
    /// The rectangle's corners, counter-clockwise in image coordinates.
    pub fn corners(&self) -> [DVec2; 4] {
        let a = DVec2::from_angle(self.angle);
        let b = a.perp();
        let c = DVec2::new(self.u, self.v);
        let (l, h) = (0.5 * self.length, 0.5 * self.height);
        [
            c - a * l - b * h,
            c + a * l - b * h,
            c + a * l + b * h,
            c - a * l + b * h,
        ]
    }

    /// Intersection over union with `other` (exact, convex polygon clipping).
    pub fn iou(&self, other: &Self) -> f64 {
        let (a, b) = (self.corners(), other.corners());
        let inter = polygon_area(&clip(&a, &b));
        let union = polygon_area(&a) + polygon_area(&b) - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// The grasp-detection match of the Cornell protocol: IoU above 25 %
    /// and angles within 30° (as lines).
    pub fn matches(&self, truth: &Self) -> bool {
        let diff = wrap_half_turn(self.angle - truth.angle).abs();
        diff <= 30f64.to_radians() && self.iou(truth) > 0.25
    }
}

fn polygon_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i].perp_dot(p[(i + 1) % n]))
        .sum::<f64>()
        .abs()
        * 0.5
}

/// Sutherland–Hodgman: `subject` clipped by the convex polygon `by`.
fn clip(subject: &[DVec2], by: &[DVec2]) -> Vec<DVec2> {
    let orientation = if polygon_signed_area(by) >= 0.0 {
        1.0
    } else {
        -1.0
    };
    let mut out: Vec<DVec2> = subject.to_vec();
    for i in 0..by.len() {
        let (a, b) = (by[i], by[(i + 1) % by.len()]);
        let inside = |p: DVec2| orientation * (b - a).perp_dot(p - a) >= 0.0;
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (pin, qin) = (inside(p), inside(q));
            if pin {
                out.push(p);
            }
            if pin != qin {
                let (dp, dq) = ((b - a).perp_dot(p - a), (b - a).perp_dot(q - a));
                out.push(p + (q - p) * (dp / (dp - dq)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

fn polygon_signed_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>() * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::look_at;

    fn cameras() -> Vec<DAffine3> {
        let target = DVec3::new(0.5, 0.0, 0.0);
        [
            DVec3::new(0.5, 0.0, 0.55),
            DVec3::new(0.3, -0.15, 0.5),
            DVec3::new(0.75, 0.2, 0.35),
        ]
        .into_iter()
        .map(|eye| look_at(eye, target))
        .collect()
    }

    #[test]
    fn angles_round_trip_between_image_and_base_frame() {
        let k = Intrinsics::d435_like(320, 240);
        for cam in cameras() {
            for (i, deg) in [-80.0f64, -45.0, 0.0, 10.0, 60.0, 90.0]
                .into_iter()
                .enumerate()
            {
                let point = DVec3::new(0.45 + 0.02 * i as f64, -0.03, 0.04);
                let closing = DVec2::from_angle(deg.to_radians());
                let angle = image_angle(&cam, &k, point, closing).unwrap();
                assert!(angle > -core::f64::consts::FRAC_PI_2);
                assert!(angle <= core::f64::consts::FRAC_PI_2);
                let (u, v) = k.project(cam.inverse().transform_point3(point)).unwrap();
                let back = closing_direction(&cam, &k, (u, v), point.z, angle).unwrap();
                // Lines: the same up to sign.
                assert!(
                    back.dot(closing).abs() > 1.0 - 1e-6,
                    "{deg}° from {:?}: got {back}",
                    cam.translation
                );
            }
        }
        // Straight down, image x is base -y for look_at (x right): a direction along
        // base y is horizontal in the image.
        let top = look_at(DVec3::new(0.5, 0.0, 0.6), DVec3::new(0.5, 0.0, 0.0));
        let a = image_angle(&top, &k, DVec3::new(0.5, 0.0, 0.0), DVec2::Y).unwrap();
        assert!(a.abs() < 1e-6 || (a.abs() - core::f64::consts::FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn wrapping_keeps_lines() {
        use core::f64::consts::{FRAC_PI_2, PI};
        assert!((wrap_half_turn(PI) - 0.0).abs() < 1e-12);
        assert!((wrap_half_turn(-FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_half_turn(FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_half_turn(0.75 * PI) + 0.25 * PI).abs() < 1e-12);
    }

    #[test]
    fn rectangle_iou_and_the_cornell_match() {
        let g = ImageGrasp {
            u: 100.0,
            v: 80.0,
            angle: 0.3,
            length: 40.0,
            height: 15.0,
        };
        assert!((g.iou(&g) - 1.0).abs() < 1e-9);
        // Half the rectangle shifted away along its length: overlap 1/3.
        let a = DVec2::from_angle(0.3) * 20.0;
        let shifted = ImageGrasp {
            u: g.u + a.x,
            v: g.v + a.y,
            ..g
        };
        assert!((g.iou(&shifted) - 1.0 / 3.0).abs() < 1e-9);
        assert!(g.matches(&shifted));
        // Turned by 40°: the angle test fails whatever the overlap.
        let turned = ImageGrasp {
            angle: 0.3 + 40f64.to_radians(),
            ..g
        };
        assert!(!g.matches(&turned));
        // Flipped by π is the same grasp.
        let flipped = ImageGrasp {
            angle: 0.3 - core::f64::consts::PI,
            ..g
        };
        assert!(g.matches(&flipped));
        let far = ImageGrasp { u: 300.0, ..g };
        assert_eq!(g.iou(&far), 0.0);
    }

    #[test]
    fn rectangles_project_the_opening() {
        let k = Intrinsics::d435_like(320, 240);
        let top = look_at(DVec3::new(0.5, 0.0, 0.5), DVec3::new(0.5, 0.0, 0.0));
        let r = image_rectangle(&top, &k, DVec3::new(0.5, 0.0, 0.0), DVec2::X, 0.05, 0.02).unwrap();
        // 5 cm at 0.5 m: fx · 0.05 / 0.5 px.
        assert!((r.length - k.fx * 0.1).abs() < 0.5, "{r:?}");
        assert!((r.height - k.fx * 0.04).abs() < 0.5, "{r:?}");
        assert!((r.u - k.cx).abs() < 1.0 && (r.v - k.cy).abs() < 1.0);
    }
}
