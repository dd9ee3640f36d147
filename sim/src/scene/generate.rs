//! Seeded scene generators for the paper's two experiment families.

use duqim_shared::msg::ShapeKind;
use glam::{Quat, Vec2, Vec3};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::catalogue::{ObjectFamily, Role};
use super::file::{srgb_to_linear, volume};
use super::{BIN, ObjectSpec, PlacedObject, Scene};
use crate::error::{Result, SimError};

/// The experiment families.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// 3–6 objects in deliberate stacks: a tube on a box on a board, two boxes
    /// side by side under a board, a can on a package.
    Orderly,
    /// 8–15 objects dropped one by one into the bin and settled.
    Random,
    /// One object of any kind at rest, anywhere in the bin: the grasp checks' scenes.
    Isolated,
}

impl Family {
    /// The family's default object count range.
    pub fn default_counts(self) -> (usize, usize) {
        match self {
            Family::Orderly => (3, 6),
            Family::Random => (8, 15),
            Family::Isolated => (1, 1),
        }
    }

    /// Lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Family::Orderly => "orderly",
            Family::Random => "random",
            Family::Isolated => "isolated",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "orderly" => Ok(Family::Orderly),
            "random" => Ok(Family::Random),
            "isolated" => Ok(Family::Isolated),
            other => Err(SimError::ImpossibleScene(format!(
                "unknown family \"{other}\"; expected orderly, random or isolated"
            ))),
        }
    }
}

/// Gap left between stacked objects at spawn (m), so nothing starts interpenetrating.
const GAP: f32 = 0.0005;

/// Half height of an object in its placement orientation (tubes lie down).
pub(crate) fn vertical_half(spec: &ObjectSpec) -> f32 {
    match spec.shape {
        ShapeKind::Tube => spec.half_extents.x,
        _ => spec.half_extents.z,
    }
}

/// Rotation that puts the object in its placement orientation before yaw.
fn rest_rotation(spec: &ObjectSpec) -> Quat {
    match spec.shape {
        // Local z (the tube's axis) along x.
        ShapeKind::Tube => Quat::from_rotation_y(core::f32::consts::FRAC_PI_2),
        _ => Quat::IDENTITY,
    }
}

/// Half sizes of the footprint along the yaw frame's x and y.
fn footprint(spec: &ObjectSpec) -> Vec2 {
    let h = spec.half_extents;
    match spec.shape {
        ShapeKind::Box | ShapeKind::Plate => Vec2::new(h.x, h.y),
        ShapeKind::Cylinder => Vec2::splat(h.x),
        ShapeKind::Tube => Vec2::new(h.z, h.x),
    }
}

fn sample(rng: &mut ChaCha8Rng, f: &ObjectFamily) -> ObjectSpec {
    let mut h = Vec3::ZERO;
    for k in 0..3 {
        h[k] = rng.random_range(f.half_min[k]..=f.half_max[k]);
    }
    if matches!(f.shape, ShapeKind::Cylinder | ShapeKind::Tube) {
        h.y = h.x;
    }
    if f.shape == ShapeKind::Tube {
        h.z = h.z.max(h.x * 1.5);
    }
    let colour = *f.colours.choose(rng).unwrap_or(&[128, 128, 128]);
    ObjectSpec {
        family: f.name.clone(),
        shape: f.shape,
        half_extents: h,
        mass: f.density * volume(f.shape, h),
        friction: f.friction,
        colour: colour.map(srgb_to_linear),
        texture: *f.textures.choose(rng).unwrap_or(&super::Texture::Plain),
        fragile: f.fragile,
        max_impact_speed: f.max_impact_speed,
    }
}

/// Picks a family by weight and samples an instance of it.
fn draw(rng: &mut ChaCha8Rng, families: &[&ObjectFamily]) -> Option<ObjectSpec> {
    let family = pick(rng, families)?;
    Some(sample(rng, family))
}

fn pick<'a>(rng: &mut ChaCha8Rng, families: &[&'a ObjectFamily]) -> Option<&'a ObjectFamily> {
    families
        .choose_weighted(rng, |f| f.weight.max(1e-6))
        .ok()
        .copied()
}

