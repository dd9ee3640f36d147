//! The Panda as a rapier multibody driven by joint torques.
//!
//! Links 1..=7 take their masses and inertias from `duqim_shared::panda` (one
//! source of truth); their colliders are capsules along each link, massless so
//! that only the published inertias count. Joint `i` rotates about link `i`'s
//! z axis like the modified-DH model, so the simulator's joint angles are the
//! model's. rapier's multibody joints offer motors only, so an exact joint
//! torque τ is applied as +τ·axis on the child link and −τ·axis on the parent
//! (the multibody projects body torques through Jᵀ). Each joint carries a
//! small armature (rotor inertia, which also keeps 1 kHz stable) and viscous
//! friction; limits are rapier joint limits.

use duqim_shared::panda::{self, FLANGE_D, JOINTS, Joints, PandaModel, TCP_D, limits};
use glam::{Mat3, Quat, Vec3};
use rapier3d::prelude::*;

use crate::error::{Result, SimError};

/// Reflected rotor inertia per joint (kg·m²).
pub const ARMATURE: f32 = 0.05;
/// Viscous joint friction (N·m·s/rad).
pub const VISCOUS_FRICTION: f32 = 0.05;

/// `user_data` tag of arm colliders (never an object).
const ARM_TAG: u128 = 0;

/// The multibody arm and what it needs each step.
pub(crate) struct Arm {
    /// Base (fixed) and links 1..=7.
    bodies: [RigidBodyHandle; JOINTS + 1],
    /// One multibody joint per arm joint.
    joints: [MultibodyJointHandle; JOINTS],
    /// Joint frame in each child link: maps the joint's X (rapier's revolute axis) to z.
    frame_child: Pose,
    /// Joint frame in each parent link, per joint.
    frame_parent: [Pose; JOINTS],
}

/// rapier's revolute axis is the joint frame's X; DH joints turn about z.
fn x_to_z() -> Quat {
    Quat::from_rotation_y(-core::f32::consts::FRAC_PI_2)
}

fn pose_f32(t: &glam::DAffine3) -> Pose {
    let q = glam::DQuat::from_mat3(&t.matrix3).normalize();
    Pose::from_parts(t.translation.as_vec3(), q.as_quat().normalize())
}

