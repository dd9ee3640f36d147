//! The cell's fixed geometry: the bin the robot clears and the drop-off box.
//!
//! A real cell is measured once and described in one file
//! (`config/workcell.toml`, read by [`Workcell::load`]); the simulator builds
//! the cell it describes, perception keeps grasps inside its bin and the
//! planner plans in it. [`Workcell::STANDARD`] is the cell the experiments
//! use, and the committed file states exactly it (a test checks). The bin is
//! shallow (6 cm walls) on purpose: the Franka Hand's 20 cm housing sits 5 cm
//! above its fingertips, and deeper walls would leave objects near them out of
//! reach from above.

use std::path::Path;

use glam::{DVec2, DVec3};
use serde::Deserialize;

use crate::error::{Error, Result};

/// An open box on the table: inner floor centre, inner half sizes, walls (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Container {
    /// Centre of the inner floor (top face of the floor slab), base frame.
    pub centre: DVec3,
    /// Inner half sizes along x and y.
    pub half_inner: [f64; 2],
    /// Wall height above the inner floor.
    pub wall_height: f64,
    /// Wall and floor thickness.
    pub thickness: f64,
}

impl Container {
    /// True if (x, y) of `p` lies inside the walls less `margin`.
    pub fn contains_xy(&self, p: DVec3, margin: f64) -> bool {
        (p.x - self.centre.x).abs() <= self.half_inner[0] - margin
            && (p.y - self.centre.y).abs() <= self.half_inner[1] - margin
    }

    /// Height of the wall tops.
    pub fn rim_z(&self) -> f64 {
        self.centre.z + self.wall_height
    }

    /// Whether a top-down grasp centred at `centre` (base-frame xy), closing
    /// along the unit horizontal `closing` and opened `opening` (m), keeps both
    /// pads' outer corners [`PAD_WALL_CLEARANCE`] inside the walls. Perception
    /// proposes only such grasps and the planner checks again before it moves.
    /// The corners, not the middle of the outer face: closed at 45° beside a
    /// wall, a pad's corner reaches 8 mm further than its middle and lands on
    /// the rim.
    pub fn pads_inside(&self, centre: DVec2, closing: DVec2, opening: f64) -> bool {
        use crate::panda::limits::{FINGER_PAD_THICKNESS, FINGER_PAD_WIDTH};
        let span = 0.5 * opening + FINGER_PAD_THICKNESS;
        let across = closing.perp() * (0.5 * FINGER_PAD_WIDTH);
        [-1.0, 1.0].into_iter().all(|side| {
            let face = centre + closing * side * span;
            [face + across, face - across]
                .into_iter()
                .all(|corner| self.contains_xy(corner.extend(0.0), PAD_WALL_CLEARANCE))
        })
    }

    /// Whether the pads of that grasp clear the walls with the fingertips at
    /// `tip_z`: inside them ([`Self::pads_inside`]), or anywhere with the
    /// fingertips [`PAD_WALL_CLEARANCE`] above the rim, where the pads pass
    /// over a wall (the upper end of a bottle that fell against the bin's side
    /// and rests on its rim). Perception proposes only such grasps and the
    /// planner checks again before it moves.
    pub fn pads_clear(&self, centre: DVec2, closing: DVec2, opening: f64, tip_z: f64) -> bool {
        tip_z >= self.rim_z() + PAD_WALL_CLEARANCE || self.pads_inside(centre, closing, opening)
    }
}

/// Least gap (m) between a finger pad's outer face and a bin wall for a
/// grasp to be tried (perception proposes, the planner checks again).
pub const PAD_WALL_CLEARANCE: f64 = 0.003;

/// The bin the experiments clear, in front of the robot on the table (z = 0).
pub const BIN: Container = Container {
    centre: DVec3::new(0.5, 0.0, 0.01),
    half_inner: [0.17, 0.22],
    wall_height: 0.06,
    thickness: 0.01,
};

/// The drop-off box cleared objects go to, to the robot's left: a 38 × 34 cm
/// tote, large enough for a whole pile. Smaller ones filled above their
/// walls before a random pile was cleared, and objects let go on that heap
/// rolled out (a 24 × 20 cm box; then a 32 × 28 cm one, whose set-down spots
/// all lay within 6 × 16 cm of its centre). Its near wall stays 35 cm from
/// the robot's x axis, out of the observation camera's view.
pub const DROP_OFF: Container = Container {
    centre: DVec3::new(0.24, 0.53, 0.01),
    half_inner: [0.19, 0.17],
    wall_height: 0.08,
    thickness: 0.01,
};