/// Generates a scene of `family` from `seed`, with between `counts.0` and
/// `counts.1` objects drawn from `catalogue`. Deterministic for a seed.
pub fn generate(
    family: Family,
    seed: u64,
    catalogue: &[ObjectFamily],
    counts: (usize, usize),
) -> Result<Scene> {
    let (lo, hi) = counts;
    if lo == 0 || lo > hi || hi > duqim_shared::MAX_OBJECTS {
        return Err(SimError::ImpossibleScene(format!(
            "object counts {lo}..={hi} must satisfy 1 ≤ min ≤ max ≤ {}",
            duqim_shared::MAX_OBJECTS
        )));
    }
    let supports: Vec<&ObjectFamily> = catalogue
        .iter()
        .filter(|f| f.role == Role::Support)
        .collect();
    let tops: Vec<&ObjectFamily> = catalogue.iter().filter(|f| f.role == Role::Top).collect();
    if supports.is_empty() || tops.is_empty() {
        return Err(SimError::ImpossibleScene(
            "the catalogue needs at least one `support` and one `top` family".into(),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = rng.random_range(lo..=hi);
    // Placement is by rejection sampling; retry with fresh draws a few times.
    for _ in 0..50 {
        let attempt = match family {
            Family::Orderly => orderly(&mut rng, n, &supports, &tops),
            Family::Random => random_pile(&mut rng, n, &supports, &tops),
            Family::Isolated => isolated(&mut rng, catalogue),
        };
        if let Some(objects) = attempt {
            return Ok(Scene {
                family: family.name().into(),
                seed,
                objects,
                settle: family == Family::Random,
            });
        }
    }
    Err(SimError::ImpossibleScene(format!(
        "{n} objects of this catalogue do not fit in the bin ({:.2} × {:.2} m); use fewer or smaller objects",
        2.0 * BIN.half_inner[0],
        2.0 * BIN.half_inner[1]
    )))
}

/// A stack being built: objects relative to the stack's centre and yaw.
struct Stack {
    members: Vec<(ObjectSpec, Vec2, f32)>, // spec, offset in the stack frame, z of its centre
    radius: f32,
}

impl Stack {
    fn new() -> Self {
        Self {
            members: Vec::new(),
            radius: 0.0,
        }
    }

    /// Puts `spec` on top of the member `on` (or on the floor), offset in the stack frame.
    fn put(&mut self, spec: ObjectSpec, on: Option<usize>, offset: Vec2) -> usize {
        let base = on.map_or(BIN.centre.z, |k| {
            let (s, _, z) = &self.members[k];
            z + vertical_half(s)
        });
        let z = base + vertical_half(&spec) + GAP;
        let fp = footprint(&spec);
        self.radius = self.radius.max(offset.length() + fp.length());
        self.members.push((spec, offset, z));
        self.members.len() - 1
    }
}

fn orderly(
    rng: &mut ChaCha8Rng,
    n: usize,
    supports: &[&ObjectFamily],
    tops: &[&ObjectFamily],
) -> Option<Vec<PlacedObject>> {
    let boxes: Vec<&ObjectFamily> = tops
        .iter()
        .copied()
        .filter(|f| f.shape == ShapeKind::Box)
        .collect();
    let boards: Vec<&ObjectFamily> = supports
        .iter()
        .copied()
        .filter(|f| f.shape == ShapeKind::Plate)
        .collect();
    let mut stacks = Vec::new();
    let mut left = n;
    while left > 0 {
        let mut s = Stack::new();
        // Templates that fit the count left; the bigger the better at first.
        let template = match left {
            1 => 0,
            2 => 1,
            _ => rng.random_range(2..=4),
        };
        match template {
            // A lone small object.
            0 => {
                s.put(draw(rng, tops)?, None, Vec2::ZERO);
            }
            // A top on a support.
            1 => {
                let base = s.put(draw(rng, supports)?, None, Vec2::ZERO);
                s.put(draw(rng, tops)?, Some(base), jitter(rng, 0.01));
            }
            // A top on a box on a support (tube on a box on a board).
            2 => {
                let base = s.put(draw(rng, supports)?, None, Vec2::ZERO);
                let mid_family = pick(rng, if boxes.is_empty() { tops } else { &boxes })?;
                let mid = s.put(sample(rng, mid_family), Some(base), jitter(rng, 0.008));
                s.put(draw(rng, tops)?, Some(mid), jitter(rng, 0.004));
            }
            // Two equal boxes side by side under a board, maybe a top on it.
            _ => {
                let board_family = pick(rng, if boards.is_empty() { supports } else { &boards })?;
                let board = sample(rng, board_family);
                let box_family = pick(rng, if boxes.is_empty() { tops } else { &boxes })?;
                let leg = sample(rng, box_family);
                let d = board.half_extents.x * 0.62;
                if footprint(&leg).x >= d {
                    return None;
                }
                let a = s.put(leg.clone(), None, Vec2::new(-d, 0.0));
                let mut other = leg;
                other.colour = sample(rng, box_family).colour;
                s.put(other, None, Vec2::new(d, 0.0));
                let top_of_board = s.put(board, Some(a), Vec2::ZERO);
                if left >= 4 && rng.random_bool(0.5) {
                    s.put(draw(rng, tops)?, Some(top_of_board), jitter(rng, 0.01));
                }
            }
        }
        left = left.saturating_sub(s.members.len());
        stacks.push(s);
    }
    // Trim if the last template overshot the count.
    let mut objects = place_stacks(rng, &stacks)?;
    objects.truncate(n);
    Some(objects)
}

fn jitter(rng: &mut ChaCha8Rng, r: f32) -> Vec2 {
    Vec2::new(rng.random_range(-r..=r), rng.random_range(-r..=r))
}

/// Places stacks at non-overlapping spots in the bin, each with its own yaw.
fn place_stacks(rng: &mut ChaCha8Rng, stacks: &[Stack]) -> Option<Vec<PlacedObject>> {
    let mut centres: Vec<(Vec2, f32)> = Vec::new();
    let mut out = Vec::new();
    for s in stacks {
        let (hx, hy) = (BIN.half_inner[0] - s.radius, BIN.half_inner[1] - s.radius);
        if hx <= 0.0 || hy <= 0.0 {
            return None;
        }
        let centre = (0..200).find_map(|_| {
            let c = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy));
            centres
                .iter()
                .all(|(o, r)| o.distance(c) > r + s.radius + 0.01)
                .then_some(c)
        })?;
        centres.push((centre, s.radius));
        let yaw = rng.random_range(-core::f32::consts::PI..core::f32::consts::PI);
        let turn = Quat::from_rotation_z(yaw);
        for (spec, offset, z) in &s.members {
            let xy = centre + Vec2::from_angle(yaw).rotate(*offset);
            let small_yaw = Quat::from_rotation_z(rng.random_range(-0.1..=0.1));
            out.push(PlacedObject {
                rotation: turn * small_yaw * rest_rotation(spec),
                position: Vec3::new(BIN.centre.x + xy.x, BIN.centre.y + xy.y, *z),
                spec: spec.clone(),
            });
        }
    }
    Some(out)
}

/// One object of any family at rest in its placement orientation, with a
/// random yaw, anywhere its footprint fits inside the bin.
fn isolated(rng: &mut ChaCha8Rng, catalogue: &[ObjectFamily]) -> Option<Vec<PlacedObject>> {
    let all: Vec<&ObjectFamily> = catalogue.iter().collect();
    let spec = draw(rng, &all)?;
    let r = footprint(&spec).length();
    let (hx, hy) = (BIN.half_inner[0] - r - 0.005, BIN.half_inner[1] - r - 0.005);
    if hx <= 0.0 || hy <= 0.0 {
        return None;
    }
    let xy = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy));
    let yaw =
        Quat::from_rotation_z(rng.random_range(-core::f32::consts::PI..core::f32::consts::PI));
    Some(vec![PlacedObject {
        rotation: yaw * rest_rotation(&spec),
        position: Vec3::new(
            BIN.centre.x + xy.x,
            BIN.centre.y + xy.y,
            BIN.centre.z + vertical_half(&spec) + GAP,
        ),
        spec,
    }])
}

