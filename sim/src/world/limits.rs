//! Joint limits handed to the solver only where a joint is near one.
//!
//! rapier builds a velocity constraint for every limited multibody joint in
//! every substep, near its limit or not, and solves each through the arm's
//! factored mass matrix; a constraint whose joint is inside its range gets
//! impulse bounds [0, 0] and changes nothing. With the pile asleep the arm's
//! nine limits (seven joints, two fingers) were a measurable part of a step
//! (`results/sim_substeps.md`). So each step a joint's limit is enabled only
//! while its coordinate is within [`ANGLE_MARGIN`] or [`LENGTH_MARGIN`] of
//! either end, and the limits themselves stay stored on the joint. The
//! margins are a hundred times what a joint moves in one step at the
//! Panda's speed limits (2.61 rad/s; 0.05 m/s per finger), so a limit is
//! always in place before a joint can reach it, and the trajectory is the
//! one with every limit enabled (`arm_tests.rs`). `World::set_limit_gating`
//! turns this off, for that test and for the bench's baseline.

use core::f32::consts::TAU;

use rapier3d::prelude::*;

/// A revolute joint's limit is enabled within this of either end (rad).
pub(crate) const ANGLE_MARGIN: f32 = 0.25;
/// A prismatic joint's limit is enabled within this of either end (m).
pub(crate) const LENGTH_MARGIN: f32 = 0.005;

/// Enables or disables the limit on `axis` of the multibody joint that moves
/// `body`, from the joint's coordinate `at` (rad or m) and the limits stored
/// on the joint. Angles are compared modulo a turn, so a coordinate read in
/// (−π, π] still finds a limit above π (joint 6 reaches 3.75 rad); that can
/// only enable a limit early, never miss one. With `gating` false the limit
/// is always enabled.
pub(crate) fn gate(
    world: &mut PhysicsWorld,
    body: RigidBodyHandle,
    axis: JointAxis,
    at: f32,
    gating: bool,
) {
    let Some(id) = world.multibody_joints.rigid_body_link(body).copied() else {
        return;
    };
    let Some(link) = world
        .multibody_joints
        .get_multibody_mut(id.multibody)
        .and_then(|mb| mb.link_mut(id.id))
    else {
        return;
    };
    let data = &mut link.joint.data;
    let limits = data.limits[axis as usize];
    let angular = matches!(axis, JointAxis::AngX | JointAxis::AngY | JointAxis::AngZ);
    let near = |end: f32| {
        if angular {
            let d = (at - end).rem_euclid(TAU);
            d.min(TAU - d) <= ANGLE_MARGIN
        } else {
            (at - end).abs() <= LENGTH_MARGIN
        }
    };
    // Beyond either end counts as near: the limit must push it back.
    let inside = limits.min < at && at < limits.max;
    let enable = !gating || !inside || near(limits.min) || near(limits.max);
    data.limit_axes.set(axis.into(), enable);
}
