//! The Franka Hand: two fingers on prismatic joints, driven by finger forces
//! like the real gripper's controller. Objects are held by friction only.
//!
//! Commands follow the Franka Hand: `Move` (to a width at a speed), `Grasp`
//! (close at a speed until something stops the fingers, then squeeze with a
//! force; succeeds when the width lands within the tolerances), `Stop`,
//! `Homing` (open fully).

use duqim_shared::msg::GripperAction;
use duqim_shared::panda::{FLANGE_D, TCP_D, TCP_YAW, limits};
use glam::{Quat, Vec3};
use rapier3d::prelude::*;

use crate::error::{Result, SimError};

/// Each finger travels 0..=HALF_STROKE (m) from the centre line.
const HALF_STROKE: f32 = 0.04;
/// Finger pad half sizes: across (x), thickness (along the closing axis), length.
const PAD: Vec3 = Vec3::new(
    (limits::FINGER_PAD_WIDTH * 0.5) as f32,
    (limits::FINGER_PAD_THICKNESS * 0.5) as f32,
    (limits::FINGER_PAD_LENGTH * 0.5) as f32,
);
/// Pad centre above the TCP: the fingertips reach `FINGERTIP_BELOW_TCP` below it.
const PAD_ABOVE_TCP: f32 = (limits::FINGER_PAD_LENGTH * 0.5 - limits::FINGERTIP_BELOW_TCP) as f32;
/// Mass of one finger with its carriage (kg); the hand's published 0.73 kg includes both, so
/// link 7 carries the hand less the fingers (see [`fingers_inertial`]).
pub(crate) const FINGER_MASS: f32 = 0.05;
/// Position gain of the finger servo (N/m) and its damping (N·s/m).
const KP: f32 = 3000.0;
const KD: f32 = 40.0;
/// Stiffness (N/m) and damping (N·s/m) coupling the two fingers, as the
/// Franka Hand's one motor and rack do: they open and close together, so
/// the hand is symmetric about the TCP. Without it each finger drifted on
/// its own under the arm's accelerations while the pair kept its total
/// width: one pad ended up to 17 mm off where the width said, on a bin wall
/// 6 mm clear of where it should have been (`examples/descend_probe.rs`).
/// Stiff but stable at dt = 1 ms for the 25 g the relative motion moves.
const COUPLING_K: f32 = 10_000.0;
const COUPLING_D: f32 = 15.0;
/// Largest force a finger servo exerts while moving (N).
const MOVE_FORCE: f32 = 60.0;
/// Below this finger speed (m/s) a closing grasp counts as blocked.
const BLOCKED_SPEED: f32 = 0.002;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Servo both fingers to `target` (per-finger opening) at `speed`.
    Move { target: f32, speed: f32 },
    /// Closing at `speed` until blocked, then squeezing with `force`.
    Grasp {
        width: f32,
        speed: f32,
        force: f32,
        eps_in: f32,
        eps_out: f32,
        squeezing: bool,
    },
    /// Hold the current opening.
    Hold { target: f32 },
}

/// The two fingers and their controller.
pub(crate) struct Hand {
    fingers: [RigidBodyHandle; 2],
    /// Joint frames in link 7, one per finger (its X is the opening direction).
    frames: [Pose; 2],
    mode: Mode,
    /// The servo's moving set point (per-finger opening).
    reference: f32,
    grasped: bool,
    busy: bool,
    blocked_ticks: u32,
}

/// `user_data` of finger colliders.
pub(crate) const FINGER_TAG: u128 = 0;

