//! Analytic ray intersection with a [`Snapshot`] of the scene.
//!
//! Rays are tested analytically in each primitive's frame, after a
//! bounding-sphere reject: for the few dozen primitives of a bin scene this is
//! several times faster than a general BVH ray cast with GJK for round shapes.

use glam::Vec3A;

use crate::world::snapshot::{Primitive, Shape, Snapshot};

/// What a ray hit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    pub t: f32,
    /// World-space unit normal.
    pub normal: Vec3A,
    /// Hit point in the primitive's frame (for textures).
    pub local: Vec3A,
    pub index: usize,
}

impl Snapshot {
    /// The nearest hit along the unit direction `dir` within `max_t`.
    pub(crate) fn nearest(&self, origin: Vec3A, dir: Vec3A, max_t: f32) -> Option<Hit> {
        self.nearest_where(origin, dir, max_t, |_| true)
    }

    /// As [`Snapshot::nearest`], among the primitives that `keep` accepts.
    pub(crate) fn nearest_where(
        &self,
        origin: Vec3A,
        dir: Vec3A,
        max_t: f32,
        keep: impl Fn(&Primitive) -> bool,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut limit = max_t;
        for (index, p) in self.primitives.iter().enumerate() {
            if !keep(p) || !sphere_hit(p, origin, dir, limit) {
                continue;
            }
            let o = p.to_local.transform_point3a(origin);
            let d = p.to_local.transform_vector3a(dir);
            if let Some((t, n)) = intersect(&p.shape, o, d, limit) {
                limit = t;
                best = Some(Hit {
                    t,
                    normal: p.to_world.transform_vector3a(n).normalize(),
                    local: o + d * t,
                    index,
                });
            }
        }
        best
    }

    /// Whether anything lies along `dir` within `max_t` (shadow rays).
    pub(crate) fn any(&self, origin: Vec3A, dir: Vec3A, max_t: f32) -> bool {
        self.primitives.iter().any(|p| {
            sphere_hit(p, origin, dir, max_t) && {
                let o = p.to_local.transform_point3a(origin);
                let d = p.to_local.transform_vector3a(dir);
                intersect(&p.shape, o, d, max_t).is_some()
            }
        })
    }
}

/// Conservative reject by the bounding sphere.
#[inline]
fn sphere_hit(p: &Primitive, o: Vec3A, d: Vec3A, max_t: f32) -> bool {
    let oc = p.centre - o;
    let along = oc.dot(d);
    let dist2 = oc.length_squared() - along * along;
    dist2 <= p.radius2 && along + p.radius2.sqrt() >= 0.0 && along - p.radius2.sqrt() <= max_t
}

/// Nearest entry of a ray into a solid shape: `(t, local normal)`, `t ∈ [0, max_t]`.
fn intersect(shape: &Shape, o: Vec3A, d: Vec3A, max_t: f32) -> Option<(f32, Vec3A)> {
    match *shape {
        Shape::Cuboid(h) => cuboid(h, o, d, max_t),
        Shape::Cylinder {
            radius,
            half_height,
        } => cylinder(radius, half_height, o, d, max_t),
        Shape::Capsule { a, b, radius } => capsule(a, b, radius, o, d, max_t),
    }
}

fn cuboid(h: Vec3A, o: Vec3A, d: Vec3A, max_t: f32) -> Option<(f32, Vec3A)> {
    let inv = d.recip();
    let t1 = (-h - o) * inv;
    let t2 = (h - o) * inv;
    let tmin = t1.min(t2);
    let tmax = t1.max(t2);
    let near = tmin.max_element();
    let far = tmax.min_element();
    if near > far || far < 0.0 || near > max_t || near < 0.0 {
        return None;
    }
    let axis = if near == tmin.x {
        0
    } else if near == tmin.y {
        1
    } else {
        2
    };
    let mut n = Vec3A::ZERO;
    n[axis] = -d[axis].signum();
    Some((near, n))
}

fn cylinder(r: f32, hh: f32, o: Vec3A, d: Vec3A, max_t: f32) -> Option<(f32, Vec3A)> {
    let mut best: Option<(f32, Vec3A)> = None;
    // Side: x² + z² = r².
    let a = d.x * d.x + d.z * d.z;
    if a > 1e-12 {
        let b = o.x * d.x + o.z * d.z;
        let c = o.x * o.x + o.z * o.z - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let y = o.y + t * d.y;
            if t >= 0.0 && t <= max_t && y.abs() <= hh {
                best = Some((t, Vec3A::new(o.x + t * d.x, 0.0, o.z + t * d.z) / r));
            }
        }
    }
    // Caps: y = ±hh.
    if d.y.abs() > 1e-12 {
        let side = if o.y > 0.0 { 1.0 } else { -1.0 };
        let t = (side * hh - o.y) / d.y;
        let (x, z) = (o.x + t * d.x, o.z + t * d.z);
        if t >= 0.0 && t <= max_t && x * x + z * z <= r * r && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, Vec3A::new(0.0, side, 0.0)));
        }
    }
    best
}

