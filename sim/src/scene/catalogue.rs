//! Object families: the kinds of objects scenes are drawn from.

use duqim_shared::msg::ShapeKind;
use serde::Deserialize;

/// A surface pattern, rendered procedurally by the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Texture {
    /// One colour.
    Plain,
    /// Parallel stripes (labels, corrugated board).
    Stripes,
    /// A checkerboard (printed packaging).
    Checker,
    /// Value noise (wood, cardboard).
    Noise,
}

/// What a family is for when stacks are built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Large and flat: goes under other objects.
    Support,
    /// Small: goes on top, or in the middle of a stack if it is a box.
    Top,
}

/// One family of objects and the ranges its instances are drawn from.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectFamily {
    /// Name, e.g. `"board"`.
    pub name: String,
    /// Primitive shape: `box`, `cylinder`, `plate` or `tube`.
    #[serde(deserialize_with = "de_shape")]
    pub shape: ShapeKind,
    /// Smallest half extents (m); for cylinders and tubes `[r, r, half length]`.
    pub half_min: [f32; 3],
    /// Largest half extents (m).
    pub half_max: [f32; 3],
    /// Density (kg/m³); mass follows from the volume.
    pub density: f32,
    /// Coulomb friction.
    pub friction: f32,
    /// Colours to choose from, sRGB 0–255.
    pub colours: Vec<[u8; 3]>,
    /// Textures to choose from.
    pub textures: Vec<Texture>,
    /// Whether instances break or spill on hard impacts.
    #[serde(default)]
    pub fragile: bool,
    /// Impact speed a fragile instance survives (m/s).
    #[serde(default = "default_impact")]
    pub max_impact_speed: f32,
    /// Stacking role.
    pub role: Role,
    /// Relative frequency in random piles.
    #[serde(default = "default_weight")]
    pub weight: f32,
    /// The generated families that draw this one (absent: every family).
    /// Lets a family add objects of its own without changing the scenes
    /// of the others for the same seed.
    #[serde(default)]
    pub families: Option<Vec<super::generate::Family>>,
}

impl ObjectFamily {
    /// Whether scenes of `family` draw from this one.
    pub fn drawn_in(&self, family: super::generate::Family) -> bool {
        self.families.as_ref().is_none_or(|f| f.contains(&family))
    }
}

fn default_impact() -> f32 {
    1.0
}

fn default_weight() -> f32 {
    1.0
}

/// Serde reader for [`ShapeKind`] (a shared wire enum without serde).
pub(crate) fn de_shape<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ShapeKind, D::Error> {
    let s = String::deserialize(d)?;
    parse_shape(&s).map_err(serde::de::Error::custom)
}

/// Parses a shape's name (`box`, `cylinder`, `plate` or `tube`, [`ShapeKind::name`]).
pub(crate) fn parse_shape(s: &str) -> Result<ShapeKind, String> {
    ShapeKind::ALL
        .into_iter()
        .find(|k| k.name() == s)
        .ok_or_else(|| {
            let names: Vec<_> = ShapeKind::ALL.iter().map(|k| k.name()).collect();
            format!(
                "unknown shape \"{s}\"; expected one of {}",
                names.join(", ")
            )
        })
}