fn random_pile(
    rng: &mut ChaCha8Rng,
    n: usize,
    supports: &[&ObjectFamily],
    tops: &[&ObjectFamily],
) -> Option<Vec<PlacedObject>> {
    // Flat supports first, so they end up under the small objects.
    let n_supports = (n / 4).max(2).min(n);
    let mut specs: Vec<ObjectSpec> = (0..n_supports)
        .map(|_| draw(rng, supports))
        .collect::<Option<_>>()?;
    specs.sort_by(|a, b| footprint(b).length().total_cmp(&footprint(a).length()));
    for _ in n_supports..n {
        specs.push(draw(rng, tops)?);
    }
    let mut out = Vec::with_capacity(n);
    for spec in specs {
        let r = footprint(&spec).length().min(BIN.half_inner[0] - 0.01);
        let (hx, hy) = (BIN.half_inner[0] - r, BIN.half_inner[1] - r);
        let xy = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy)) * 0.8;
        let yaw =
            Quat::from_rotation_z(rng.random_range(-core::f32::consts::PI..core::f32::consts::PI));
        let tilt = Quat::from_rotation_x(rng.random_range(-0.3..=0.3))
            * Quat::from_rotation_y(rng.random_range(-0.3..=0.3));
        out.push(PlacedObject {
            rotation: yaw * tilt * rest_rotation(&spec),
            // The world drops each object from above the pile; z is a floor.
            position: Vec3::new(
                BIN.centre.x + xy.x,
                BIN.centre.y + xy.y,
                BIN.centre.z + 0.05,
            ),
            spec,
        });
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::default_catalogue;

    #[test]
    fn isolated_scenes_hold_one_resting_object_inside_the_bin() {
        let cat = default_catalogue();
        let mut kinds = std::collections::BTreeSet::new();
        for seed in 0..40 {
            let s = generate(
                Family::Isolated,
                seed,
                &cat,
                Family::Isolated.default_counts(),
            )
            .unwrap();
            assert_eq!(s.objects.len(), 1);
            let o = &s.objects[0];
            assert!(BIN.contains_xy(o.position, footprint(&o.spec).length()));
            assert!((o.position.z - BIN.centre.z - vertical_half(&o.spec)).abs() < 0.001);
            assert!(!s.settle);
            kinds.insert(o.spec.family.clone());
        }
        assert!(kinds.len() >= 5, "{kinds:?}");
    }

    #[test]
    fn same_seed_same_scene_and_counts_in_range() {
        let cat = default_catalogue();
        for family in [Family::Orderly, Family::Random] {
            for seed in 0..20 {
                let a = generate(family, seed, &cat, family.default_counts()).unwrap();
                let b = generate(family, seed, &cat, family.default_counts()).unwrap();
                assert_eq!(a, b);
                let (lo, hi) = family.default_counts();
                assert!(
                    (lo..=hi).contains(&a.objects.len()),
                    "{family:?} {seed}: {}",
                    a.objects.len()
                );
                for o in &a.objects {
                    assert!(
                        BIN.contains_xy(o.position, 0.0),
                        "{family:?} {seed}: {:?}",
                        o.position
                    );
                    assert!(o.spec.mass > 0.0 && o.spec.mass.is_finite());
                }
            }
        }
        let a = generate(Family::Orderly, 1, &cat, (3, 6)).unwrap();
        let b = generate(Family::Orderly, 2, &cat, (3, 6)).unwrap();
        assert_ne!(a, b);
    }

    #[test]
    fn a_rebuilt_scene_differs_by_millimetres_and_is_repeatable() {
        let cat = default_catalogue();
        let a = generate(Family::Orderly, 7, &cat, Family::Orderly.default_counts()).unwrap();
        assert_eq!(a.clone().rebuilt(0), a);
        let (r1, r1_again, r2) = (
            a.clone().rebuilt(1),
            a.clone().rebuilt(1),
            a.clone().rebuilt(2),
        );
        assert_eq!(r1, r1_again);
        assert_ne!(r1, r2);
        for (o, p) in a.objects.iter().zip(&r1.objects) {
            let d = (o.position - p.position).length();
            assert!(d > 0.0 && d <= 0.0015 * 2f32.sqrt() + 1e-6, "moved {d}");
            assert_eq!(o.position.z, p.position.z);
            assert!(o.rotation.angle_between(p.rotation) <= 1.0f32.to_radians() + 1e-4);
        }
    }

    #[test]
    fn orderly_scenes_stack_small_objects_on_flat_supports() {
        // Across seeds, most orderly scenes put something on a support.
        let cat = default_catalogue();
        let stacked = (0..30)
            .filter(|&seed| {
                let s = generate(Family::Orderly, seed, &cat, (3, 6)).unwrap();
                let floor = BIN.centre.z;
                s.objects
                    .iter()
                    .any(|o| o.position.z - vertical_half(&o.spec) > floor + 0.005)
            })
            .count();
        assert!(stacked >= 25, "{stacked}/30 scenes had a stack");
    }

    #[test]
    fn objects_fit_the_franka_hand() {
        let cat = default_catalogue();
        for seed in 0..20 {
            for o in generate(Family::Random, seed, &cat, (8, 15))
                .unwrap()
                .objects
            {
                let fp = footprint(&o.spec);
                assert!(2.0 * fp.min_element() <= 0.075, "{}: {fp}", o.spec.family);
            }
        }
    }
}
