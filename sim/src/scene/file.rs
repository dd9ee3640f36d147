//! The TOML scene format.
//!
//! A generated scene:
//! ```toml
//! family = "orderly"          # or "random"
//! seed = 7
//! min_objects = 3             # optional: the family's count range
//! max_objects = 6
//! [[catalogue]]               # optional: replaces the default object families
//! name = "board"
//! shape = "plate"
//! half_min = [0.08, 0.028, 0.006]
//! half_max = [0.11, 0.034, 0.010]
//! density = 650.0
//! friction = 0.8
//! colours = [[170, 120, 70]]
//! textures = ["noise"]
//! role = "support"
//! ```
//! A hand-built scene lists its objects instead (positions in the base frame,
//! roll-pitch-yaw in radians):
//! ```toml
//! [[objects]]
//! shape = "box"
//! half_extents = [0.05, 0.03, 0.02]
//! position = [0.5, 0.0, 0.03]
//! ```

use std::path::Path;

use duqim_shared::msg::ShapeKind;
use duqim_shared::workcell::Workcell;
use glam::{EulerRot, Quat, Vec3};
use serde::Deserialize;

use super::catalogue::{ObjectFamily, Texture, de_shape, validate_family};
use super::generate::{Family, generate_in};
use super::{BinGeometry, ObjectSpec, PlacedObject, Scene, srgb_to_linear, volume};
use crate::error::{Result, SimError};

/// A scene file as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// `orderly` or `random` for generated scenes; absent for listed objects.
    pub family: Option<Family>,
    /// Generator seed.
    #[serde(default)]
    pub seed: u64,
    /// Fewest objects the generator places.
    pub min_objects: Option<usize>,
    /// Most objects the generator places.
    pub max_objects: Option<usize>,
    /// Object families replacing the default catalogue.
    pub catalogue: Option<Vec<ObjectFamily>>,
    /// Hand-placed objects (then `family` must be absent).
    #[serde(default)]
    pub objects: Vec<ExplicitObject>,
}

/// A generated scene file's request to the generator.
#[derive(Debug, Clone, PartialEq)]
pub struct Generator {
    /// The family's templates.
    pub family: Family,
    /// Object families to draw from (validated).
    pub catalogue: Vec<ObjectFamily>,
    /// Fewest and most objects.
    pub counts: (usize, usize),
}

/// One hand-placed object.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitObject {
    /// A label (default: the shape's name).
    pub name: Option<String>,
    /// `box`, `cylinder`, `plate` or `tube`.
    #[serde(deserialize_with = "de_shape")]
    pub shape: ShapeKind,
    /// Half extents (m).
    pub half_extents: [f32; 3],
    /// Centre in the base frame (m).
    pub position: [f32; 3],
    /// Roll, pitch, yaw (rad), applied as extrinsic x, y, z.
    #[serde(default)]
    pub rpy: [f32; 3],
    /// Mass (kg); default from a density of 500 kg/m³.
    pub mass: Option<f32>,
    /// Friction; default 0.8.
    pub friction: Option<f32>,
    /// sRGB colour; default mid grey.
    pub colour: Option<[u8; 3]>,
    /// Texture; default plain.
    pub texture: Option<Texture>,
    /// Breaks on hard impacts.
    #[serde(default)]
    pub fragile: bool,
}