/// Height (m) of the TCP over the drop-off box's walls at the drop pose, so
/// the whole carry passes this far over the rim. The planner solves its drop
/// pose there; the simulator's tests drop a glass bottle from it (it breaks,
/// which is why objects are set down, not let go, at the end of a carry).
pub const CARRY_ABOVE_WALLS: f64 = 0.15;

/// The whole cell: where the objects are and where grasped objects go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workcell {
    /// The bin the robot clears.
    pub bin: Container,
    /// The box cleared objects are set down in.
    pub drop_off: Container,
}

impl Default for Workcell {
    fn default() -> Self {
        Self::STANDARD
    }
}

/// A container as the description file states it (m, base frame).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContainerFile {
    centre: [f64; 3],
    half_inner: [f64; 2],
    wall_height: f64,
    thickness: f64,
}

/// The description file: `[bin]` and `[drop_off]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorkcellFile {
    bin: ContainerFile,
    drop_off: ContainerFile,
}

impl From<ContainerFile> for Container {
    fn from(c: ContainerFile) -> Self {
        Self {
            centre: DVec3::from_array(c.centre),
            half_inner: c.half_inner,
            wall_height: c.wall_height,
            thickness: c.thickness,
        }
    }
}

/// Farthest a container's centre may be from the robot's base axis (m): the
/// Panda reaches 0.855 m, and a grasp needs the hand above the floor.
const MAX_REACH: f64 = 0.8;

impl Workcell {
    /// The cell the experiments use; `config/workcell.toml` states it.
    pub const STANDARD: Workcell = Workcell {
        bin: BIN,
        drop_off: DROP_OFF,
    };

