//! Rolling resistance of paste tubes.
//!
//! A paste tube is round at its cap and crimped flat at its other end, and
//! its wall gives: lying on a surface, it does not roll. To roll, the crimp's
//! fin (about as wide as the tube) must tip over, which takes a torque about
//! the tube's axis of about its weight times its radius. The simulator's tube
//! is a capsule (one round shape that the camera, the grasp labels and the
//! contact model all read the same way), and a capsule on its own rolls like
//! a steel bar: a finger brushing a lying tube sent it 20–30 cm across the
//! bin, and the next grasp found it on the other side (random dev seeds 304,
//! 305 and 311, `results/grasp_changes.md`): most of the grasps that closed
//! on nothing were on tubes.
//!
//! Each step, for each awake tube in contact with anything but the robot, the
//! torque about its axis that would stop its spin within the step is found
//! from the last step's torque and the spin left over (as the pads' torsional
//! friction does, `twist.rs`), and clamped to [`ROLLING_RESISTANCE`] times its
//! radius times the contacts' normal force of the last step, that force taken
//! as at most [`MAX_LOAD`] times the tube's weight. It is applied
//! to the tube and, opposite, to the dynamic objects it rests on, in
//! proportion to their share of the normal force: momentum is kept.
//!
//! The spin it stops is the tube's spin *relative* to what it touches (its
//! own less the force-weighted spin of its dynamic partners about its axis),
//! through the pair's joint inertia. Resisting the absolute spin, as this
//! did before, made a tube lying on a turning object brake itself and push
//! the object on, and the contacts then carried the tube along again: each
//! step moved angular momentum from one body to the other and added energy,
//! and in the drop-off box's heap a tube spun up to 700 rad/s until the
//! simulator stopped (random scenes 100 and 105, `results/bin_clearing.md`).
//! Two tubes lying on each other both act, each about its own axis.
//!
//! The cap on the force is what keeps a heap from feeding a tube: two tubes
//! lying across each other in the drop-off box each sent their reaction
//! into the other about their own axis, which for the other is a tipping
//! torque; the heap's contacts answered it with normal impulses of
//! 0.5–0.9 N·s per step (500–900 N on 60 g tubes), a limit that followed
//! them rose to 7–10 N·m, and the spins climbed from 35 to 580 rad/s until
//! the simulator stopped (random scene 100 run 0, collision-aware grasps,
//! `results/grasp_changes.md`). Such impulses are the solver pushing
//! bodies apart, not a load the crimp's fin carries.
//!
//! Spin about the other axes, and sliding, are left to the contact solver: a
//! pushed tube slides (friction 0.8 is less than the 1.0 that rolling needs)
//! and one that tips far enough still turns over. Bottles and cans are rigid
//! and round all along: they keep rolling as rapier rolls them.

use glam::Vec3;
use rapier3d::prelude::*;

use super::SimObject;
use super::contact;
use super::environment::{self, Tag};
use super::resist::{self, Memory};
use duqim_shared::msg::ShapeKind;

/// Torque that resists a lying tube's rolling per newton pressing it down
/// and per metre of its radius (dimensionless): the crimp's fin, about as
/// wide as the tube, tips over at a torque of the weight times about one
/// radius.
pub(crate) const ROLLING_RESISTANCE: f32 = 1.0;

/// The largest normal force a tube's rolling resistance follows, in
/// multiples of the tube's own weight: the catalogue's heaviest object (a
/// book of up to 0.4 kg) lying on its lightest tube (40 g) is ten times the
/// tube's weight, and 20 leaves room for a second one on top. More than
/// that is a contact being pushed apart.
pub(crate) const MAX_LOAD: f32 = 20.0;

/// The share of the last step's torque a tube starts the next step from.
/// All of it made the torque an integrator of the spin left over, and that
/// loop (torque, then the contact solver's reply a step later) has its
/// poles on the unit circle: it neither grew nor died by itself, and a heap's
/// contacts could feed it until a tube spun at 700 rad/s. With 0.9 it dies
/// away (poles at radius √0.9), and a tube on a slope creeps at a tenth of
/// the spin one step's gravity gives it.
pub(crate) const RETAINED: f32 = 0.9;