fn capsule(a: Vec3A, b: Vec3A, r: f32, o: Vec3A, d: Vec3A, max_t: f32) -> Option<(f32, Vec3A)> {
    // Ray against the capsule a–b of radius r (the classic closed form).
    let ba = b - a;
    let oa = o - a;
    let baba = ba.dot(ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(oa);
    let rdoa = d.dot(oa);
    let oaoa = oa.dot(oa);
    let qa = baba - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - r * r * baba;
    let h = qb * qb - qa * qc;
    if h >= 0.0 && qa > 1e-12 {
        let t = (-qb - h.sqrt()) / qa;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba {
            return (t >= 0.0 && t <= max_t).then(|| {
                let p = o + d * t;
                let axis_point = a + ba * (y / baba);
                (t, (p - axis_point) / r)
            });
        }
    }
    // Caps: the sphere at whichever end the side test points to.
    let mut best: Option<(f32, Vec3A)> = None;
    for centre in [a, b] {
        let oc = o - centre;
        let bb = oc.dot(d);
        let cc = oc.dot(oc) - r * r;
        let disc = bb * bb - cc;
        if disc >= 0.0 {
            let t = -bb - disc.sqrt();
            if t >= 0.0 && t <= max_t && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, (o + d * t - centre) / r));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use rapier3d::prelude::Ray;

    /// Signed distance to the surface (positive outside).
    fn distance_to_surface(shape: &Shape, p: Vec3A) -> f32 {
        match *shape {
            Shape::Cuboid(h) => {
                let q = p.abs() - h;
                q.max(Vec3A::ZERO).length() + q.max_element().min(0.0)
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                let dx = (p.x * p.x + p.z * p.z).sqrt() - radius;
                let dy = p.y.abs() - half_height;
                (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt() + dx.max(dy).min(0.0)
            }
            Shape::Capsule { a, b, radius } => {
                let ba = b - a;
                let h = ((p - a).dot(ba) / ba.dot(ba)).clamp(0.0, 1.0);
                (p - a - ba * h).length() - radius
            }
        }
    }

    #[test]
    fn analytic_hits_are_exact_and_match_parry() {
        use rapier3d::parry::query::RayCast;
        use rapier3d::parry::shape::{Capsule, Cuboid, Cylinder};
        let shapes: Vec<(Shape, Box<dyn RayCast>)> = vec![
            (
                Shape::Cuboid(Vec3A::new(0.1, 0.05, 0.02)),
                Box::new(Cuboid::new(Vec3::new(0.1, 0.05, 0.02))),
            ),
            (
                Shape::Cylinder {
                    radius: 0.03,
                    half_height: 0.05,
                },
                Box::new(Cylinder::new(0.05, 0.03)),
            ),
            (
                Shape::Capsule {
                    a: Vec3A::new(0.0, 0.0, -0.04),
                    b: Vec3A::new(0.0, 0.0, 0.04),
                    radius: 0.02,
                },
                Box::new(Capsule::new(
                    Vec3::new(0.0, 0.0, -0.04),
                    Vec3::new(0.0, 0.0, 0.04),
                    0.02,
                )),
            ),
        ];
        let mut seed = 1u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        };
        for (shape, reference) in &shapes {
            let mut hits = 0;
            for _ in 0..2000 {
                let o = Vec3::new(next(), next(), next()) * 0.3;
                let target = Vec3::new(next(), next(), next()) * 0.05;
                let d = (target - o).normalize();
                let ray = Ray::new(o, d);
                let ours = intersect(shape, o.into(), d.into(), 10.0);
                // Exact check by marching the signed distance along the ray:
                // nothing inside before the hit (or anywhere, for a miss).
                let end = ours.map_or(1.0, |(t, _)| t);
                let clear = (0..400).all(|k| {
                    let s = end * k as f32 / 400.0;
                    distance_to_surface(shape, Vec3A::from(o + d * s)) > -1e-5
                });
                let origin_inside = distance_to_surface(shape, Vec3A::from(o)) < 0.0;
                if origin_inside {
                    continue;
                }
                assert!(clear, "{shape:?}: the ray enters before {end} ({o} {d})");
                if let Some((t, _)) = ours {
                    hits += 1;
                    let p = Vec3A::from(o + d * t);
                    assert!(distance_to_surface(shape, p).abs() < 1e-5, "{shape:?}: {p}");
                }
                // parry agrees exactly on boxes and capsules. (Its cylinder ray
                // cast is iterative and can stop millimetres off the surface.)
                if !matches!(shape, Shape::Cylinder { .. }) {
                    let theirs = reference.cast_local_ray_and_get_normal(&ray, 10.0, true);
                    match (ours, theirs) {
                        (Some((t, n)), Some(h)) => {
                            assert!(
                                (t - h.time_of_impact).abs() < 1e-4,
                                "{shape:?}: {t} vs {}",
                                h.time_of_impact
                            );
                            assert!((Vec3::from(n) - h.normal).length() < 1e-3, "{shape:?}");
                        }
                        (None, None) => {}
                        (a, b) => panic!("{shape:?}: ours {a:?} vs parry {b:?} for ray {o} {d}"),
                    }
                }
            }
            assert!(hits > 100, "{shape:?}: {hits} hits");
        }
    }
}