    /// Reads and checks a description file (TOML, `[bin]` and `[drop_off]`,
    /// each with `centre`, `half_inner`, `wall_height` and `thickness` in
    /// metres in the robot's base frame).
    pub fn load(path: &Path) -> Result<Self> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| Error::Workcell {
            path: origin.clone(),
            detail: format!("cannot read it: {e}"),
        })?;
        Self::parse_from(&text, &origin)
    }

    /// The cell a process works in: the file given with `--workcell`, or
    /// [`Workcell::STANDARD`] without one.
    pub fn from_arg(path: Option<&Path>) -> Result<Self> {
        path.map_or(Ok(Self::STANDARD), Self::load)
    }

    /// Parses and checks a description (see [`Workcell::load`]).
    pub fn parse(text: &str) -> Result<Self> {
        Self::parse_from(text, "<text>")
    }

    /// [`Workcell::parse`], naming `origin` in its errors.
    fn parse_from(text: &str, origin: &str) -> Result<Self> {
        let bad = |detail: String| Error::Workcell {
            path: origin.to_owned(),
            detail,
        };
        let file: WorkcellFile = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let cell = Self {
            bin: file.bin.into(),
            drop_off: file.drop_off.into(),
        };
        cell.check().map_err(bad)?;
        Ok(cell)
    }

    /// Whether the cell can be built and worked in: finite sizes in sane
    /// ranges, both containers within the arm's reach and apart.
    fn check(&self) -> core::result::Result<(), String> {
        for (name, c) in [("bin", &self.bin), ("drop_off", &self.drop_off)] {
            let values = [
                c.centre.x,
                c.centre.y,
                c.centre.z,
                c.half_inner[0],
                c.half_inner[1],
                c.wall_height,
                c.thickness,
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "{name}: every value must be finite (NaN and Inf are rejected)"
                ));
            }
            for (what, v, lo, hi) in [
                ("half_inner[0]", c.half_inner[0], 0.05, 0.4),
                ("half_inner[1]", c.half_inner[1], 0.05, 0.4),
                ("wall_height", c.wall_height, 0.01, 0.3),
                ("thickness", c.thickness, 0.002, 0.05),
                ("centre[2]", c.centre.z, -0.1, 0.3),
            ] {
                if !(lo..=hi).contains(&v) {
                    return Err(format!(
                        "{name}.{what} = {v} m is outside [{lo}, {hi}] m; sizes are in metres"
                    ));
                }
            }
            let reach = c.centre.truncate().length();
            if !(0.25..=MAX_REACH).contains(&reach) {
                return Err(format!(
                    "{name}: its centre is {reach:.3} m from the robot's base axis; \
                     the Panda works between 0.25 and {MAX_REACH} m from it"
                ));
            }
        }
        let (b, d) = (&self.bin, &self.drop_off);
        let apart = |k: usize, bh: f64, dh: f64| {
            (b.centre[k] - d.centre[k]).abs() >= bh + dh + b.thickness + d.thickness
        };
        if !apart(0, b.half_inner[0], d.half_inner[0])
            && !apart(1, b.half_inner[1], d.half_inner[1])
        {
            return Err("the bin and the drop-off box overlap; move one of them".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STANDARD_FILE: &str = include_str!("../../config/workcell.toml");

    #[test]
    fn the_committed_description_is_the_standard_cell() {
        assert_eq!(Workcell::parse(STANDARD_FILE).unwrap(), Workcell::STANDARD);
    }

    #[test]
    fn bad_descriptions_are_refused_with_what_was_wrong() {
        let cases = [
            ("wall_height = 0.06", "wall_height = nan", "finite"),
            ("wall_height = 0.06", "wall_height = 6.0", "wall_height = 6"),
            (
                "centre = [0.5, 0.0, 0.01]",
                "centre = [2.5, 0.0, 0.01]",
                "base axis",
            ),
            (
                "centre = [0.5, 0.0, 0.01]",
                "centre = [0.25, 0.45, 0.01]",
                "overlap",
            ),
            ("thickness = 0.01", "thickness = 0.01\ncolour = 3", "colour"),
            ("[drop_off]", "[dropoff]", "dropoff"),
        ];
        for (from, to, says) in cases {
            assert!(STANDARD_FILE.contains(from), "{from}");
            let text = STANDARD_FILE.replacen(from, to, 1);
            let err = Workcell::parse(&text).unwrap_err().to_string();
            assert!(err.contains(says), "{to}: {err}");
        }
        let missing = Workcell::load(Path::new("/nonexistent/workcell.toml")).unwrap_err();
        assert!(
            missing.to_string().contains("/nonexistent/workcell.toml"),
            "{missing}"
        );
    }

    #[test]
    fn containment_respects_the_margin_and_the_rim_is_above_the_floor() {
        let inside = BIN.centre + DVec3::new(0.16, -0.21, 0.0);
        assert!(BIN.contains_xy(inside, 0.0));
        assert!(!BIN.contains_xy(inside, 0.02));
        assert!(!BIN.contains_xy(BIN.centre + DVec3::new(0.18, 0.0, 0.0), 0.0));
        assert!((BIN.rim_z() - 0.07).abs() < 1e-12);
        // The bins do not overlap.
        let gap = (DROP_OFF.centre.y - DROP_OFF.half_inner[1]) - (BIN.centre.y + BIN.half_inner[1]);
        assert!(gap > 2.0 * BIN.thickness, "gap {gap}");
    }

    #[test]
    fn pads_must_stay_clear_of_the_walls() {
        let c = BIN.centre.truncate();
        assert!(BIN.pads_inside(c, DVec2::X, 0.08));
        // 20 mm from the +x wall: closing along x puts a pad through it, along y not.
        let near = c + DVec2::new(BIN.half_inner[0] - 0.02, 0.0);
        assert!(!BIN.pads_inside(near, DVec2::X, 0.04));
        assert!(BIN.pads_inside(near, DVec2::Y, 0.04));
        // 20 mm from the +y wall, closing at 45°: the middle of a pad's outer
        // face keeps 2.9 mm more than the clearance, a corner 4.9 mm less.
        let diagonal = DVec2::new(1.0, 1.0).normalize();
        let by_wall = c + DVec2::new(0.0, BIN.half_inner[1] - 0.02);
        assert!(!BIN.pads_inside(by_wall, diagonal, 0.02));
        assert!(BIN.pads_inside(by_wall, DVec2::X, 0.02));
        // Over the wall, the fingertips above the rim: clear; at it: not.
        let rim = BIN.rim_z();
        assert!(BIN.pads_clear(by_wall, diagonal, 0.02, rim + PAD_WALL_CLEARANCE));
        assert!(!BIN.pads_clear(by_wall, diagonal, 0.02, rim));
        assert!(BIN.pads_clear(by_wall, DVec2::X, 0.02, BIN.centre.z));
    }
}