/// The rolling torques of the last step, per tube, to start the next step
/// from (the static torque a tube resting on a slope needs).
#[derive(Debug, Default)]
pub(crate) struct Roll {
    /// The rolling torque about its axis each tube was given in the last
    /// step (N·m).
    pub(super) torques: Memory<f32>,
    /// The dynamic bodies a tube presses on, with their normal impulses
    /// (kept to reuse the allocation).
    partners: Vec<(RigidBodyHandle, f32)>,
}

impl Roll {
    /// Applies this step's rolling resistance to the tubes among `objects`.
    pub(crate) fn apply(&mut self, world: &mut PhysicsWorld, objects: &[SimObject], dt: f32) {
        self.torques.begin();
        for o in objects {
            if o.removed || o.spec.shape != ShapeKind::Tube {
                continue;
            }
            let Some(rb) = world.bodies.get(o.body) else {
                continue;
            };
            if !rb.is_dynamic() || rb.is_sleeping() {
                continue;
            }
            // The capsule runs along the body's local z (`World::spawn`).
            let axis = rb.rotation() * Vec3::Z;
            let inv = axis.dot(rb.mass_properties().effective_world_inv_inertia * axis);
            if !(inv.is_finite() && inv > 0.0) {
                continue;
            }
            let impulse = pressing(world, o.collider, &mut self.partners);
            if impulse <= 0.0 {
                continue;
            }
            // The spin relative to the partners, and the inverse inertia
            // that torque meets: the tube's, and each partner's through the
            // share of the reaction it takes.
            let (mut theirs, mut inv) = (0.0, inv);
            for &(partner, part) in &self.partners {
                if let Some(p) = world.bodies.get(partner) {
                    let share = part / impulse;
                    theirs += share * p.angvel().dot(axis);
                    inv += share
                        * share
                        * axis.dot(p.mass_properties().effective_world_inv_inertia * axis);
                }
            }
            let spin = rb.angvel().dot(axis) - theirs;
            let before = self.torques.last(o.body).unwrap_or(0.0);
            let load = (impulse / dt).min(MAX_LOAD * o.spec.mass * world.gravity.length());
            let limit = ROLLING_RESISTANCE * o.spec.half_extents.x * load;
            let torque = resist::resisting(before, RETAINED, spin, inv, dt, limit);
            if torque == 0.0 || !torque.is_finite() {
                continue;
            }
            if let Some(rb) = world.bodies.get_mut(o.body) {
                rb.apply_torque_impulse(axis * (torque * dt), false);
            }
            for &(partner, share) in &self.partners {
                if let Some(p) = world.bodies.get_mut(partner) {
                    p.apply_torque_impulse(-axis * (torque * dt * share / impulse), false);
                }
            }
            self.torques.record(o.body, torque);
        }
        self.torques.end();
    }
}

/// The normal impulse of the last step on `collider` from everything but
/// the robot (N·s); the dynamic bodies among what it touches, with their
/// part of it, into `partners`.
fn pressing(
    world: &PhysicsWorld,
    collider: ColliderHandle,
    partners: &mut Vec<(RigidBodyHandle, f32)>,
) -> f32 {
    partners.clear();
    let mut total = 0.0;
    for t in contact::touching(&world.narrow_phase, collider) {
        let Some(oc) = world.colliders.get(t.other) else {
            continue;
        };
        if matches!(environment::tag(oc.user_data), Tag::Other) {
            continue;
        }
        let impulse = t.impulse();
        if impulse <= 0.0 {
            continue;
        }
        total += impulse;
        if let Some(body) = oc.parent()
            && world.bodies.get(body).is_some_and(|b| b.is_dynamic())
        {
            partners.push((body, impulse));
        }
    }
    total
}
