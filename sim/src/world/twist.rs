//! Torsional friction at the finger pads: a pad pressed on an object resists
//! the object's spin about the contact normal, up to a torque proportional
//! to the normal force (the soft-finger contact model of grasp analysis;
//! MuJoCo's `condim` 4).
//!
//! Rapier applies friction at each contact point only. A flat pad on a
//! round object touches it along a line, and once the object turns a little
//! that line meets the pad in a single point, about which nothing resists
//! spinning: an object held off its middle pivoted about the closing axis
//! and hung from the fingers (bottles and cans lost in the lift or the carry
//! had turned 17–51° in the fingers first, by the scorer's debug log).
//! A real pad is not rigid: pressed on a cylinder it flattens into a patch
//! some millimetres wide, and friction over that patch resists spin.
//!
//! Each step, for each object the pads touch, the torque about the mean pad
//! normal that would stop its spin relative to the hand within the step is
//! found from [`RETAINED`] of the last step's torque and the spin left over,
//! and clamped to [`TORSIONAL_FRICTION`] times the pads' normal force (from
//! the solver's impulses of the last step). It is applied to the object and,
//! opposite, to the hand: momentum is kept, and nothing beyond friction's
//! limit holds the object.

use glam::Vec3;
use rapier3d::prelude::*;

use super::contact;
use super::environment::{self, Tag};
use super::resist::{self, Memory};

/// Torque a pad's friction resists about its normal per newton pressing it
/// (m). A flat pad pressed on a cylinder lying across it bears on a line as
/// long as the pad is wide (22 mm); friction spread evenly along a line of
/// length `L` resists a spin about its middle up to μ·N·L/4, with μ = 0.9
/// (pad 1.0, objects 0.8, averaged as rapier does): 0.005 m, which is also
/// MuJoCo's default torsional coefficient. At the 40 N grasp force the two
/// pads resist 0.4 N·m.
pub(crate) const TORSIONAL_FRICTION: f32 = 0.005;

/// The share of the last step's torque the next step starts from.
///
/// All of it made the torque an integrator of the spin left over: with the
/// spin itself the integral of the torque, the loop's poles lie on the unit
/// circle (a six-step oscillation that neither grows nor dies), and the
/// contact solver's own friction, acting on the same spin a step later,
/// kept it going. A 26 g box closed on at 60° to its faces slipped out in
/// the lift, and closed on square to its faces it turned 246° about the
/// closing axis in the lift and fell in the swing
/// (`a_small_box_held_square_or_across_its_corners_stays_put_in_the_fingers`).
/// Keeping a share `r` puts the poles at radius √r. None of it (no memory)
/// lets a steady torque through: a bottle held 4 cm off its middle turned
/// 10° in the carry (`a_lying_bottle_held_off_its_middle_stays_level_until_friction_gives_way`),
/// as it did at 0.9; at 0.7 and 0.5 it turned 4.4° and 4.2°, and the box
/// held without slipping closed at every angle to its faces tried (0–90° in
/// steps of 10°, the same motions; at 1.0, 60° and 90° were lost and 40° and
/// 50° slipped 8–12 mm). 0.5: poles at radius 0.71, gone within ten steps.
pub(crate) const RETAINED: f32 = 0.5;

/// One object the pads touch this step.
#[derive(Debug, Clone, Copy)]
struct Touch {
    body: RigidBodyHandle,
    /// Sum of the pads' normals (pointing from finger 0 towards finger 1),
    /// each weighted by its normal impulse.
    axis: Vec3,
    /// The pads' normal impulse of the last step (N·s).
    impulse: f32,
}

/// The torsional friction the pads applied in the last step, per object, to
/// start the next step from (the static torque a held object needs).
#[derive(Debug, Default)]
pub(crate) struct Twist {
    torques: Memory<Vec3>,
    /// This step's touches (kept to reuse the allocation).
    touches: Vec<Touch>,
}

impl Twist {
    /// Applies this step's torsional friction between the pads of `fingers`
    /// (finger 0 first) and the objects they touch; the reaction goes to
    /// `hand_body`, which the fingers' joints hold rigidly in rotation.
    pub(crate) fn apply(
        &mut self,
        world: &mut PhysicsWorld,
        fingers: [RigidBodyHandle; 2],
        hand_body: RigidBodyHandle,
        dt: f32,
    ) {
        touching(world, fingers, &mut self.touches);
        let hand_spin = world
            .bodies
            .get(hand_body)
            .map_or(Vec3::ZERO, |b| b.angvel());
        self.torques.begin();
        let mut reaction = Vec3::ZERO;
        for &t in &self.touches {
            let Some(axis) = t.axis.try_normalize() else {
                continue;
            };
            let Some(rb) = world.bodies.get_mut(t.body) else {
                continue;
            };
            if !rb.is_dynamic() {
                continue;
            }
            let inv = rb.mass_properties().effective_world_inv_inertia * axis;
            let inv = axis.dot(inv);
            if !(inv.is_finite() && inv > 0.0) {
                continue;
            }
            let spin = (rb.angvel() - hand_spin).dot(axis);
            let before = self.torques.last(t.body).map_or(0.0, |tau| tau.dot(axis));
            let limit = TORSIONAL_FRICTION * t.impulse / dt;
            let torque = resist::resisting(before, RETAINED, spin, inv, dt, limit);
            if torque == 0.0 || !torque.is_finite() {
                continue;
            }
            rb.apply_torque_impulse(axis * torque * dt, true);
            reaction -= axis * torque;
            self.torques.record(t.body, axis * torque);
        }
        if reaction != Vec3::ZERO
            && let Some(hand) = world.bodies.get_mut(hand_body)
        {
            hand.apply_torque_impulse(reaction * dt, true);
        }
        self.torques.end();
    }
}

/// The objects the pads of `fingers` touch, with their pad normals and
/// impulses, into `out`.
fn touching(world: &PhysicsWorld, fingers: [RigidBodyHandle; 2], out: &mut Vec<Touch>) {
    out.clear();
    for (k, finger) in fingers.into_iter().enumerate() {
        let Some(fb) = world.bodies.get(finger) else {
            continue;
        };
        // Finger 0's normal towards the object, finger 1's away from it: both
        // then point the same way, from finger 0 towards finger 1.
        let side = if k == 0 { 1.0 } else { -1.0 };
        for &pad in fb.colliders() {
            for t in contact::touching(&world.narrow_phase, pad) {
                // Manifold normals point from collider 1 to collider 2.
                let (other, towards) = (t.other, if t.first { side } else { -side });
                let Some(oc) = world.colliders.get(other) else {
                    continue;
                };
                if !matches!(environment::tag(oc.user_data), Tag::Object(_)) {
                    continue;
                }
                let Some(body) = oc.parent() else {
                    continue;
                };
                let (mut axis, mut impulse) = (Vec3::ZERO, 0.0);
                for m in t.pair.manifolds() {
                    let i = contact::normal_impulse(m);
                    axis += m.data.normal * (towards * i);
                    impulse += i;
                }
                if impulse <= 0.0 {
                    continue;
                }
                match out.iter_mut().find(|t| t.body == body) {
                    Some(t) => {
                        t.axis += axis;
                        t.impulse += impulse;
                    }
                    None => out.push(Touch {
                        body,
                        axis,
                        impulse,
                    }),
                }
            }
        }
    }
}
