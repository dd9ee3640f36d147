//! The cell's fixed geometry: the bin the robot clears and the drop-off box.
//!
//! A real cell is measured once and configured; the simulator builds exactly
//! this cell, and the planner plans in it. The bin is shallow (6 cm walls) on
//! purpose: the Franka Hand's 20 cm housing sits 5 cm above its fingertips,
//! and deeper walls would leave objects near them out of reach from above.

use glam::{DVec2, DVec3};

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

/// The drop-off box cleared objects go to, to the robot's left: a 32 × 28 cm
/// tote, large enough for a whole pile (a 24 × 20 cm box filled to its rim
/// before a random pile was cleared, and objects set down on that heap
/// rolled out). Its near wall stays 35 cm from the robot's x axis, out of
/// the observation camera's view.
pub const DROP_OFF: Container = Container {
    centre: DVec3::new(0.25, 0.49, 0.01),
    half_inner: [0.16, 0.14],
    wall_height: 0.08,
    thickness: 0.01,
};

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
