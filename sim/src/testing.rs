//! Test fixtures shared by the simulator's tests.

use crate::world::World;

/// Board on the bin floor, a box on the board, a can on the box; a lone box beside.
pub(crate) const STACK: &str = r#"
[[objects]]
name = "board"
shape = "plate"
half_extents = [0.09, 0.03, 0.008]
position = [0.5, -0.05, 0.0185]
texture = "noise"
colour = [170, 120, 70]
[[objects]]
name = "box"
shape = "box"
half_extents = [0.025, 0.025, 0.02]
position = [0.5, -0.05, 0.0475]
texture = "checker"
colour = [40, 150, 70]
[[objects]]
name = "can"
shape = "cylinder"
half_extents = [0.02, 0.02, 0.03]
position = [0.5, -0.05, 0.098]
texture = "stripes"
colour = [200, 30, 40]
[[objects]]
name = "lone"
shape = "box"
half_extents = [0.02, 0.02, 0.02]
position = [0.5, 0.12, 0.031]
colour = [230, 190, 40]
"#;

/// The settled [`STACK`] world.
pub(crate) fn stack_world() -> World {
    World::from_toml(STACK, "stack").unwrap()
}