impl SceneFile {
    /// Parses TOML text; `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| SimError::SceneFormat {
            path: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::SceneIo {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Builds the scene in the standard cell ([`Workcell::STANDARD`]),
    /// validating everything.
    pub fn build(&self) -> Result<Scene> {
        self.build_in(&Workcell::STANDARD)
    }

    /// Builds the scene in `cell`, validating everything (a hand-built
    /// object must lie inside `cell`'s bin).
    pub fn build_in(&self, cell: &Workcell) -> Result<Scene> {
        match (self.family, self.objects.is_empty()) {
            (Some(_), false) => Err(SimError::ImpossibleScene(
                "a scene file gives either `family` (generated) or `[[objects]]` (hand-built), not both".into(),
            )),
            (None, true) => Err(SimError::ImpossibleScene(
                "the scene file has neither `family` nor any `[[objects]]`".into(),
            )),
            (Some(_), true) => {
                let g = self.generator()?;
                generate_in(cell, g.family, self.seed, &g.catalogue, g.counts)
            }
            (None, false) => self.build_explicit(cell),
        }
    }

    /// What a generated scene file asks the generator for (family, checked
    /// catalogue, object counts), so a data set can draw many scenes of it.
    pub fn generator(&self) -> Result<Generator> {
        let Some(family) = self.family else {
            return Err(SimError::ImpossibleScene(
                "the scene file lists `[[objects]]` (one hand-built layout); give `family = \"...\"` \
                 and a `[[catalogue]]` for scenes drawn from it"
                    .into(),
            ));
        };
        if !self.objects.is_empty() {
            return Err(SimError::ImpossibleScene(
                "a scene file gives either `family` (generated) or `[[objects]]` (hand-built), not both".into(),
            ));
        }
        let catalogue = match &self.catalogue {
            Some(c) => c.clone(),
            None => super::default_catalogue(),
        };
        for f in &catalogue {
            validate_family(f).map_err(SimError::ImpossibleScene)?;
        }
        let (lo, hi) = family.default_counts();
        // `generate` checks the counts (and names the limits) when it runs.
        let counts = (
            self.min_objects.unwrap_or(lo),
            self.max_objects.unwrap_or(hi),
        );
        Ok(Generator {
            family,
            catalogue,
            counts,
        })
    }

    fn build_explicit(&self, cell: &Workcell) -> Result<Scene> {
        let bin = BinGeometry::of(&cell.bin);
        let n = self.objects.len();
        if n > duqim_shared::MAX_OBJECTS {
            return Err(SimError::ImpossibleScene(format!(
                "{n} objects exceed the {} a scene can hold",
                duqim_shared::MAX_OBJECTS
            )));
        }
        let mut placed = Vec::with_capacity(n);
        for (i, o) in self.objects.iter().enumerate() {
            let bad = |what: String| SimError::ImpossibleScene(format!("object {i}: {what}"));
            let h = Vec3::from_array(o.half_extents);
            if !h.is_finite() || h.min_element() <= 0.0 || h.max_element() > 0.25 {
                return Err(bad(format!(
                    "half_extents {:?} must be in (0, 0.25] m",
                    o.half_extents
                )));
            }
            let p = Vec3::from_array(o.position);
            if !p.is_finite() || !Vec3::from_array(o.rpy).is_finite() {
                return Err(bad("position and rpy must be finite".into()));
            }
            if !bin.contains_xy(p, 0.0) || p.z < bin.centre.z {
                return Err(bad(format!(
                    "position {:?} is not inside the bin (centre {:?}, inner half sizes {:?})",
                    o.position, bin.centre, bin.half_inner
                )));
            }
            let volume = volume(o.shape, h);
            let mass = o.mass.unwrap_or(500.0 * volume);
            let friction = o.friction.unwrap_or(0.8);
            if !(mass.is_finite() && mass > 0.0 && mass < 20.0) {
                return Err(bad(format!("mass {mass} kg must be in (0, 20)")));
            }
            if !(friction.is_finite() && (0.0..=2.0).contains(&friction)) {
                return Err(bad(format!("friction {friction} must be in [0, 2]")));
            }
            let c = o.colour.unwrap_or([128, 128, 128]);
            placed.push(PlacedObject {
                spec: ObjectSpec {
                    family: o.name.clone().unwrap_or_else(|| shape_name(o.shape).into()),
                    shape: o.shape,
                    half_extents: h,
                    mass,
                    friction,
                    colour: c.map(srgb_to_linear),
                    texture: o.texture.unwrap_or(Texture::Plain),
                    fragile: o.fragile,
                    max_impact_speed: if o.fragile { 0.6 } else { 3.0 },
                },
                position: p,
                rotation: Quat::from_euler(EulerRot::ZYX, o.rpy[2], o.rpy[1], o.rpy[0]),
            });
        }
        Ok(Scene {
            family: "explicit".into(),
            seed: 0,
            objects: placed,
            settle: false,
            cell: *cell,
        })
    }
}

/// The lowercase name of a shape.
pub(crate) fn shape_name(shape: ShapeKind) -> &'static str {
    match shape {
        ShapeKind::Box => "box",
        ShapeKind::Cylinder => "cylinder",
        ShapeKind::Plate => "plate",
        ShapeKind::Tube => "tube",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scene files under `dir`, recursively.
    fn scene_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                scene_files(&path, out);
            } else if path.extension().is_some_and(|e| e == "toml") {
                out.push(path);
            }
        }
    }

    #[test]
    fn every_committed_scene_file_loads_and_builds_inside_the_bin() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
        let mut files = Vec::new();
        scene_files(&root, &mut files);
        assert!(files.len() >= 5, "{files:?}");
        for f in &files {
            let scene = SceneFile::load(f)
                .and_then(|s| s.build())
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            assert!(!scene.objects.is_empty(), "{}", f.display());
            let bin = scene.cell.bin;
            for o in &scene.objects {
                let p = o.position.as_dvec3();
                assert!(
                    bin.contains_xy(p, 0.0),
                    "{}: an object at {p} outside the bin",
                    f.display()
                );
            }
        }
    }

    #[test]
    fn malformed_files_give_clear_errors() {
        let e = SceneFile::parse("family = \"orderly\"\nsed = 3\n", "x.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("x.toml") && msg.contains("sed"), "{msg}");
        let e = SceneFile::parse("family = \"spiral\"", "y.toml").unwrap_err();
        assert!(e.to_string().contains("spiral"), "{e}");
        let e = SceneFile::parse(
            "[[objects]]\nshape = \"cone\"\nhalf_extents=[0.1,0.1,0.1]\nposition=[0.5,0,0.1]",
            "z",
        )
        .unwrap_err();
        assert!(e.to_string().contains("unknown shape"), "{e}");
    }

    #[test]
    fn impossible_scenes_are_refused() {
        let outside = "[[objects]]\nshape = \"box\"\nhalf_extents = [0.02, 0.02, 0.02]\nposition = [1.5, 0.0, 0.05]\n";
        let e = SceneFile::parse(outside, "t").unwrap().build().unwrap_err();
        assert!(e.to_string().contains("not inside the bin"), "{e}");
        let negative = "[[objects]]\nshape = \"box\"\nhalf_extents = [-0.02, 0.02, 0.02]\nposition = [0.5, 0.0, 0.05]\n";
        assert!(SceneFile::parse(negative, "t").unwrap().build().is_err());
        let both = "family = \"random\"\n[[objects]]\nshape = \"box\"\nhalf_extents = [0.02, 0.02, 0.02]\nposition = [0.5, 0.0, 0.05]\n";
        assert!(SceneFile::parse(both, "t").unwrap().build().is_err());
        assert!(SceneFile::parse("", "t").unwrap().build().is_err());
        let too_many = "family = \"random\"\nmin_objects = 40\nmax_objects = 40\n";
        let e = SceneFile::parse(too_many, "t")
            .unwrap()
            .build()
            .unwrap_err();
        assert!(e.to_string().contains("40"), "{e}");
    }

    #[test]
    fn catalogue_overrides_apply() {
        let text = r#"
family = "random"
seed = 1
min_objects = 4
max_objects = 4
[[catalogue]]
name = "cube"
shape = "box"
half_min = [0.02, 0.02, 0.02]
half_max = [0.02, 0.02, 0.02]
density = 500.0
friction = 0.9
colours = [[255, 0, 0]]
textures = ["checker"]
role = "top"
[[catalogue]]
name = "slab"
shape = "plate"
half_min = [0.09, 0.03, 0.008]
half_max = [0.09, 0.03, 0.008]
density = 500.0
friction = 0.9
colours = [[0, 0, 255]]
textures = ["plain"]
role = "support"
"#;
        let scene = SceneFile::parse(text, "t").unwrap().build().unwrap();
        assert_eq!(scene.objects.len(), 4);
        assert!(
            scene
                .objects
                .iter()
                .all(|o| o.spec.family == "cube" || o.spec.family == "slab")
        );
        let bad = text.replace(
            "density = 500.0\nfriction = 0.9\ncolours = [[255",
            "density = -1.0\nfriction = 0.9\ncolours = [[255",
        );
        let e = SceneFile::parse(&bad, "t").unwrap().build().unwrap_err();
        assert!(e.to_string().contains("density"), "{e}");
    }
}