/// The default catalogue: every object fits the Franka Hand's 80 mm stroke
/// across its narrowest horizontal side; supports are large and flat, so a
/// grasp-quality-only policy is drawn to them (what the paper's experiment tests).
pub fn default_catalogue() -> Vec<ObjectFamily> {
    use Texture::*;
    let fam = |name: &str,
               shape,
               half_min,
               half_max,
               density,
               colours: &[[u8; 3]],
               textures: &[Texture],
               fragile,
               role| ObjectFamily {
        name: name.into(),
        shape,
        half_min,
        half_max,
        density,
        friction: 0.8,
        colours: colours.to_vec(),
        textures: textures.to_vec(),
        fragile,
        max_impact_speed: if fragile { 0.6 } else { 3.0 },
        role,
        weight: 1.0,
        families: None,
    };
    // Objects of the hierarchy family only (office supplies, kitchen tools,
    // liquids, as in the paper's orderly scenes).
    let only_hierarchy = |f: ObjectFamily| ObjectFamily {
        families: Some(vec![super::generate::Family::Hierarchy]),
        ..f
    };
    vec![
        fam(
            "board",
            ShapeKind::Plate,
            [0.08, 0.028, 0.006],
            [0.11, 0.034, 0.010],
            650.0,
            &[[170, 120, 70], [200, 200, 190], [60, 90, 160]],
            &[Noise, Plain],
            false,
            Role::Support,
        ),
        fam(
            "package",
            ShapeKind::Box,
            [0.05, 0.028, 0.02],
            [0.08, 0.034, 0.035],
            250.0,
            &[[190, 150, 100], [230, 230, 225], [200, 60, 50]],
            &[Stripes, Checker, Noise],
            false,
            Role::Support,
        ),
        fam(
            "box",
            ShapeKind::Box,
            [0.018, 0.018, 0.015],
            [0.032, 0.032, 0.028],
            400.0,
            &[
                [40, 150, 70],
                [230, 190, 40],
                [120, 60, 160],
                [30, 140, 200],
            ],
            &[Plain, Checker, Stripes],
            false,
            Role::Top,
        ),
        fam(
            "can",
            ShapeKind::Cylinder,
            [0.022, 0.022, 0.03],
            [0.03, 0.03, 0.045],
            500.0,
            &[[200, 30, 40], [180, 180, 190], [30, 80, 170]],
            &[Stripes, Plain],
            false,
            Role::Top,
        ),
        // Glass: survives a fall of about 11 cm onto a hard floor or another
        // object (1.5 m/s) and breaks from the carry height, 15 cm over the
        // rim (21 cm above the drop-off floor, 2.0 m/s); set down from 1.2 cm
        // (0.5 m/s) it is safe.
        ObjectFamily {
            max_impact_speed: 1.5,
            ..fam(
                "bottle",
                ShapeKind::Cylinder,
                [0.02, 0.02, 0.05],
                [0.026, 0.026, 0.07],
                700.0,
                &[[40, 170, 90], [220, 220, 240], [150, 90, 40]],
                &[Plain, Stripes],
                true,
                Role::Top,
            )
        },
        // A paste tube (plastic or aluminium): it dents, it does not break.
        fam(
            "tube",
            ShapeKind::Tube,
            [0.012, 0.012, 0.05],
            [0.017, 0.017, 0.07],
            900.0,
            &[[240, 240, 240], [230, 80, 60], [60, 120, 220]],
            &[Stripes, Plain],
            false,
            Role::Top,
        ),
        // A closed book or binder: long and flat, something goes on its end.
        only_hierarchy(fam(
            "book",
            ShapeKind::Plate,
            [0.10, 0.030, 0.010],
            [0.12, 0.036, 0.016],
            700.0,
            &[[150, 40, 40], [40, 60, 120], [230, 220, 200]],
            &[Plain, Stripes],
            false,
            Role::Support,
        )),
        // A pencil case, remote or glasses case: long and narrow enough that
        // a hand closes across it easily, so a grasp-quality-only policy
        // finds it as attractive as what rests on its end. Chosen on seeds
        // 900–929 (oracle, GR-ConvNet-faithful baseline): its order error
        // went from 16.0 % to 21.4 % of actions with the case in the family.
        // Drawn three times as often as each other support: on seeds 900–949
        // the same baseline's order error went from 18.5 % to 24.2 % (mean
        // over episodes; results/hierarchy_params/README.md).
        ObjectFamily {
            weight: 3.0,
            ..only_hierarchy(fam(
                "case",
                ShapeKind::Box,
                [0.09, 0.020, 0.014],
                [0.12, 0.026, 0.024],
                450.0,
                &[[30, 30, 35], [90, 140, 60], [170, 60, 120]],
                &[Plain, Noise, Stripes],
                false,
                Role::Support,
            ))
        },
        // A spatula or ruler: a thin strip that bridges or leans.
        only_hierarchy(fam(
            "spatula",
            ShapeKind::Plate,
            [0.085, 0.014, 0.005],
            [0.105, 0.019, 0.007],
            900.0,
            &[[30, 30, 30], [210, 80, 40], [200, 200, 205]],
            &[Plain],
            false,
            Role::Top,
        )),
        // A filled cup: it spills when it lands hard.
        ObjectFamily {
            max_impact_speed: 0.5,
            ..only_hierarchy(fam(
                "cup",
                ShapeKind::Cylinder,
                [0.026, 0.026, 0.032],
                [0.033, 0.033, 0.042],
                850.0,
                &[[240, 240, 235], [200, 60, 60], [60, 140, 200]],
                &[Plain, Stripes],
                true,
                Role::Top,
            ))
        },
    ]
}

/// Checks a family's numbers; names the family and field on error.
pub(crate) fn validate_family(f: &ObjectFamily) -> Result<(), String> {
    let name = &f.name;
    for k in 0..3 {
        let (lo, hi) = (f.half_min[k], f.half_max[k]);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(format!(
                "family \"{name}\": half_min[{k}] = {lo} and half_max[{k}] = {hi} must be positive, finite, min ≤ max"
            ));
        }
        if hi > 0.25 {
            return Err(format!(
                "family \"{name}\": half_max[{k}] = {hi} m does not fit the bin (at most 0.25)"
            ));
        }
    }
    let checks = [
        ("density", f.density, 1.0, 20_000.0),
        ("friction", f.friction, 0.0, 2.0),
        ("max_impact_speed", f.max_impact_speed, 0.0, 100.0),
        ("weight", f.weight, 0.0, 1e6),
    ];
    for (field, v, lo, hi) in checks {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return Err(format!(
                "family \"{name}\": {field} = {v} is outside [{lo}, {hi}]"
            ));
        }
    }
    if f.colours.is_empty() || f.textures.is_empty() {
        return Err(format!(
            "family \"{name}\": colours and textures need at least one entry"
        ));
    }
    Ok(())
}
