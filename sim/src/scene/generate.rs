//! Seeded scene generators for the paper's two experiment families.

use duqim_shared::msg::ShapeKind;
use duqim_shared::workcell::Workcell;
use glam::{Quat, Vec2, Vec3};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::catalogue::{ObjectFamily, Role};
use super::{BinGeometry, ObjectSpec, PlacedObject, Scene, srgb_to_linear, volume};
use crate::error::{Result, SimError};

/// The experiment families.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// 3–6 objects in deliberate stacks: a tube on a box on a board, two boxes
    /// side by side under a board, a can on a package.
    Orderly,
    /// 8–15 objects dropped one by one into the bin and settled.
    Random,
    /// One object of any kind at rest, anywhere in the bin: the grasp checks' scenes.
    Isolated,
    /// 4–6 objects in stacks built to test the hierarchy: supports that
    /// carry something and still offer an attractive grasp (a top at the
    /// end of a longer support, a strip across two supports, a board
    /// leaning on a package), fragile and liquid-filled tops among them.
    Hierarchy,
}

impl Family {
    /// The family's default object count range.
    pub fn default_counts(self) -> (usize, usize) {
        match self {
            Family::Orderly => (3, 6),
            Family::Random => (8, 15),
            Family::Isolated => (1, 1),
            Family::Hierarchy => (4, 6),
        }
    }