impl Hand {
    /// Adds the fingers to link 7 (`hand_body`), open to `opening` (m, total).
    pub(crate) fn new(
        world: &mut PhysicsWorld,
        hand_body: RigidBodyHandle,
        opening: f32,
    ) -> Result<Self> {
        let s0 = (opening * 0.5).clamp(0.0, HALF_STROKE);
        let link7 = *world.bodies[hand_body].position();
        // The TCP in link 7: flange offset, hand yaw, then the TCP depth.
        let tcp = Pose::from_parts(
            Vec3::new(0.0, 0.0, (FLANGE_D + TCP_D) as f32),
            Quat::from_rotation_z(TCP_YAW as f32),
        );
        let mut fingers = [hand_body; 2];
        let mut frames = [Pose::IDENTITY; 2];
        for (k, side) in [1.0f32, -1.0].into_iter().enumerate() {
            // Pads centred slightly above the TCP; X of the joint frame = ±TCP y.
            let rot = Quat::from_rotation_z(side * core::f32::consts::FRAC_PI_2);
            let frame = tcp * Pose::from_parts(Vec3::new(0.0, 0.0, -PAD_ABOVE_TCP), rot);
            frames[k] = frame;
            let at = link7 * frame * Pose::from_translation(Vec3::new(s0 + PAD.y, 0.0, 0.0));
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(at)
                    .additional_mass_properties(MassProperties::new(
                        Vec3::ZERO,
                        FINGER_MASS,
                        Vec3::splat(1e-6),
                    ))
                    .can_sleep(false),
            );
            // In the joint frame the pad's thickness runs along X.
            world.insert_collider(
                ColliderBuilder::cuboid(PAD.y, PAD.x, PAD.z)
                    .density(0.0)
                    .friction(1.0)
                    .user_data(FINGER_TAG),
                Some(body),
            );
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
                .local_frame1(frame)
                .local_frame2(Pose::from_translation(Vec3::new(-PAD.y, 0.0, 0.0)))
                .limits(JointAxis::LinX, [0.0, HALF_STROKE])
                .contacts_enabled(false)
                .build();
            world
                .multibody_joints
                .insert(hand_body, body, joint, true)
                .ok_or_else(|| SimError::ImpossibleScene("a finger joint closes a loop".into()))?;
            fingers[k] = body;
        }
        // The multibody places links from its coordinates: open the fingers there.
        if let Some(id) = world.multibody_joints.rigid_body_link(fingers[0]).copied()
            && let Some(mb) = world.multibody_joints.get_multibody_mut(id.multibody)
        {
            let mut disp = vec![0.0; mb.ndofs()];
            for &f in &fingers {
                if let Some(link) = mb.links().find(|l| l.rigid_body_handle() == f) {
                    disp[link.assembly_id()] = s0;
                }
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
        Ok(Self {
            fingers,
            frames,
            mode: Mode::Hold { target: s0 },
            reference: s0,
            grasped: false,
            busy: false,
            blocked_ticks: 0,
        })
    }

    /// The two finger bodies.
    #[allow(dead_code)]
    pub(crate) fn finger_bodies(&self) -> [RigidBodyHandle; 2] {
        self.fingers
    }

    /// Per-finger opening and opening speed, from the bodies.
    fn finger_state(
        &self,
        world: &PhysicsWorld,
        hand_body: RigidBodyHandle,
        k: usize,
    ) -> (f32, f32) {
        let hand = &world.bodies[hand_body];
        let joint = *hand.position() * self.frames[k];
        let finger = &world.bodies[self.fingers[k]];
        let axis = joint.rotation * Vec3::X;
        let s = (finger.translation() - joint.translation).dot(axis) - PAD.y;
        // The joint's own velocity, not the bodies' (one substep old, see `Arm::joint_state`).
        let v = super::coordinate_velocity(world, self.fingers[k]);
        (s, v)
    }

    /// Each finger's opening (m).
    pub(crate) fn openings(&self, world: &PhysicsWorld, hand_body: RigidBodyHandle) -> [f32; 2] {
        [0, 1].map(|k| self.finger_state(world, hand_body, k).0)
    }

    /// Total opening (m).
    pub(crate) fn width(&self, world: &PhysicsWorld, hand_body: RigidBodyHandle) -> f32 {
        (0..2)
            .map(|k| self.finger_state(world, hand_body, k).0)
            .sum()
    }

    /// Hands the solver a finger's travel limits only near them (`limits.rs`);
    /// always when `gating` is false.
    pub(crate) fn gate_limits(
        &self,
        world: &mut PhysicsWorld,
        hand_body: RigidBodyHandle,
        gating: bool,
    ) {
        let s = self.openings(world, hand_body);
        for (k, &s) in s.iter().enumerate() {
            super::limits::gate(world, self.fingers[k], JointAxis::LinX, s, gating);
        }
    }

    /// Whether an object is held within the grasp tolerances.
    pub(crate) fn grasped(&self) -> bool {
        self.grasped
    }

    /// Whether a command is executing.
    pub(crate) fn busy(&self) -> bool {
        self.busy
    }

    /// Starts a command (already validated by the caller).
    pub(crate) fn command(
        &mut self,
        action: GripperAction,
        width: f64,
        speed: f64,
        force: f64,
        eps: (f64, f64),
    ) {
        let speed = (speed as f32 * 0.5).max(1e-4); // per finger
        self.grasped = false;
        self.blocked_ticks = 0;
        self.busy = true;
        self.mode = match action {
            GripperAction::Move => Mode::Move {
                target: (width as f32 * 0.5).clamp(0.0, HALF_STROKE),
                speed,
            },
            GripperAction::Homing => Mode::Move {
                target: HALF_STROKE,
                speed: (limits::GRIPPER_MAX_SPEED as f32) * 0.5,
            },
            GripperAction::Grasp => Mode::Grasp {
                width: width as f32,
                speed,
                force: force as f32,
                eps_in: eps.0 as f32,
                eps_out: eps.1 as f32,
                squeezing: false,
            },
            GripperAction::Stop => {
                self.busy = false;
                Mode::Hold {
                    target: self.reference,
                }
            }
        };
    }

    /// Applies this step's finger forces.
    pub(crate) fn apply(&mut self, world: &mut PhysicsWorld, hand_body: RigidBodyHandle, dt: f32) {
        let (s0, v0) = self.finger_state(world, hand_body, 0);
        let (s1, v1) = self.finger_state(world, hand_body, 1);
        let (s, v) = ((s0 + s1) * 0.5, (v0 + v1) * 0.5);
        let force = match &mut self.mode {
            Mode::Hold { target } => servo(*target, 0.0, s, v),
            Mode::Move { target, speed } => {
                let step = (*target - self.reference).clamp(-*speed * dt, *speed * dt);
                self.reference += step;
                if (self.reference - *target).abs() < 1e-6 && (s - *target).abs() < 5e-4 {
                    let t = *target;
                    self.busy = false;
                    self.mode = Mode::Hold { target: t };
                }
                servo(self.reference, step / dt, s, v).clamp(-MOVE_FORCE, MOVE_FORCE)
            }
            Mode::Grasp {
                width,
                speed,
                force,
                eps_in,
                eps_out,
                squeezing,
            } => {
                if *squeezing {
                    let total = s0 + s1;
                    self.grasped = total >= *width - *eps_in && total <= *width + *eps_out;
                    -*force
                } else {
                    self.reference = (self.reference - *speed * dt).max(0.0);
                    // Blocked: stalled well behind the reference. The lead must
                    // exceed the servo's start-up lag, or a hand that has not
                    // begun to move counts as blocked on nothing.
                    let blocked = v.abs() < BLOCKED_SPEED && s > self.reference + 0.004;
                    self.blocked_ticks = if blocked { self.blocked_ticks + 1 } else { 0 };
                    if self.blocked_ticks > 20 || (self.reference == 0.0 && s < 0.001) {
                        *squeezing = true;
                        self.busy = false;
                    }
                    servo(self.reference, -*speed, s, v).clamp(-MOVE_FORCE, MOVE_FORCE)
                }
            }
        };
        // The rack: the more closed finger is pushed open, the other closed,
        // both towards the same side, and the hand takes the reaction.
        let couple = COUPLING_K * 0.5 * (s1 - s0) + COUPLING_D * 0.5 * (v1 - v0);
        for (k, f) in [(0, force + couple), (1, force - couple)] {
            let axis = (*world.bodies[hand_body].position() * self.frames[k]).rotation * Vec3::X;
            let at = world.bodies[self.fingers[k]].translation();
            world.bodies[self.fingers[k]].reset_forces(true);
            world.bodies[self.fingers[k]].add_force(axis * f, true);
            world.bodies[hand_body].add_force_at_point(-axis * f, at, true);
        }
    }
}

/// Both fingers as one body in link 7's frame (on the TCP axis, by symmetry).
pub(crate) fn fingers_inertial() -> duqim_shared::panda::Inertial {
    duqim_shared::panda::Inertial::new(
        2.0 * f64::from(FINGER_MASS),
        [0.0, 0.0, FLANGE_D + TCP_D - 0.01],
        [0.0; 6],
    )
}

fn servo(target: f32, target_speed: f32, s: f32, v: f32) -> f32 {
    KP * (target - s) + KD * (target_speed - v)
}
