//! Recovery: after a motion a guard stopped, open the hand, go straight up and
//! back to the observation pose, moving joints off their limits if the way
//! back is refused too.

use duqim_shared::msg::GripperAction;
use duqim_shared::panda::Joints;
use duqim_shared::panda::limits::GRIPPER_MAX_WIDTH;

use super::EPS;
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::workcell::{Poses, solve_tcp};

/// After a failed motion: open the hand and go back to the observation pose.
pub fn recover(robot: &mut Robot, poses: &Poses, speed: f64, cause: &PlannerError) -> Result<()> {
    robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    // Straight up first, out of whatever stopped the arm.
    let q = robot.state()?.q;
    let mut up = duqim_shared::panda::tcp_pose(&q);
    up.translation.z += 0.10;
    if let Ok(q_up) = solve_tcp(&up, &q) {
        let _ = robot.move_to(&q_up, 0.2);
    }
    // A guard that stopped the arm near a joint limit may stop the way back
    // too: then move the joints away from their limits and try again.
    let mut failure = None;
    for _ in 0..3 {
        match robot.move_to(&poses.observe, speed) {
            Ok(_) => return Ok(()),
            Err(PlannerError::Interrupted) => return Err(PlannerError::Interrupted),
            Err(e) => {
                tracing::warn!(
                    "return to observe failed ({e}); moving the joints away from their limits"
                );
                let q = robot.state()?.q;
                if let Err(PlannerError::Interrupted) =
                    robot.move_to(&away_from_limits(&q, RECOVERY_MARGIN), 0.2)
                {
                    return Err(PlannerError::Interrupted);
                }
                failure = Some(e);
            }
        }
    }
    Err(PlannerError::Unreachable(format!(
        "cannot return to observe after \"{cause}\": {}",
        failure.map_or_else(String::new, |e| e.to_string())
    )))
}

/// How far inside its limits a recovery puts a joint that stopped near one (rad).
const RECOVERY_MARGIN: f64 = 0.1;

/// `q` with every joint closer than `margin` to a position limit moved to
/// `margin` inside it; the others as they are.
fn away_from_limits(q: &Joints, margin: f64) -> Joints {
    let mut out = *q;
    for (i, v) in out.iter_mut().enumerate() {
        let (lo, hi) = (
            duqim_shared::panda::limits::Q_MIN[i],
            duqim_shared::panda::limits::Q_MAX[i],
        );
        *v = v.clamp(lo + margin, hi - margin);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovery_moves_only_the_joints_near_a_limit_inside_it() {
        use duqim_shared::panda::limits::{Q_MAX, Q_MIN};
        let mut q = duqim_shared::panda::READY;
        q[3] = Q_MAX[3] - 0.001;
        q[5] = Q_MIN[5] - 0.01; // stopped just past a limit
        let r = away_from_limits(&q, RECOVERY_MARGIN);
        assert!((r[3] - (Q_MAX[3] - RECOVERY_MARGIN)).abs() < 1e-12);
        assert!((r[5] - (Q_MIN[5] + RECOVERY_MARGIN)).abs() < 1e-12);
        for i in [0, 1, 2, 4, 6] {
            assert_eq!(r[i], q[i], "joint {i} moved");
        }
    }
}