    /// Lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Family::Orderly => "orderly",
            Family::Random => "random",
            Family::Isolated => "isolated",
            Family::Hierarchy => "hierarchy",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = SimError;
    /// The names `--family` takes (clap's `ValueEnum`), for tools that read one.
    fn from_str(s: &str) -> Result<Self> {
        <Self as clap::ValueEnum>::from_str(s, false).map_err(|_| {
            SimError::Config(format!(
                "unknown family \"{s}\"; expected orderly, random, isolated or hierarchy"
            ))
        })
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

/// Generates a scene of `family` from `seed` in the standard cell
/// ([`Workcell::STANDARD`]); see [`generate_in`].
pub fn generate(
    family: Family,
    seed: u64,
    catalogue: &[ObjectFamily],
    counts: (usize, usize),
) -> Result<Scene> {
    generate_in(&Workcell::STANDARD, family, seed, catalogue, counts)
}

/// Generates a scene of `family` from `seed` in `cell`'s bin, with between
/// `counts.0` and `counts.1` objects drawn from `catalogue`. Deterministic
/// for a seed and a cell.
pub fn generate_in(
    cell: &Workcell,
    family: Family,
    seed: u64,
    catalogue: &[ObjectFamily],
    counts: (usize, usize),
) -> Result<Scene> {
    let bin = BinGeometry::of(&cell.bin);
    let (lo, hi) = counts;
    if lo == 0 || lo > hi || hi > duqim_shared::MAX_OBJECTS {
        return Err(SimError::ImpossibleScene(format!(
            "object counts {lo}..={hi} must satisfy 1 ≤ min ≤ max ≤ {}",
            duqim_shared::MAX_OBJECTS
        )));
    }
    let catalogue: Vec<ObjectFamily> = catalogue
        .iter()
        .filter(|f| f.drawn_in(family))
        .cloned()
        .collect();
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
    // Placement is by rejection sampling; retry with fresh draws. A scene
    // that places within fewer attempts is the same for any limit (the draws
    // come in the same order), so raising the limit only rescues seeds that
    // failed; long hierarchy supports need more tries in a full bin.
    for _ in 0..500 {
        let attempt = match family {
            Family::Orderly => orderly(&mut rng, &bin, n, &supports, &tops),
            Family::Random => random_pile(&mut rng, &bin, n, &supports, &tops),
            Family::Isolated => isolated(&mut rng, &bin, &catalogue),
            Family::Hierarchy => hierarchy(&mut rng, &bin, n, &supports, &tops),
        };
        if let Some(objects) = attempt {
            return Ok(Scene {
                family: family.name().into(),
                seed,
                objects,
                settle: family == Family::Random,
                cell: *cell,
            });
        }
    }
    Err(SimError::ImpossibleScene(format!(
        "{n} objects of this catalogue do not fit in the bin ({:.2} × {:.2} m); use fewer or smaller objects",
        2.0 * bin.half_inner[0],
        2.0 * bin.half_inner[1]
    )))
}

/// A stack being built: objects relative to the stack's centre and yaw.
struct Stack {
    /// Spec, offset in the stack frame, z of its centre, rotation in the
    /// stack frame (after the placement orientation).
    members: Vec<(ObjectSpec, Vec2, f32, Quat)>,
    radius: f32,
    /// Corners of the members' turned footprints, stack frame (for
    /// [`place_rectangles`]).
    corners: Vec<Vec2>,
    /// Height of the bin's inner floor, where the lowest members rest.
    floor: f32,
}

impl Stack {
    fn new(floor: f32) -> Self {
        Self {
            floor,
            members: Vec::new(),
            radius: 0.0,
            corners: Vec::new(),
        }
    }

    /// Puts `spec` on top of the member `on` (or on the floor), offset in the stack frame.
    fn put(&mut self, spec: ObjectSpec, on: Option<usize>, offset: Vec2) -> usize {
        let base = on.map_or(self.floor, |k| self.top_z(k));
        let z = base + vertical_half(&spec) + GAP;
        self.add(spec, offset, z)
    }

    /// As [`Stack::put`], turned by `yaw` about the vertical in the stack
    /// frame; the stack's radius counts the turned footprint's corners.
    fn put_turned(&mut self, spec: ObjectSpec, on: Option<usize>, offset: Vec2, yaw: f32) -> usize {
        let base = on.map_or(self.floor, |k| self.top_z(k));
        let z = base + vertical_half(&spec) + GAP;
        self.place(spec, offset, z, Quat::from_rotation_z(yaw))
    }

    /// Adds a member with its centre at height `z` and `rotation` in the
    /// stack frame; the radius counts its footprint's corners turned by the
    /// rotation's yaw (a tilt only shortens the footprint).
    fn place(&mut self, spec: ObjectSpec, offset: Vec2, z: f32, rotation: Quat) -> usize {
        let fp = footprint(&spec);
        let x = rotation * Vec3::X;
        let turn = Vec2::from_angle(x.y.atan2(x.x));
        for (u, v) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let corner = offset + turn.rotate(Vec2::new(u * fp.x, v * fp.y));
            self.radius = self.radius.max(corner.length());
            self.corners.push(corner);
        }
        self.members.push((spec, offset, z, rotation));
        self.members.len() - 1
    }

    /// Height of member `k`'s top (m); members rest flat.
    fn top_z(&self, k: usize) -> f32 {
        let (s, _, z, _) = &self.members[k];
        z + vertical_half(s)
    }

    /// Adds a member flat at `z` in its placement orientation, counting
    /// its footprint's bounding circle in the radius (orderly stacks).
    fn add(&mut self, spec: ObjectSpec, offset: Vec2, z: f32) -> usize {
        let fp = footprint(&spec);
        self.radius = self.radius.max(offset.length() + fp.length());
        self.members.push((spec, offset, z, Quat::IDENTITY));
        self.members.len() - 1
    }
}

fn orderly(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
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
        let mut s = Stack::new(bin.centre.z);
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
    let mut objects = place_stacks(rng, bin, &stacks, 0.1)?;
    objects.truncate(n);
    Some(objects)
}

/// Margin between a top's edge and the end of what it rests on (m).
const END_MARGIN: f32 = 0.004;
/// Length a loaded support keeps free for the hand (m): the housing's
/// 50 mm width, 5 mm each side, and a pad's half width (set on seeds 900–999).
const FREE_LENGTH: f32 = 0.07;
/// How far each end of a bridging strip reaches onto its support (m).
const BRIDGE_OVERLAP: f32 = 0.02;
/// Steepest lean of a board on a package (sine of the angle).
const MAX_LEAN: f32 = 0.45;

/// Half extent along its own long axis, half width across it, half height,
/// of a strip lying down (plates and tubes).
fn strip_extents(spec: &ObjectSpec) -> (f32, f32, f32) {
    let h = spec.half_extents;
    match spec.shape {
        ShapeKind::Tube => (h.z, h.x, h.x),
        _ => (h.x, h.y, h.z),
    }
}

fn hierarchy(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
    n: usize,
    supports: &[&ObjectFamily],
    tops: &[&ObjectFamily],
) -> Option<Vec<PlacedObject>> {
    let strips = with_shapes(tops, &[ShapeKind::Plate, ShapeKind::Tube]);
    let upright = with_shapes(tops, &[ShapeKind::Box, ShapeKind::Cylinder]);
    let packages = with_shapes(supports, &[ShapeKind::Box]);
    let mut leaners = with_shapes(supports, &[ShapeKind::Plate]);
    leaners.extend(with_shapes(tops, &[ShapeKind::Plate]));
    let small = if upright.is_empty() {
        tops
    } else {
        &upright[..]
    };
    let mut stacks = Vec::new();
    let mut left = n;
    while left > 0 {
        let mut s = Stack::new(bin.centre.z);
        // Three-object templates first while they fit: fewer, fuller stacks
        // fit the bin more often.
        let template = match left {
            1 => 0,
            2 => [1, 3][rng.random_range(0..2)],
            _ => [1, 2, 2, 3][rng.random_range(0..4)],
        };
        match template {
            0 => {
                s.put(draw(rng, tops)?, None, Vec2::ZERO);
            }
            // A top at one end of a longer support; the other end is free.
            1 => {
                let support = draw(rng, supports)?;
                let top = draw(rng, small)?;
                let (fs, ft) = (footprint(&support), footprint(&top));
                if 2.0 * (fs.x - ft.x) - END_MARGIN < FREE_LENGTH {
                    return None;
                }
                let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let base = s.put_turned(support, None, Vec2::ZERO, 0.0);
                let at = Vec2::new(
                    side * (fs.x - ft.x - END_MARGIN),
                    rng.random_range(-0.004..=0.004),
                );
                let boxed = top.shape == ShapeKind::Box;
                let mid = s.put_turned(top, Some(base), at, 0.0);
                // Sometimes a second top on a box there (a tube on a box on a board).
                if boxed && left >= 3 && rng.random_bool(0.4) {
                    let upper = draw(rng, tops)?;
                    let yaw = if upper.shape == ShapeKind::Tube {
                        core::f32::consts::FRAC_PI_2
                    } else {
                        0.0
                    };
                    s.put_turned(upper, Some(mid), at + jitter(rng, 0.003), yaw);
                }
            }
            // A strip (spatula, tube) across the ends of two equal supports
            // side by side; their other ends are free.
            2 => {
                let family = pick(rng, supports)?;
                let a = sample(rng, family);
                let mut b = a.clone();
                b.colour = sample(rng, family).colour;
                let strip = draw(rng, if strips.is_empty() { tops } else { &strips[..] })?;
                let (long, wide, _) = strip_extents(&strip);
                let fs = footprint(&a);
                let gap = rng.random_range(0.01..=0.03);
                if long < 0.5 * gap + BRIDGE_OVERLAP
                    || 2.0 * (fs.x - wide) - END_MARGIN < FREE_LENGTH
                {
                    return None;
                }
                let d = fs.y + 0.5 * gap;
                let ia = s.put_turned(a, None, Vec2::new(0.0, -d), 0.0);
                s.put_turned(b, None, Vec2::new(0.0, d), 0.0);
                let z = s.top_z(ia) + vertical_half(&strip) + GAP;
                let x = fs.x - wide - END_MARGIN;
                s.place(
                    strip,
                    Vec2::new(x, 0.0),
                    z,
                    Quat::from_rotation_z(core::f32::consts::FRAC_PI_2),
                );
            }
            // A board leaning on a package turned across it: its lower end
            // on the floor, its upper end on the package's top; the
            // package's ends stick out on both sides.
            _ => {
                let package = draw(
                    rng,
                    if packages.is_empty() {
                        supports
                    } else {
                        &packages[..]
                    },
                )?;
                let board = draw(
                    rng,
                    if leaners.is_empty() {
                        supports
                    } else {
                        &leaners[..]
                    },
                )?;
                let (l, _, t) = strip_extents(&board);
                let (ph, pw) = (package.half_extents.z, package.half_extents.y);
                let onto = 1.2 * pw;
                let sin = (2.0 * ph - GAP) / (2.0 * l - onto);
                if !(0.0..=MAX_LEAN).contains(&sin) {
                    return None;
                }
                let cos = (1.0 - sin * sin).sqrt();
                let zc = bin.centre.z + l * sin + t * cos + GAP;
                let edge = (l - onto) * cos + t * sin;
                let px = edge + pw;
                let (lo, hi) = (-l * cos - t * sin, px + pw);
                let c = 0.5 * (lo + hi);
                let tilt = Quat::from_rotation_y(-sin.asin());
                s.place(board, Vec2::new(-c, 0.0), zc, tilt);
                s.place(
                    package.clone(),
                    Vec2::new(px - c, 0.0),
                    bin.centre.z + ph + GAP,
                    Quat::from_rotation_z(core::f32::consts::FRAC_PI_2),
                );
                // The package goes first: lower objects spawn first.
                s.members.reverse();
            }
        }
        left = left.saturating_sub(s.members.len());
        stacks.push(s);
    }
    let mut objects = place_rectangles(rng, bin, &stacks)?;
    objects.truncate(n);
    Some(objects)
}

/// Gap kept between stacks' footprints (m).
const STACK_GAP: f32 = 0.01;

/// Places stacks by their footprints' bounding rectangles (long stacks fit
/// where their bounding circles would not): each at a random spot and yaw
/// inside the bin, [`STACK_GAP`] clear of the others and of the walls.
fn place_rectangles(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
    stacks: &[Stack],
) -> Option<Vec<PlacedObject>> {
    /// A rectangle: centre, unit axes, half sizes.
    type Rect = (Vec2, [Vec2; 2], Vec2);
    let overlap = |a: &Rect, b: &Rect| {
        // Separating axes of two rectangles: their four edge normals.
        a.1.iter().chain(b.1.iter()).all(|&axis| {
            let reach = |r: &Rect| r.2.x * r.1[0].dot(axis).abs() + r.2.y * r.1[1].dot(axis).abs();
            (a.0 - b.0).dot(axis).abs() < reach(a) + reach(b)
        })
    };
    let mut placed: Vec<Rect> = Vec::new();
    let mut out = Vec::new();
    let (bx, by) = (bin.half_inner[0], bin.half_inner[1]);
    for s in stacks {
        let lo = s.corners.iter().copied().reduce(Vec2::min)?;
        let hi = s.corners.iter().copied().reduce(Vec2::max)?;
        let (mid, half) = (
            0.5 * (lo + hi),
            0.5 * (hi - lo) + Vec2::splat(0.5 * STACK_GAP),
        );
        let (centre, yaw) = (0..300).find_map(|_| {
            let yaw = rng.random_range(-core::f32::consts::PI..core::f32::consts::PI);
            let turn = Vec2::from_angle(yaw);
            let extent = Vec2::new(
                half.x * turn.x.abs() + half.y * turn.y.abs(),
                half.x * turn.y.abs() + half.y * turn.x.abs(),
            );
            let (hx, hy) = (
                bx - extent.x - 0.5 * STACK_GAP,
                by - extent.y - 0.5 * STACK_GAP,
            );
            if hx <= 0.0 || hy <= 0.0 {
                return None;
            }
            let c = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy));
            let rect = (c, [turn, turn.perp()], half);
            placed.iter().all(|o| !overlap(o, &rect)).then(|| {
                placed.push(rect);
                (c - turn.rotate(mid), yaw)
            })
        })?;
        let turn = Quat::from_rotation_z(yaw);
        for (spec, offset, z, local) in &s.members {
            let xy = centre + Vec2::from_angle(yaw).rotate(*offset);
            out.push(PlacedObject {
                rotation: turn * *local * rest_rotation(spec),
                position: Vec3::new(bin.centre.x + xy.x, bin.centre.y + xy.y, *z),
                spec: spec.clone(),
            });
        }
    }
    Some(out)
}

