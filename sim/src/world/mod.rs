//! The physics world: environment, objects, stepping, and ground truth.
//!
//! dt = 1 ms, gravity along −z of the base frame (`panda_link0`), f32 physics.
//! Any NaN or runaway velocity stops the run with [`SimError::Diverged`].

mod arm;
mod contact;
pub(crate) mod environment;
mod hand;
mod limits;
mod resist;
mod roll;
pub(crate) mod snapshot;
mod truth;
mod twist;

pub use arm::{ARMATURE, VISCOUS_FRICTION};
pub use snapshot::Snapshot;
pub use truth::SUPPORT_NORMAL_MIN_Z;

use duqim_shared::MAX_OBJECTS;
use duqim_shared::msg::{GroundTruth, ObjectTruth, Pose, object_flags};
use duqim_shared::panda::limits::GRIPPER_MAX_WIDTH;
use duqim_shared::panda::{JOINTS, Joints, PandaModel};
use glam::{DQuat, Vec3};
use rapier3d::prelude::*;

use crate::error::{Result, SimError};
use crate::scene::generate::vertical_half;
use crate::scene::{BinGeometry, ObjectSpec, Scene};

/// Simulation step (s).
pub const DT: f32 = 0.001;

/// Solver substeps per step.
///
/// Each substep rebuilds the arm's 9 × 9 joint-space mass matrix, most of a
/// step's cost with the pile asleep. Rapier's default is 4 substeps of one
/// Gauss–Seidel pass; 2 substeps of 2 passes ([`SOLVER_PASSES`]) converge the
/// contacts as often per step for half the mass matrices, and cost 0.5–0.6 of
/// the step (`cargo bench -p duqim-benches --bench sim` times both). Two
/// substeps of one pass were not enough: on 40 random dev episodes slips in
/// the lift and drops in the carry fell from 32 to 15 and misses rose from
/// 15 to 21, a coarser friction solve (`results/sim_substeps.md`).
pub const SUBSTEPS: usize = 2;
/// Gauss–Seidel passes of the contact solver within each substep (rapier's
/// default is 1): the passes that [`SUBSTEPS`] gives up, kept where they do
/// not rebuild the arm's mass matrix.
pub const SOLVER_PASSES: usize = 2;
/// More substeps than this buy no accuracy a 1 ms step can use.
const MAX_SUBSTEPS: usize = 16;

/// Speeds above this (m/s or rad/s) mean the integration blew up.
const RUNAWAY_SPEED: f32 = 50.0;
/// Objects below this height (m) fell off the table; they are frozen there.
const LOST_Z: f32 = -0.5;

/// Natural frequency of contact constraints between dynamic bodies (Hz).
const CONTACT_FREQUENCY: f32 = 300.0;
/// Speculative contact distance (m, with rapier's length unit of 1 m).
const PREDICTION_DISTANCE: f32 = 0.002;

/// A velocity change within one step larger than this (m/s) is an impact.
const IMPACT_DV: f32 = 0.25;

/// One dynamic object and what the simulator tracks about it.
#[derive(Debug, Clone)]
pub struct SimObject {
    /// Its description.
    pub spec: ObjectSpec,
    /// The rigid body.
    pub body: RigidBodyHandle,
    /// The collider.
    pub collider: ColliderHandle,
    /// [`object_flags`] bits other than position-derived ones (fragile, broken).
    pub sticky_flags: u8,
    /// True once taken out of the world (e.g. by a test or a reset).
    pub removed: bool,
    last_velocity: Vec3,
}

/// The simulated world.
pub struct World {
    physics: PhysicsWorld,
    objects: Vec<SimObject>,
    tick: u64,
    broken_events: u32,
    fell_events: u32,
    arm: Option<arm::Arm>,
    hand: Option<hand::Hand>,
    /// Torsional friction of the pads, carried from step to step.
    twist: twist::Twist,
    /// Rolling resistance of the tubes, carried from step to step.
    roll: roll::Roll,
    /// The scene is still settling: impacts are not part of the episode.
    settling: bool,
    /// Joint torques applied every step until replaced (N·m).
    tau: Joints,
    /// Joint limits handed to the solver only near them (`limits.rs`).
    limit_gating: bool,
    /// The bin and the drop-off box, as the scene's cell describes them.
    bin: BinGeometry,
    drop_off: BinGeometry,
}

