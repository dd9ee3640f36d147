//! The law the tubes' rolling resistance (`roll.rs`) and the pads' torsional
//! friction (`twist.rs`) share: each step, the torque about an axis that
//! would stop a body's spin about it within the step, starting from a share
//! of the torque the last step applied and clamped to what friction can give.
//!
//! Rapier's contacts resist sliding only, so both are applied as impulses
//! beside the solver. The memory of the last step's torque is what lets a
//! body rest under a steady load (a tube on a slope, an object held off its
//! middle) instead of creeping by one step's worth of spin each step; the
//! share kept is below one because all of it makes the torque an integrator
//! of the spin left over, a loop whose poles lie on the unit circle
//! (each file says what its share is and why).

use rapier3d::prelude::RigidBodyHandle;

/// The torque (N·m) that stops a `spin` (rad/s) about an axis within one
/// step `dt` (s) against an inverse inertia `inv_inertia` (1/(kg·m²)) about
/// it, starting from `retained` of the last step's torque `before`, and
/// clamped to ±`limit`. Zero when `limit` is not a finite non-negative
/// torque: no friction, no torque.
pub(super) fn resisting(
    before: f32,
    retained: f32,
    spin: f32,
    inv_inertia: f32,
    dt: f32,
    limit: f32,
) -> f32 {
    if !(limit.is_finite() && limit >= 0.0) {
        return 0.0;
    }
    (retained * before - spin / (inv_inertia * dt)).clamp(-limit, limit)
}

/// The torques applied to each body in the last step, and this step's as
/// they are applied (swapped at the step's end; both kept to reuse their
/// allocations, since this runs every simulated millisecond).
#[derive(Debug)]
pub(super) struct Memory<T> {
    last: Vec<(RigidBodyHandle, T)>,
    applied: Vec<(RigidBodyHandle, T)>,
}

impl<T> Default for Memory<T> {
    fn default() -> Self {
        Self {
            last: Vec::new(),
            applied: Vec::new(),
        }
    }
}

impl<T: Copy> Memory<T> {
    /// The torque `body` was given in the last step, `None` if none.
    pub(super) fn last(&self, body: RigidBodyHandle) -> Option<T> {
        self.last
            .iter()
            .find(|(b, _)| *b == body)
            .map(|&(_, tau)| tau)
    }

    /// Starts a step: nothing applied yet.
    pub(super) fn begin(&mut self) {
        self.applied.clear();
    }

    /// Records the torque given to `body` in this step.
    pub(super) fn record(&mut self, body: RigidBodyHandle, torque: T) {
        self.applied.push((body, torque));
    }

    /// Ends a step: what it applied becomes the last step's.
    pub(super) fn end(&mut self) {
        core::mem::swap(&mut self.last, &mut self.applied);
    }

    /// Sets the last step's torques, for a test to start from a given state.
    #[cfg(test)]
    pub(super) fn set_last(&mut self, last: Vec<(RigidBodyHandle, T)>) {
        self.last = last;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_torque_stops_the_spin_within_a_step_when_friction_allows() {
        // 2 rad/s against an inverse inertia of 1000 in 1 ms: 2 N·m stops it.
        let tau = resisting(0.0, 0.5, 2.0, 1000.0, 1e-3, 10.0);
        assert!((tau + 2.0).abs() < 1e-5, "{tau}");
        // Past friction's limit the torque is the limit.
        assert_eq!(resisting(0.0, 0.5, 2.0, 1000.0, 1e-3, 0.5), -0.5);
        // With no spin left, the retained share of the last torque.
        assert_eq!(resisting(1.0, 0.5, 0.0, 1000.0, 1e-3, 10.0), 0.5);
    }

    #[test]
    fn no_friction_gives_no_torque_and_never_panics() {
        for limit in [f32::NAN, f32::INFINITY, -1.0] {
            assert_eq!(
                resisting(1.0, 0.5, 2.0, 1000.0, 1e-3, limit),
                0.0,
                "{limit}"
            );
        }
    }

    #[test]
    fn the_memory_gives_back_the_last_steps_torques_only() {
        let mut bodies = rapier3d::prelude::RigidBodySet::new();
        let a = bodies.insert(rapier3d::prelude::RigidBodyBuilder::dynamic());
        let b = bodies.insert(rapier3d::prelude::RigidBodyBuilder::dynamic());
        let mut m = Memory::<f32>::default();
        m.begin();
        m.record(a, 1.5);
        assert_eq!(m.last(a), None, "this step's torque is not the last step's");
        m.end();
        assert_eq!((m.last(a), m.last(b)), (Some(1.5), None));
        m.begin();
        m.record(b, -2.0);
        m.end();
        assert_eq!((m.last(a), m.last(b)), (None, Some(-2.0)));
    }
}
