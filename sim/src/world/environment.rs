//! The fixed environment: table, bin and drop-off box.

use rapier3d::prelude::*;

use crate::scene::BinGeometry;

/// Collider `user_data` at and above this marks environment parts; objects
/// use `index + 1`, so 0 is never a valid tag.
pub(crate) const ENVIRONMENT: u128 = 1 << 64;
/// `user_data` of the table.
pub(crate) const TABLE: u128 = ENVIRONMENT;
/// `user_data` of the bin's floor and walls.
pub(crate) const BIN_PART: u128 = ENVIRONMENT + 1;
/// `user_data` of the drop-off box.
pub(crate) const DROP_OFF_PART: u128 = ENVIRONMENT + 2;

/// What a collider is, from its `user_data`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Tag {
    /// Scene object `i`.
    Object(usize),
    /// The table.
    Table,
    /// The bin or the drop-off box.
    Container,
    /// Untagged (the robot).
    Other,
}

/// Decodes a collider's `user_data`.
pub(crate) fn tag(user_data: u128) -> Tag {
    match user_data {
        0 => Tag::Other,
        TABLE => Tag::Table,
        BIN_PART | DROP_OFF_PART => Tag::Container,
        d if d < ENVIRONMENT => Tag::Object((d - 1) as usize),
        _ => Tag::Other,
    }
}

/// Half sizes of the table top, centred under the bin; its top face is z = 0.
const TABLE_HALF: Vector = Vector::new(0.6, 0.8, 0.02);

/// Adds the table, the bin and the drop-off box as fixed colliders.
pub(crate) fn build(world: &mut PhysicsWorld, bin: &BinGeometry, drop_off: &BinGeometry) {
    let table = world.insert_body(RigidBodyBuilder::fixed());
    let top = ColliderBuilder::cuboid(TABLE_HALF.x, TABLE_HALF.y, TABLE_HALF.z)
        .translation(Vector::new(0.4, 0.0, -TABLE_HALF.z))
        .friction(0.7)
        .user_data(TABLE);
    world.insert_collider(top, Some(table));
    container(world, bin, table, BIN_PART);
    container(world, drop_off, table, DROP_OFF_PART);
}

/// A floor slab and four walls; the inner floor's top face is at `g.centre.z`.
fn container(world: &mut PhysicsWorld, g: &BinGeometry, parent: RigidBodyHandle, tag: u128) {
    let t = g.thickness * 0.5;
    let (hx, hy) = (g.half_inner[0], g.half_inner[1]);
    let h = g.wall_height * 0.5;
    let c = g.centre;
    let parts = [
        // Floor.
        (
            Vector::new(hx + 2.0 * t, hy + 2.0 * t, t),
            Vector::new(c.x, c.y, c.z - t),
        ),
        // Walls at ±x and ±y.
        (
            Vector::new(t, hy + 2.0 * t, h),
            Vector::new(c.x - hx - t, c.y, c.z + h),
        ),
        (
            Vector::new(t, hy + 2.0 * t, h),
            Vector::new(c.x + hx + t, c.y, c.z + h),
        ),
        (
            Vector::new(hx, t, h),
            Vector::new(c.x, c.y - hy - t, c.z + h),
        ),
        (
            Vector::new(hx, t, h),
            Vector::new(c.x, c.y + hy + t, c.z + h),
        ),
    ];
    for (half, at) in parts {
        let collider = ColliderBuilder::cuboid(half.x, half.y, half.z)
            .translation(at)
            .friction(0.6)
            .user_data(tag);
        world.insert_collider(collider, Some(parent));
    }
}