/// Largest start-up interpenetration of two objects accepted (m).
const OVERLAP: f32 = 0.002;

/// `n` if it is a count of solver substeps or passes the step can use
/// (1 to [`MAX_SUBSTEPS`]), else an error naming `what` and its `default`.
fn solver_count(n: usize, what: &str, default: usize) -> Result<usize> {
    if (1..=MAX_SUBSTEPS).contains(&n) {
        Ok(n)
    } else {
        Err(SimError::Config(format!(
            "{n} {what}: give 1 to {MAX_SUBSTEPS} (default {default})"
        )))
    }
}

impl World {
    /// The world of a scene in the TOML scene format (`origin` names it in
    /// errors), settled.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        Self::new(&crate::scene::SceneFile::parse(text, origin)?.build()?)
    }

    /// The environment with the scene's objects; random piles are dropped one
    /// by one and settled, so the returned world is at rest.
    pub fn new(scene: &Scene) -> Result<Self> {
        if scene.objects.len() > MAX_OBJECTS {
            return Err(SimError::ImpossibleScene(format!(
                "{} objects exceed the {MAX_OBJECTS} the ground truth can describe",
                scene.objects.len()
            )));
        }
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = DT;
        physics.integration_parameters.num_solver_iterations = SUBSTEPS;
        physics.integration_parameters.num_internal_pgs_iterations = SOLVER_PASSES;
        // Stiffer contacts than rapier's 30 Hz default: a light finger pad
        // squeezing a light object with 20 N would otherwise sink centimetres in.
        physics
            .integration_parameters
            .contact_softness
            .natural_frequency = CONTACT_FREQUENCY;
        // Speculative contacts within 2 mm, not rapier's default 2 cm (tuned for
        // metre-sized bodies): at 2 cm a finger pad centimetres from a bottle
        // already pushed it through the arm's joint coupling. CCD on the
        // objects keeps them from tunnelling.
        physics
            .integration_parameters
            .normalized_prediction_distance = PREDICTION_DISTANCE;
        let (bin, drop_off) = (
            BinGeometry::of(&scene.cell.bin),
            BinGeometry::of(&scene.cell.drop_off),
        );
        environment::build(&mut physics, &bin, &drop_off);
        let mut world = Self {
            physics,
            objects: Vec::with_capacity(scene.objects.len()),
            tick: 0,
            broken_events: 0,
            fell_events: 0,
            arm: None,
            hand: None,
            twist: twist::Twist::default(),
            roll: roll::Roll::default(),
            settling: true,
            tau: [0.0; JOINTS],
            limit_gating: true,
            bin,
            drop_off,
        };
        for placed in &scene.objects {
            let mut position = placed.position;
            if scene.settle {
                // Drop from just above whatever is already there.
                position.z = world.highest_point() + vertical_half(&placed.spec) * 1.5 + 0.02;
            }
            world.spawn(&placed.spec, position, placed.rotation);
            if scene.settle {
                world.settle(1.5)?;
            }
        }
        if !scene.settle {
            world.refuse_overlaps()?;
        }
        world.settle(2.0)?;
        // Settling is not part of the episode: impacts while dropping do not count.
        for o in &mut world.objects {
            o.sticky_flags &= !object_flags::BROKEN;
        }
        world.broken_events = 0;
        world.fell_events = 0;
        world.settling = false;
        Ok(world)
    }

    /// Refuses objects placed inside one another (more than [`OVERLAP`]):
    /// the solver would push them apart violently, and a hand-placed scene
    /// that does this is a mistake in the file, not a scene.
    fn refuse_overlaps(&self) -> Result<()> {
        for (i, a) in self.objects.iter().enumerate() {
            for (j, b) in self.objects.iter().enumerate().skip(i + 1) {
                let (ca, cb) = (
                    &self.physics.colliders[a.collider],
                    &self.physics.colliders[b.collider],
                );
                let contact = rapier3d::parry::query::contact(
                    ca.position(),
                    ca.shape(),
                    cb.position(),
                    cb.shape(),
                    0.0,
                );
                if let Ok(Some(c)) = contact
                    && c.dist < -OVERLAP
                {
                    return Err(SimError::ImpossibleScene(format!(
                        "objects {i} ({}) and {j} ({}) overlap by {:.1} mm at the start; move them apart or stack one on the other",
                        a.spec.family,
                        b.spec.family,
                        -1000.0 * c.dist
                    )));
                }
            }
        }
        Ok(())
    }

    fn spawn(&mut self, spec: &ObjectSpec, position: Vec3, rotation: glam::Quat) {
        let index = self.objects.len();
        let body = RigidBodyBuilder::dynamic()
            .pose(rapier3d::math::Pose::from_parts(position, rotation))
            .ccd_enabled(true)
            .build();
        let body = self.physics.insert_body(body);
        let h = spec.half_extents;
        let builder = match spec.shape {
            duqim_shared::msg::ShapeKind::Box | duqim_shared::msg::ShapeKind::Plate => {
                ColliderBuilder::cuboid(h.x, h.y, h.z)
            }
            // Parry's cylinder runs along y; ours along local z.
            duqim_shared::msg::ShapeKind::Cylinder => ColliderBuilder::cylinder(h.z, h.x)
                .rotation(Vector::new(core::f32::consts::FRAC_PI_2, 0.0, 0.0)),
            duqim_shared::msg::ShapeKind::Tube => {
                ColliderBuilder::capsule_z((h.z - h.x).max(1e-3), h.x)
            }
        };
        let collider = builder
            .mass(spec.mass)
            .friction(spec.friction)
            .restitution(0.0)
            .user_data(index as u128 + 1)
            .build();
        let collider = self.physics.insert_collider(collider, Some(body));
        self.objects.push(SimObject {
            spec: spec.clone(),
            body,
            collider,
            sticky_flags: if spec.fragile {
                object_flags::FRAGILE
            } else {
                0
            },
            removed: false,
            last_velocity: Vec3::ZERO,
        });
    }

    /// Top of the highest object (or of the bin floor), m.
    fn highest_point(&self) -> f32 {
        self.objects
            .iter()
            .filter(|o| !o.removed)
            .map(|o| self.physics.colliders[o.collider].compute_aabb().maxs.z)
            .fold(self.bin.centre.z, f32::max)
    }

    /// Adds the Panda at joint positions `q0`, with `model`'s inertias and
    /// the hand wide open.
    pub fn add_arm(&mut self, model: &PandaModel, q0: &Joints) -> Result<()> {
        self.add_arm_opened(model, q0, GRIPPER_MAX_WIDTH)
    }

    /// As [`World::add_arm`] with the hand open to `opening` (m), 0 up to
    /// `GRIPPER_MAX_WIDTH`: a view from the hand camera as a planner takes it.
    pub fn add_arm_opened(&mut self, model: &PandaModel, q0: &Joints, opening: f64) -> Result<()> {
        duqim_shared::panda::limits::check_position(q0)?;
        if !(0.0..=GRIPPER_MAX_WIDTH).contains(&opening) {
            return Err(SimError::ImpossibleScene(format!(
                "a hand opening of {opening} m: give 0 to {GRIPPER_MAX_WIDTH} m"
            )));
        }
        if self.arm.is_some() {
            return Err(SimError::ImpossibleScene(
                "the world already has an arm".into(),
            ));
        }
        let arm = arm::Arm::new(&mut self.physics, model, q0)?;
        self.hand = Some(hand::Hand::new(
            &mut self.physics,
            arm.hand_body(),
            opening as f32,
        )?);
        self.arm = Some(arm);
        Ok(())
    }

    /// Starts a Franka Hand command; rejects malformed ones with a clear error.
    pub fn gripper_command(&mut self, cmd: &duqim_shared::msg::GripperCommand) -> Result<()> {
        let action = cmd.validate()?;
        let hand = self
            .hand
            .as_mut()
            .ok_or_else(|| SimError::ImpossibleScene("gripper command without an arm".into()))?;
        hand.command(
            action,
            cmd.width,
            cmd.speed,
            cmd.force,
            (cmd.epsilon_inner, cmd.epsilon_outer),
        );
        Ok(())
    }

    /// Gripper opening (m), grasped and busy flags; `None` without an arm.
    pub fn gripper_state(&self) -> Option<(f64, bool, bool)> {
        let (arm, hand) = (self.arm.as_ref()?, self.hand.as_ref()?);
        let width = hand.width(&self.physics, arm.hand_body());
        Some((f64::from(width), hand.grasped(), hand.busy()))
    }

    /// Each finger's opening from the centre line (m), `None` without a hand.
    pub fn finger_openings(&self) -> Option<[f32; 2]> {
        let (arm, hand) = (self.arm.as_ref()?, self.hand.as_ref()?);
        Some(hand.openings(&self.physics, arm.hand_body()))
    }

    /// Joint positions and velocities of the arm, `None` without one.
    pub fn arm_state(&self) -> Option<(Joints, Joints)> {
        self.arm.as_ref().map(|a| a.joint_state(&self.physics))
    }

    /// Sets the joint torques applied from the next step on (N·m); NaN/Inf rejected.
    pub fn set_torques(&mut self, tau: &Joints) -> Result<()> {
        duqim_shared::validate::all_finite("joint torque", tau)?;
        self.tau = *tau;
        Ok(())
    }

    /// One 1 ms step. Tracks impacts (fragile objects break) and rejects divergence.
    pub fn step(&mut self) -> Result<()> {
        if let Some(arm) = &self.arm {
            // Joint torques first: they reset the links' torques; the hand adds after.
            arm.apply_torques(&mut self.physics, &self.tau);
            arm.gate_limits(&mut self.physics, self.limit_gating);
            if let Some(hand) = &mut self.hand {
                hand.apply(&mut self.physics, arm.hand_body(), DT);
                hand.gate_limits(&mut self.physics, arm.hand_body(), self.limit_gating);
                self.twist
                    .apply(&mut self.physics, hand.finger_bodies(), arm.hand_body(), DT);
            }
        }
        self.roll.apply(&mut self.physics, &self.objects, DT);
        self.physics.step();
        self.tick += 1;
        // rapier quietly resets and disables bodies that went non-finite: that
        // must stop the run, not pass unnoticed.
        let quarantine = self.physics.quarantine();
        if let Some(&body) = quarantine.bodies().first() {
            let which = self.objects.iter().position(|o| o.body == body);
            let link = self
                .arm
                .as_ref()
                .and_then(|a| a.bodies().iter().position(|&b| b == body));
            return Err(SimError::Diverged {
                tick: self.tick,
                what: match which {
                    Some(i) => format!(
                        "object {i} ({}) went non-finite",
                        self.objects[i].spec.family
                    ),
                    None => match link {
                        Some(l) => format!("arm link {l} went non-finite"),
                        None => "an environment body went non-finite".into(),
                    },
                },
            });
        }
        if !quarantine.colliders().is_empty() {
            return Err(SimError::Diverged {
                tick: self.tick,
                what: "a collider's geometry went non-finite".into(),
            });
        }
        for o in self.objects.iter_mut().filter(|o| !o.removed) {
            let rb = &mut self.physics.bodies[o.body];
            if rb.translation().z < LOST_Z && !rb.is_fixed() {
                // Off the table: on the floor of the room, for good. Freeze it
                // there rather than let it fall forever.
                rb.set_body_type(RigidBodyType::Fixed, false);
                continue;
            }
            let (p, v, w) = (rb.translation(), rb.linvel(), rb.angvel());
            if !(p.is_finite() && v.is_finite() && w.is_finite())
                || v.length() > RUNAWAY_SPEED
                || w.length() > RUNAWAY_SPEED * 10.0
            {
                return Err(SimError::Diverged {
                    tick: self.tick,
                    what: format!(
                        "object {} at {p}, velocity {v} m/s, angular velocity {w} rad/s",
                        o.spec.family
                    ),
                });
            }
            let dv = (v - o.last_velocity).length();
            if dv > IMPACT_DV
                && o.spec.fragile
                && dv > o.spec.max_impact_speed
                && o.sticky_flags & object_flags::BROKEN == 0
                && !touches_robot(&self.physics, o.collider)
            {
                o.sticky_flags |= object_flags::BROKEN;
                self.broken_events += 1;
                if self.settling {
                    // Cleared once the scene has settled (see `World::new`).
                    tracing::debug!(
                        "tick {}: {} hit at {dv:.2} m/s while the scene settled (not counted)",
                        self.tick,
                        o.spec.family
                    );
                } else {
                    tracing::info!(
                        "tick {}: {} broke at ({:.3}, {:.3}, {:.3}): velocity changed by {dv:.2} m/s (survives {:.2}), from {:.2?} to {:.2?}",
                        self.tick,
                        o.spec.family,
                        p.x,
                        p.y,
                        p.z,
                        o.spec.max_impact_speed,
                        o.last_velocity,
                        v
                    );
                }
            }
            o.last_velocity = v;
        }
        Ok(())
    }

    /// Steps until every object is at rest (or `max_seconds` pass). Returns
    /// whether it came to rest.
    pub fn settle(&mut self, max_seconds: f32) -> Result<bool> {
        let mut calm = 0;
        for _ in 0..(max_seconds / DT) as usize {
            self.step()?;
            let moving = self.objects.iter().filter(|o| !o.removed).any(|o| {
                let rb = &self.physics.bodies[o.body];
                !rb.is_sleeping() && (rb.linvel().length() > 0.005 || rb.angvel().length() > 0.05)
            });
            calm = if moving { 0 } else { calm + 1 };
            if calm >= 50 {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Sets the solver substeps per step (default [`SUBSTEPS`]), so that a
    /// bench or a study can set today's count beside another in one run.
    pub fn set_substeps(&mut self, n: usize) -> Result<()> {
        self.physics.integration_parameters.num_solver_iterations =
            solver_count(n, "solver substeps per step", SUBSTEPS)?;
        Ok(())
    }

    /// Sets the contact solver's Gauss–Seidel passes within each substep
    /// (default [`SOLVER_PASSES`]). Unlike a substep, a pass does not rebuild
    /// the arm's mass matrix; a bench or a study sets another count.
    pub fn set_solver_passes(&mut self, n: usize) -> Result<()> {
        self.physics
            .integration_parameters
            .num_internal_pgs_iterations =
            solver_count(n, "solver passes per substep", SOLVER_PASSES)?;
        Ok(())
    }

    /// Whether the solver gets a joint's limits only near them (the default:
    /// the same motion for less work, `limits.rs`) or always, as rapier
    /// builds them; for the bench's baseline and the test that compares both.
    pub fn set_limit_gating(&mut self, on: bool) {
        self.limit_gating = on;
    }

    /// Wakes every body (sleeping bodies cost almost nothing to step).
    pub fn wake_all(&mut self) {
        self.physics.wake_up_all(true);
    }

    /// Takes object `i` out of the world (as if lifted away instantly).
    pub fn remove_object(&mut self, i: usize) {
        if let Some(o) = self.objects.get_mut(i).filter(|o| !o.removed) {
            o.removed = true;
            self.physics.remove_body_with_colliders(o.body, true);
            self.physics.wake_up_all(true);
        }
    }

    /// The objects, in scene order (index = ground-truth index).
    pub fn objects(&self) -> &[SimObject] {
        &self.objects
    }

    /// The geometry and object appearance now, for the camera.
    pub fn snapshot(&self) -> Snapshot {
        let appearance = self
            .objects
            .iter()
            .map(|o| (Vec3::from_array(o.spec.colour), o.spec.texture))
            .collect();
        Snapshot::capture(&self.physics, appearance)
    }

    /// Ticks stepped so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Centre position of object `i` (m), `None` if removed or unknown.
    pub fn object_position(&self, i: usize) -> Option<Vec3> {
        let o = self.objects.get(i).filter(|o| !o.removed)?;
        Some(self.physics.bodies[o.body].translation())
    }

    /// The direct-support graph from contacts: `g[i][j]` iff `i` rests directly on `j`.
    pub fn support_graph(&self) -> [[u8; MAX_OBJECTS]; MAX_OBJECTS] {
        truth::support_graph(&self.physics)
    }
    /// Where the robot (links or fingers) touches something else now: each
    /// active contact point (base frame) with what it touches. For finding
    /// out what stopped a motion; nothing in the episode reads it.
    pub fn robot_contacts(&self) -> Vec<(Vec3, &'static str)> {
        let w = &self.physics;
        let mut out = Vec::new();
        for pair in w.narrow_phase.contact_pairs() {
            let tag = |h| w.colliders.get(h).map(|c| environment::tag(c.user_data));
            let (t1, t2) = (tag(pair.collider1), tag(pair.collider2));
            let robot = |t: Option<environment::Tag>| t == Some(environment::Tag::Other);
            let other = match (robot(t1), robot(t2)) {
                (true, false) => t2,
                (false, true) => t1,
                _ => continue,
            };
            let what = match other {
                Some(environment::Tag::Object(_)) => "object",
                Some(environment::Tag::Table) => "table",
                Some(environment::Tag::Container) => "container",
                _ => "other",
            };
            let Some(c1) = w.colliders.get(pair.collider1) else {
                continue;
            };
            for m in pair.manifolds() {
                for p in &m.points {
                    if p.dist < 0.002 {
                        out.push((c1.position().transform_point(p.local_p1), what));
                    }
                }
            }
        }
        out
    }

    /// The full ground-truth snapshot (visibility is filled in by the camera).
    pub fn ground_truth(&mut self) -> GroundTruth {
        let mut gt = GroundTruth::empty();
        gt.tick = self.tick;
        gt.stamp_ns = self.tick * 1_000_000;
        gt.n_objects = self.objects.len() as u32;
        gt.support = self.support_graph();
        for (i, o) in self.objects.iter().enumerate() {
            let mut t = ObjectTruth {
                id: i as u32,
                shape: o.spec.shape.code(),
                half_extents: o.spec.half_extents.as_dvec3().to_array(),
                flags: o.sticky_flags,
                ..Default::default()
            };
            if o.removed {
                t.flags |= object_flags::CLEARED;
            } else {
                let rb = &self.physics.bodies[o.body];
                let (p, q) = (rb.translation(), *rb.rotation());
                t.pose = Pose {
                    position: p.as_dvec3().to_array(),
                    orientation: DQuat::from_xyzw(q.x.into(), q.y.into(), q.z.into(), q.w.into())
                        .normalize()
                        .to_array(),
                };
                t.flags |= location_flags(&self.bin, &self.drop_off, p, rb.linvel().length());
            }
            if t.flags & object_flags::FELL != 0 && o.sticky_flags & object_flags::FELL == 0 {
                self.fell_events += 1;
            }
            gt.objects[i] = t;
        }
        for (o, t) in self.objects.iter_mut().zip(gt.objects.iter()) {
            o.sticky_flags |= t.flags & object_flags::FELL;
        }
        gt.broken_events = self.broken_events;
        gt.fell_events = self.fell_events;
        gt
    }
}

/// The velocity of the one coordinate of the multibody joint that moves
/// `body` (rad/s or m/s), as the solver left it at the end of the step; 0 for
/// a body that is not a multibody link.
pub(crate) fn coordinate_velocity(world: &PhysicsWorld, body: RigidBodyHandle) -> f32 {
    let joints = &world.multibody_joints;
    joints
        .rigid_body_link(body)
        .and_then(|id| {
            let mb = joints.get_multibody(id.multibody)?;
            mb.joint_velocity(mb.link(id.id)?).iter().next().copied()
        })
        .unwrap_or(0.0)
}

/// Whether `collider` is in contact with the robot (fingers or links). A
/// fragile object squeezed between the fingers sees the solver's velocity
/// corrections, not impacts: those must not break it.
fn touches_robot(world: &PhysicsWorld, collider: ColliderHandle) -> bool {
    world
        .narrow_phase
        .contact_pairs_with(collider)
        .filter(|pair| pair.has_any_active_contact())
        .any(|pair| {
            let other = if pair.collider1 == collider {
                pair.collider2
            } else {
                pair.collider1
            };
            world
                .colliders
                .get(other)
                .is_some_and(|c| environment::tag(c.user_data) == environment::Tag::Other)
        })
}

/// Where an object is: in the bin, in the drop-off box, fallen elsewhere
/// (resting low outside both), or none of these (carried, or in flight).
fn location_flags(bin: &BinGeometry, drop_off: &BinGeometry, p: Vec3, speed: f32) -> u8 {
    if bin.contains_xy(p, -0.005) && p.z > bin.centre.z - 0.01 {
        object_flags::IN_BIN
    } else if drop_off.contains_xy(p, -0.005) && p.z > drop_off.centre.z - 0.01 {
        object_flags::CLEARED
    } else if p.z < bin.centre.z + bin.wall_height && speed < 0.05 {
        object_flags::FELL
    } else {
        0
    }
}

#[cfg(test)]
mod arm_tests;
#[cfg(test)]
mod tests;
