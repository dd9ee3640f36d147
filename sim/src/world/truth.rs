//! Ground truth from the physics: who rests directly on whom.

use duqim_shared::MAX_OBJECTS;
use rapier3d::prelude::*;

use super::environment::{Tag, tag};

/// A contact supports when its normal is within 60° of vertical (cos 60° = 0.5):
/// steep enough that the lower object carries the upper one's weight.
pub const SUPPORT_NORMAL_MIN_Z: f32 = 0.5;

/// `g[i][j] = 1` iff object `i` rests directly on object `j`, from the active
/// contacts between object colliders.
pub(crate) fn support_graph(world: &PhysicsWorld) -> [[u8; MAX_OBJECTS]; MAX_OBJECTS] {
    let mut g = [[0u8; MAX_OBJECTS]; MAX_OBJECTS];
    let index = |h: ColliderHandle| match tag(world.colliders.get(h)?.user_data) {
        Tag::Object(i) if i < MAX_OBJECTS => Some(i),
        _ => None,
    };
    for pair in world.narrow_phase.contact_pairs() {
        let (Some(a), Some(b)) = (index(pair.collider1), index(pair.collider2)) else {
            continue;
        };
        if !pair.has_any_active_contact() {
            continue;
        }
        for m in pair.manifolds() {
            if m.points.is_empty() {
                continue;
            }
            // The normal points from collider 1 towards collider 2.
            let nz = m.data.normal.z;
            if nz >= SUPPORT_NORMAL_MIN_Z {
                g[b][a] = 1;
            } else if nz <= -SUPPORT_NORMAL_MIN_Z {
                g[a][b] = 1;
            }
        }
    }
    g
}