/// The families of `from` whose shape is one of `shapes`.
fn with_shapes<'a>(from: &[&'a ObjectFamily], shapes: &[ShapeKind]) -> Vec<&'a ObjectFamily> {
    from.iter()
        .copied()
        .filter(|f| shapes.contains(&f.shape))
        .collect()
}

fn jitter(rng: &mut ChaCha8Rng, r: f32) -> Vec2 {
    Vec2::new(rng.random_range(-r..=r), rng.random_range(-r..=r))
}

/// Places stacks at non-overlapping spots in the bin, each with its own yaw;
/// every member turns by up to `wobble` (rad) on its own.
fn place_stacks(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
    stacks: &[Stack],
    wobble: f32,
) -> Option<Vec<PlacedObject>> {
    let mut centres: Vec<(Vec2, f32)> = Vec::new();
    let mut out = Vec::new();
    for s in stacks {
        let (hx, hy) = (bin.half_inner[0] - s.radius, bin.half_inner[1] - s.radius);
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
        for (spec, offset, z, local) in &s.members {
            let xy = centre + Vec2::from_angle(yaw).rotate(*offset);
            let small_yaw = Quat::from_rotation_z(rng.random_range(-wobble..=wobble));
            out.push(PlacedObject {
                rotation: turn * small_yaw * *local * rest_rotation(spec),
                position: Vec3::new(bin.centre.x + xy.x, bin.centre.y + xy.y, *z),
                spec: spec.clone(),
            });
        }
    }
    Some(out)
}

