//! What the arm does in an episode, one skill per file: [`grasp`] (pick and
//! set down in the drop-off box), [`push`] (slide an object off a wall) and
//! [`recover`] (back to the observation pose after a failed motion). Each
//! takes the robot and the cell and returns what it saw; the episode loop in
//! [`crate::episode`] decides which to run.

use duqim_shared::panda::Joints;
use glam::DVec3;

use crate::error::{PlannerError, Result};
use crate::workcell::{solve_tcp, top_down};

pub mod grasp;
pub mod push;
pub mod recover;

pub use grasp::{GraspOutcome, GraspPhase, GraspWatch, execute_grasp};
pub use push::{MAX_PUSHES, PUSH_DISTANCE, Push, before_weak_grasp, execute_push, push_target};
pub use recover::recover;

/// Finger tolerances of plain moves (unused by the hand for `Move`).
pub(crate) const EPS: (f64, f64) = (0.005, 0.005);

/// Names the grasp phase in a motion error.
pub(crate) fn phase(name: &'static str) -> impl Fn(PlannerError) -> PlannerError {
    move |e| match e {
        PlannerError::Motion {
            id,
            reason,
            contact,
        } => PlannerError::Motion {
            id,
            reason: format!("{name}: {reason}"),
            contact,
        },
        other => other,
    }
}

/// Distance between the waypoints of a straight TCP path (m).
pub(crate) const STRAIGHT_STEP: f64 = 0.02;

/// Joint targets along the straight line from `from` to `to` with the hand
/// pointing down and closing along `closing`, one at most `step` apart, each
/// seeded by the previous. A single joint-space move between poses 12 cm
/// apart bows sideways by over a centimetre: enough for a pad to land on the
/// object's edge on the way down, to drag a grasped object along its
/// neighbours on the way up, or to lose the object being pushed.
pub(crate) fn straight_path(
    from: DVec3,
    to: DVec3,
    closing: DVec3,
    step: f64,
    seed: &Joints,
) -> Result<Vec<Joints>> {
    let n = (from.distance(to) / step).ceil().max(1.0) as usize;
    let mut q = *seed;
    let mut path = Vec::with_capacity(n);
    for k in 1..=n {
        q = solve_tcp(&top_down(from.lerp(to, k as f64 / n as f64), closing), &q)?;
        path.push(q);
    }
    Ok(path)
}
