//! Scenes: what objects exist, how they look, and where they start.
//!
//! A scene is either generated from a family and a seed, with an optional
//! catalogue override, or listed object by object (hand-built scenes). Both
//! come from one TOML format, see [`SceneFile`].

mod catalogue;
mod file;
pub(crate) mod generate;

pub use catalogue::{ObjectFamily, Texture, default_catalogue};
pub use file::{ExplicitObject, Generator, SceneFile};
pub use generate::{Family, generate, generate_in};

use duqim_shared::msg::ShapeKind;
use duqim_shared::workcell::{self, Workcell};
use glam::{Quat, Vec3};

/// The bin: inner floor centre in the base frame, inner half sizes, wall height (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinGeometry {
    /// Centre of the inner floor (top face of the floor slab).
    pub centre: Vec3,
    /// Inner half sizes along x and y.
    pub half_inner: [f32; 2],
    /// Wall height above the floor.
    pub wall_height: f32,
    /// Wall and floor thickness.
    pub thickness: f32,
}

/// The bin the experiments clear: [`duqim_shared::workcell::BIN`].
pub const BIN: BinGeometry = BinGeometry::of(&workcell::BIN);

/// The drop-off box: [`duqim_shared::workcell::DROP_OFF`].
pub const DROP_OFF: BinGeometry = BinGeometry::of(&workcell::DROP_OFF);

impl BinGeometry {
    /// The simulator's (f32) copy of a shared container.
    pub const fn of(c: &workcell::Container) -> Self {
        Self {
            centre: Vec3::new(c.centre.x as f32, c.centre.y as f32, c.centre.z as f32),
            half_inner: [c.half_inner[0] as f32, c.half_inner[1] as f32],
            wall_height: c.wall_height as f32,
            thickness: c.thickness as f32,
        }
    }

    /// True if the point lies above the inner floor and inside the walls.
    pub fn contains_xy(&self, p: Vec3, margin: f32) -> bool {
        (p.x - self.centre.x).abs() <= self.half_inner[0] - margin
            && (p.y - self.centre.y).abs() <= self.half_inner[1] - margin
    }
}

/// One object of a scene, fully specified.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    /// Family name (e.g. `"box"`, `"plate"`).
    pub family: String,
    /// Primitive shape.
    pub shape: ShapeKind,
    /// Half extents (box/plate) or `[r, r, half height]` (cylinder/tube), m.
    pub half_extents: Vec3,
    /// Mass (kg).
    pub mass: f32,
    /// Coulomb friction coefficient.
    pub friction: f32,
    /// Base colour, linear RGB in [0, 1].
    pub colour: [f32; 3],
    /// Surface pattern.
    pub texture: Texture,
    /// Breaks or spills above `max_impact_speed`.
    pub fragile: bool,
    /// Largest impact speed it survives (m/s).
    pub max_impact_speed: f32,
}

impl ObjectSpec {
    /// Half height of the object when it stands in its placement orientation.
    pub fn half_height(&self) -> f32 {
        self.half_extents.z
    }

    /// Radius of a bounding circle of its footprint (m).
    pub fn footprint_radius(&self) -> f32 {
        match self.shape {
            ShapeKind::Box | ShapeKind::Plate => {
                (self.half_extents.x.powi(2) + self.half_extents.y.powi(2)).sqrt()
            }
            ShapeKind::Cylinder | ShapeKind::Tube => self.half_extents.x,
        }
    }
}

/// An object and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedObject {
    /// The object.
    pub spec: ObjectSpec,
    /// Start position of its centre, base frame.
    pub position: Vec3,
    /// Start orientation.
    pub rotation: Quat,
}

/// A whole scene ready to be built.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Where it came from (`"orderly"`, `"random"`, `"explicit"`).
    pub family: String,
    /// The seed it was generated from (0 for explicit scenes).
    pub seed: u64,
    /// Objects in spawn order (lower ones first).
    pub objects: Vec<PlacedObject>,
    /// Whether the objects must be dropped and settled before use (random piles).
    pub settle: bool,
    /// The cell it stands in; the world builds this cell's bin and drop-off box.
    pub cell: Workcell,
}

impl Scene {
    /// Set up again by hand for run `run` (0: exactly as generated): every
    /// object moves by up to 1.5 mm and turns by up to 1°, as when a person
    /// rebuilds the same scene for the next trial. Deterministic in `run`.
    pub fn rebuilt(mut self, run: u64) -> Self {
        use rand::{Rng, SeedableRng};
        if run == 0 {
            return self;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ run.rotate_left(32));
        for o in &mut self.objects {
            o.position.x += rng.random_range(-0.0015..=0.0015);
            o.position.y += rng.random_range(-0.0015..=0.0015);
            let yaw = rng.random_range(-1.0f32..=1.0).to_radians();
            o.rotation = Quat::from_rotation_z(yaw) * o.rotation;
        }
        self
    }
}

/// Volume of a shape with these half extents (m³).
pub(crate) fn volume(shape: ShapeKind, h: Vec3) -> f32 {
    match shape {
        ShapeKind::Box | ShapeKind::Plate => 8.0 * h.x * h.y * h.z,
        ShapeKind::Cylinder => std::f32::consts::PI * h.x * h.x * 2.0 * h.z,
        // A capsule: cylinder of length 2·(h − r) plus a sphere.
        ShapeKind::Tube => {
            let r = h.x;
            let half_len = (h.z - r).max(0.0);
            std::f32::consts::PI * r * r * 2.0 * half_len
                + 4.0 / 3.0 * std::f32::consts::PI * r.powi(3)
        }
    }
}

/// sRGB byte to linear intensity.
pub(crate) fn srgb_to_linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