/// One object of any family at rest in its placement orientation, with a
/// random yaw, anywhere its footprint fits inside the bin.
fn isolated(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
    catalogue: &[ObjectFamily],
) -> Option<Vec<PlacedObject>> {
    let all: Vec<&ObjectFamily> = catalogue.iter().collect();
    let spec = draw(rng, &all)?;
    let r = footprint(&spec).length();
    let (hx, hy) = (bin.half_inner[0] - r - 0.005, bin.half_inner[1] - r - 0.005);
    if hx <= 0.0 || hy <= 0.0 {
        return None;
    }
    let xy = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy));
    let yaw =
        Quat::from_rotation_z(rng.random_range(-core::f32::consts::PI..core::f32::consts::PI));
    Some(vec![PlacedObject {
        rotation: yaw * rest_rotation(&spec),
        position: Vec3::new(
            bin.centre.x + xy.x,
            bin.centre.y + xy.y,
            bin.centre.z + vertical_half(&spec) + GAP,
        ),
        spec,
    }])
}

fn random_pile(
    rng: &mut ChaCha8Rng,
    bin: &BinGeometry,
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
        let r = footprint(&spec).length().min(bin.half_inner[0] - 0.01);
        let (hx, hy) = (bin.half_inner[0] - r, bin.half_inner[1] - r);
        let xy = Vec2::new(rng.random_range(-hx..=hx), rng.random_range(-hy..=hy)) * 0.8;
        let yaw =
            Quat::from_rotation_z(rng.random_range(-core::f32::consts::PI..core::f32::consts::PI));
        let tilt = Quat::from_rotation_x(rng.random_range(-0.3..=0.3))
            * Quat::from_rotation_y(rng.random_range(-0.3..=0.3));
        out.push(PlacedObject {
            rotation: yaw * tilt * rest_rotation(&spec),
            // The world drops each object from above the pile; z is a floor.
            position: Vec3::new(
                bin.centre.x + xy.x,
                bin.centre.y + xy.y,
                bin.centre.z + 0.05,
            ),
            spec,
        });
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{BIN, default_catalogue};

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
    fn hierarchy_scenes_fit_and_load_their_supports() {
        // Seeds 900–999 set this family's parameters; these seeds check it.
        let cat = default_catalogue();
        let (mut objects, mut supports) = (0, 0);
        for seed in 0..60 {
            let s = generate(
                Family::Hierarchy,
                seed,
                &cat,
                Family::Hierarchy.default_counts(),
            )
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            assert_eq!(s, generate(Family::Hierarchy, seed, &cat, (4, 6)).unwrap());
            assert!((4..=6).contains(&s.objects.len()), "seed {seed}");
            let floor = BIN.centre.z;
            for o in &s.objects {
                assert!(
                    BIN.contains_xy(o.position, 0.0),
                    "seed {seed}: {:?}",
                    o.position
                );
            }
            objects += s.objects.len();
            // An object resting on another starts above the floor.
            supports += s
                .objects
                .iter()
                .filter(|o| o.position.z - vertical_half(&o.spec) > floor + 0.005)
                .count();
        }
        assert!(
            4 * supports >= objects,
            "{supports} of {objects} objects rest on another"
        );
    }

    #[test]
    fn hierarchy_objects_stay_out_of_the_other_families() {
        let cat = default_catalogue();
        for family in [Family::Orderly, Family::Random, Family::Isolated] {
            for seed in 0..20 {
                let s = generate(family, seed, &cat, family.default_counts()).unwrap();
                for o in &s.objects {
                    assert!(
                        !["book", "case", "spatula", "cup"].contains(&o.spec.family.as_str()),
                        "{family:?} {seed}: {}",
                        o.spec.family
                    );
                }
            }
        }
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
