//! The last step's contacts as the solver left them. The tubes' rolling
//! resistance (`roll.rs`) and the pads' torsional friction (`twist.rs`) both
//! limit a torque by the normal force the contact solver found, so both read
//! the pairs and their impulses here, the same way.

use rapier3d::prelude::*;

/// A pair of colliders that touched in the last step, seen from one of them.
pub(super) struct Touching<'a> {
    pub(super) pair: &'a ContactPair,
    /// The collider on the other side.
    pub(super) other: ColliderHandle,
    /// Whether the collider it is seen from is the pair's first: manifold
    /// normals point from the first collider towards the second.
    pub(super) first: bool,
}

impl Touching<'_> {
    /// The pair's total normal impulse of the last step (N·s).
    pub(super) fn impulse(&self) -> f32 {
        self.pair.manifolds().iter().map(normal_impulse).sum()
    }
}

/// The pairs with `collider` that had an active contact in the last step.
pub(super) fn touching(
    narrow: &NarrowPhase,
    collider: ColliderHandle,
) -> impl Iterator<Item = Touching<'_>> {
    narrow
        .contact_pairs_with(collider)
        .filter(|pair| pair.has_any_active_contact())
        .map(move |pair| {
            let first = pair.collider1 == collider;
            let other = if first {
                pair.collider2
            } else {
                pair.collider1
            };
            Touching { pair, other, first }
        })
}

/// One manifold's normal impulse of the last step (N·s).
pub(super) fn normal_impulse(m: &ContactManifold) -> f32 {
    m.points.iter().map(|p| p.data.impulse).sum()
}
