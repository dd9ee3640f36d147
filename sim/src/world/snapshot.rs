//! The scene's geometry at one instant, for the camera and the grasp labels.
//!
//! Every collider becomes a primitive (cuboid, cylinder, capsule) with its
//! world pose and bounding sphere. The snapshot owns plain data, so it is
//! `Send`: a frame can render on another thread while physics goes on. The ray
//! queries on it live with the camera (`crate::camera::trace`).

use glam::{Affine3A, Vec3, Vec3A};
use rapier3d::prelude::*;

use super::environment::{Tag, tag};

/// Primitive shapes, in their local frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shape {
    /// Half extents.
    Cuboid(Vec3A),
    /// Along local y: radius, half height.
    Cylinder { radius: f32, half_height: f32 },
    /// Segment a–b, radius.
    Capsule { a: Vec3A, b: Vec3A, radius: f32 },
}

/// One primitive of the snapshot.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Primitive {
    pub shape: Shape,
    pub to_world: Affine3A,
    pub to_local: Affine3A,
    pub centre: Vec3A,
    pub radius2: f32,
    pub tag: Tag,
}

/// The scene's geometry at one instant.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    pub(crate) primitives: Vec<Primitive>,
    /// Per scene object: linear colour and texture.
    pub(crate) appearance: Vec<(Vec3, crate::scene::Texture)>,
}

impl Snapshot {
    /// Captures every collider of `world` whose shape is a cuboid, cylinder or capsule.
    pub(crate) fn capture(
        world: &PhysicsWorld,
        appearance: Vec<(Vec3, crate::scene::Texture)>,
    ) -> Self {
        let mut primitives = Vec::with_capacity(world.colliders.len());
        for (_, c) in world.colliders.iter() {
            if !c.is_enabled() {
                continue;
            }
            let s = c.shape();
            let shape = if let Some(b) = s.as_cuboid() {
                Shape::Cuboid(b.half_extents.into())
            } else if let Some(cy) = s.as_cylinder() {
                Shape::Cylinder {
                    radius: cy.radius,
                    half_height: cy.half_height,
                }
            } else if let Some(cap) = s.as_capsule() {
                Shape::Capsule {
                    a: cap.segment.a.into(),
                    b: cap.segment.b.into(),
                    radius: cap.radius,
                }
            } else {
                continue;
            };
            let pose = c.position();
            let to_world = Affine3A::from_rotation_translation(pose.rotation, pose.translation);
            let (centre, radius) = match shape {
                Shape::Cuboid(h) => (Vec3A::ZERO, h.length()),
                Shape::Cylinder {
                    radius,
                    half_height,
                } => (
                    Vec3A::ZERO,
                    (radius * radius + half_height * half_height).sqrt(),
                ),
                Shape::Capsule { a, b, radius } => ((a + b) * 0.5, (b - a).length() * 0.5 + radius),
            };
            primitives.push(Primitive {
                shape,
                to_world,
                to_local: to_world.inverse(),
                centre: to_world.transform_point3a(centre),
                radius2: radius * radius,
                tag: tag(c.user_data),
            });
        }
        Self {
            primitives,
            appearance,
        }
    }
}