impl Arm {
    /// Builds the arm at joint positions `q0`, fixed at the base frame's origin.
    pub(crate) fn new(world: &mut PhysicsWorld, model: &PandaModel, q0: &Joints) -> Result<Self> {
        let fk = panda::forward(q0);
        let base = world.insert_body(RigidBodyBuilder::fixed());
        // The base housing, for the camera and for collisions with the arm.
        world.insert_collider(
            ColliderBuilder::capsule_z(0.06, 0.07)
                .translation(Vector::new(-0.03, 0.0, 0.1))
                .density(0.0)
                .user_data(ARM_TAG),
            Some(base),
        );
        let mut bodies = [base; JOINTS + 1];
        let mut joints = Vec::with_capacity(JOINTS);
        let frame_child = Pose::from_parts(Vec3::ZERO, x_to_z());
        let mut frame_parent = [Pose::IDENTITY; JOINTS];
        let step0 = panda::forward(&[0.0; JOINTS]);
        for i in 0..JOINTS {
            // Link 7 carries the hand; its fingers are separate bodies.
            let inertial = if i == JOINTS - 1 {
                let f = super::hand::fingers_inertial();
                model
                    .link(i)
                    .combined(&panda::Inertial { mass: -f.mass, ..f })
            } else {
                *model.link(i)
            };
            let mass = MassProperties::with_inertia_matrix(
                inertial.com.as_vec3(),
                inertial.mass as f32,
                Mat3::from_cols(
                    inertial.inertia.x_axis.as_vec3(),
                    inertial.inertia.y_axis.as_vec3(),
                    inertial.inertia.z_axis.as_vec3(),
                ),
            );
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose_f32(&fk.links[i]))
                    .additional_mass_properties(mass)
                    .can_sleep(false),
            );
            for collider in link_colliders(i) {
                world.insert_collider(collider.density(0.0).user_data(ARM_TAG), Some(body));
            }
            // Parent-side joint frame: the DH step at q = 0, then X → z.
            let parent_from_child0 = if i == 0 {
                step0.links[0]
            } else {
                step0.links[i - 1].inverse() * step0.links[i]
            };
            let mut fp = pose_f32(&parent_from_child0);
            fp.rotation = (fp.rotation * x_to_z()).normalize();
            frame_parent[i] = fp;
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(fp)
                .local_frame2(frame_child)
                .limits(
                    JointAxis::AngX,
                    [limits::Q_MIN[i] as f32, limits::Q_MAX[i] as f32],
                )
                .contacts_enabled(false)
                .build();
            let handle = world
                .multibody_joints
                .insert(bodies[i], body, joint, true)
                .ok_or_else(|| {
                    SimError::ImpossibleScene(format!("arm joint {} closes a loop", i + 1))
                })?;
            joints.push(handle);
            bodies[i + 1] = body;
        }
        let joints: [MultibodyJointHandle; JOINTS] = joints
            .try_into()
            .map_err(|_| SimError::ImpossibleScene("the arm needs one joint per link".into()))?;
        let arm = Self {
            bodies,
            joints,
            frame_child,
            frame_parent,
        };
        arm.configure(world, q0);
        Ok(arm)
    }

    /// Armature, friction, no self-contacts, and the start configuration.
    fn configure(&self, world: &mut PhysicsWorld, q0: &Joints) {
        let Some((mb, _)) = world.multibody_joints.get_mut(self.joints[0]) else {
            return;
        };
        mb.set_self_contacts_enabled(false);
        let mut disp = vec![0.0; mb.ndofs()];
        for i in 0..JOINTS {
            // Link i+1 of the multibody (link 0 is the fixed base).
            if let Some(link) = mb.link(i + 1) {
                let dof = link.assembly_id();
                disp[dof] = q0[i] as f32;
                mb.armature_mut()[dof] = ARMATURE;
                mb.damping_mut()[dof] = VISCOUS_FRICTION;
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }

    /// Joint positions read from the link bodies, velocities from the
    /// multibody's own coordinates.
    ///
    /// Not from the links' angular velocities: rapier copies the multibody's
    /// velocities onto its link bodies at the start of each substep but not
    /// after the last one, so a body's velocity is one substep old (0.5 ms at
    /// [`super::SUBSTEPS`]), and how old would change with the substep count.
    pub(crate) fn joint_state(&self, world: &PhysicsWorld) -> (Joints, Joints) {
        let dq = core::array::from_fn(|i| {
            f64::from(super::coordinate_velocity(world, self.bodies[i + 1]))
        });
        (self.joint_positions(world), dq)
    }

    /// Joint positions from the link bodies, wrapped into (−π, π].
    fn joint_positions(&self, world: &PhysicsWorld) -> Joints {
        core::array::from_fn(|i| {
            let parent = &world.bodies[self.bodies[i]];
            let child = &world.bodies[self.bodies[i + 1]];
            let jp = *parent.position() * self.frame_parent[i];
            let jc = *child.position() * self.frame_child;
            let rel = (jp.rotation.inverse() * jc.rotation).normalize();
            let q = f64::from(2.0 * rel.x.atan2(rel.w));
            (q + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU) - core::f64::consts::PI
        })
    }

    /// Applies joint torques for the next step, replacing every force and
    /// torque of the last step on the links (rapier keeps user forces until
    /// reset: the hand's reactions on link 7 would add up step after step).
    pub(crate) fn apply_torques(&self, world: &mut PhysicsWorld, tau: &Joints) {
        for &b in &self.bodies {
            if let Some(rb) = world.bodies.get_mut(b) {
                rb.reset_forces(true);
                rb.reset_torques(true);
            }
        }
        for i in 0..JOINTS {
            let axis = {
                let parent = &world.bodies[self.bodies[i]];
                (*parent.position() * self.frame_parent[i]).rotation * Vec3::X
            };
            let t = axis * tau[i] as f32;
            world.bodies[self.bodies[i + 1]].add_torque(t, true);
            world.bodies[self.bodies[i]].add_torque(-t, true);
        }
    }

    /// Hands the solver only the joint limits the arm is near (`limits.rs`);
    /// all of them when `gating` is false.
    pub(crate) fn gate_limits(&self, world: &mut PhysicsWorld, gating: bool) {
        for (i, q) in self.joint_positions(world).into_iter().enumerate() {
            super::limits::gate(world, self.bodies[i + 1], JointAxis::AngX, q as f32, gating);
        }
    }

    /// Link 7, which carries the hand.
    pub(crate) fn hand_body(&self) -> RigidBodyHandle {
        self.bodies[JOINTS]
    }

    /// The link bodies (base first).
    pub(crate) fn bodies(&self) -> &[RigidBodyHandle; JOINTS + 1] {
        &self.bodies
    }
}

/// Capsules approximating link `i` (0-based: link 1..=7) in its DH frame.
fn link_colliders(i: usize) -> Vec<ColliderBuilder> {
    let cap = |a: Vec3, b: Vec3, r: f32| ColliderBuilder::capsule_from_endpoints(a, b, r);
    match i {
        0 => vec![cap(
            Vec3::new(0.0, 0.0, -0.19),
            Vec3::new(0.0, 0.0, -0.02),
            0.06,
        )],
        1 => vec![cap(
            Vec3::new(0.0, 0.0, -0.06),
            Vec3::new(0.0, -0.14, 0.0),
            0.06,
        )],
        2 => vec![cap(
            Vec3::new(0.0, 0.0, -0.15),
            Vec3::new(0.08, 0.0, 0.0),
            0.06,
        )],
        3 => vec![cap(
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(-0.08, 0.1, 0.0),
            0.06,
        )],
        4 => vec![cap(
            Vec3::new(0.0, 0.08, -0.26),
            Vec3::new(0.0, 0.0, -0.05),
            0.055,
        )],
        5 => vec![cap(
            Vec3::new(0.0, 0.0, -0.03),
            Vec3::new(0.08, 0.0, 0.0),
            0.05,
        )],
        _ => vec![
            // Link 7 and the Franka Hand body (fingers are separate).
            cap(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.08), 0.045),
            ColliderBuilder::cuboid(
                limits::HAND_BODY_HALF_WIDTH as f32,
                limits::HAND_BODY_HALF_LENGTH as f32,
                limits::HAND_BODY_HALF_HEIGHT as f32,
            )
            .translation(Vector::new(
                0.0,
                0.0,
                (FLANGE_D + TCP_D - limits::HAND_BODY_ABOVE_TCP - limits::HAND_BODY_HALF_HEIGHT)
                    as f32,
            ))
            .rotation(Vector::new(0.0, 0.0, -core::f32::consts::FRAC_PI_4)),
        ],
    }
}
