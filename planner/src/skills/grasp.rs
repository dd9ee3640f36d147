//! Pick: open, straight down, close, straight up, carry to the drop-off box
//! and set down in a free slot; the gripper's width after the lift says
//! whether anything was held.

use duqim_shared::msg::{GraspCandidate, GripperAction, JointState};
use duqim_shared::panda::limits::{
    FINGERTIP_BELOW_TCP, GRIPPER_MAX_FORCE, GRIPPER_MAX_WIDTH, opening,
};
use glam::{DVec2, DVec3};

use super::{EPS, STRAIGHT_STEP, phase, straight_path};
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::workcell::{Poses, Workcell, solve_tcp, top_down};

/// How a grasp went, as the planner sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum GraspOutcome {
    /// Something was held after the lift and released over the drop-off box.
    Held,
    /// The fingers closed on nothing (or it slipped during the lift).
    Empty,
    /// The fingers were stopped this far (m) above the grasp height; not closed.
    Blocked(f64),
    /// Not executed: unreachable, or too close to a wall.
    Skipped(String),
}

/// Where a grasp has got to; told to whoever labels the attempts afterwards
/// (the scorer), with the robot's state there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspPhase {
    /// Something stopped the fingers above the grasp height on the way down
    /// (the grasp ends [`GraspOutcome::Blocked`]).
    Stopped,
    /// The fingers closed and squeezed, before the lift.
    Closed,
    /// Lifted above the bin.
    Lifted,
    /// Carried to the drop-off pose, before setting down.
    AtDropOff,
}

/// Listens to a grasp's phases. It only listens: nothing it is told comes
/// back into the grasp, so a labeller that reads ground truth cannot steer it.
pub trait GraspWatch {
    /// The grasp reached `phase` with the robot (and its hand) in `state`.
    fn reached(&mut self, phase: GraspPhase, state: &JointState) -> Result<()>;
}

/// A watch that hears nothing.
impl GraspWatch for () {
    fn reached(&mut self, _: GraspPhase, _: &JointState) -> Result<()> {
        Ok(())
    }
}

/// Where the `k`-th delivered object is set down, relative to the drop-off
/// box's centre: a 3 × 3 grid over the box, each next spot far from the
/// last, so that a pile's objects lie side by side rather than heap (on a
/// heap a set-down touches early and the object, let go above the walls,
/// rolls out). In x at most 6 cm off-centre: the drop pose closes the
/// fingers along y, so a long object, held across its narrow side, lies
/// along x and, held near one end, reaches 10 cm or more from the fingers.
/// In y at most 7 cm: the hand's 20 cm housing stays inside the walls
/// however low the set-down goes.
pub const DROP_SLOTS: [(f64, f64); 9] = [
    (-0.06, -0.07),
    (0.06, 0.07),
    (0.06, -0.07),
    (-0.06, 0.07),
    (0.0, -0.07),
    (0.0, 0.07),
    (-0.06, 0.0),
    (0.06, 0.0),
    (0.0, 0.0),
];

/// The Franka Hand's grasp force (N), within the 70 N it holds continuously
/// (`GRIPPER_MAX_FORCE`). 60 N did not hold better: on dev seeds more grasps
/// slipped in the lift (`results/grasp_changes.md`, "grasp force").
pub const GRASP_FORCE: f64 = 40.0;
const _: () = assert!(GRASP_FORCE > 0.0 && GRASP_FORCE <= GRIPPER_MAX_FORCE);

/// Picks `g` and sets it down in slot `slot` of the drop-off box; returns
/// with the hand open above the bin. `watch` hears each phase reached.
pub fn execute_grasp(
    robot: &mut Robot,
    cell: &Workcell,
    poses: &Poses,
    g: &GraspCandidate,
    speed: f64,
    slot: usize,
    watch: &mut dyn GraspWatch,
) -> Result<GraspOutcome> {
    let pose = g.pose.to_affine();
    let closing = pose.matrix3.y_axis;
    let at = pose.translation;
    let open = opening(f64::from(g.width));
    let closing_xy = DVec2::new(closing.x, closing.y);
    // Fingertips at least 2 mm above the bin floor.
    let grasp_z = at.z.max(cell.bin.centre.z + FINGERTIP_BELOW_TCP + 0.002);
    if !cell.bin.pads_clear(
        at.truncate(),
        closing_xy,
        open,
        grasp_z - FINGERTIP_BELOW_TCP,
    ) {
        return Ok(GraspOutcome::Skipped("fingers would hit a bin wall".into()));
    }
    let pre_z = (grasp_z + 0.12).max(cell.bin.rim_z() + 0.06);
    let lift_z = cell.bin.rim_z() + 0.15;
    let seed = robot.state()?.q;
    let plan = (|| -> Result<_> {
        let q_pre = solve_tcp(&top_down(DVec3::new(at.x, at.y, pre_z), closing), &seed)?;
        let above = |z: f64| DVec3::new(at.x, at.y, z);
        let down = straight_path(above(pre_z), above(grasp_z), closing, STRAIGHT_STEP, &q_pre)?;
        let up = straight_path(
            above(grasp_z),
            above(lift_z),
            closing,
            STRAIGHT_STEP,
            &down[down.len() - 1],
        )?;
        Ok((q_pre, down, up))
    })();
    let (q_pre, down, up) = match plan {
        Ok(p) => p,
        Err(PlannerError::Unreachable(why)) => return Ok(GraspOutcome::Skipped(why)),
        Err(e) => return Err(e),
    };
    robot.hand(GripperAction::Move, open, 0.0, EPS)?;
    robot.move_to(&q_pre, speed).map_err(phase("pre-grasp"))?;
    for (k, q) in down.iter().enumerate() {
        let reached = robot.move_to(q, 0.2).map_err(phase("approach"))?;
        let want = duqim_shared::panda::tcp_pose(q).translation.z;
        let tcp_z = duqim_shared::panda::tcp_pose(&reached.q).translation.z;
        if tcp_z > want + 0.015 {
            // Something stopped the fingers above the grasp height: do not
            // close on it, and do not open wider against it either; straight
            // back up the way down.
            watch.reached(GraspPhase::Stopped, &reached)?;
            for q in down[..k].iter().rev() {
                robot.move_to(q, 0.2).map_err(phase("retreat"))?;
            }
            robot.move_to(&q_pre, 0.2).map_err(phase("retreat"))?;
            robot
                .move_to(&poses.observe, speed)
                .map_err(phase("return"))?;
            return Ok(GraspOutcome::Blocked(tcp_z - grasp_z));
        }
    }
    // "Grasped" anywhere between closed and nearly the opening: the measured
    // width is only an estimate; an empty hand is caught by the width check.
    let target = (f64::from(g.width) - 0.012).max(0.0);
    robot.hand(
        GripperAction::Grasp,
        target,
        GRASP_FORCE,
        (target, (open - target - 0.003).max(0.0)),
    )?;
    // Let the squeeze build up before lifting.
    let closed = robot.pause(150_000_000)?;
    watch.reached(GraspPhase::Closed, &closed)?;
    for q in &up {
        robot.move_to(q, 0.3).map_err(phase("lift"))?;
    }
    let after = robot.pause(200_000_000)?;
    watch.reached(GraspPhase::Lifted, &after)?;
    let held = after.gripper_grasped != 0 && after.gripper_width > 0.004;
    let tcp = duqim_shared::panda::tcp_pose(&closed.q).translation;
    tracing::info!(
        "closed at TCP ({:.3}, {:.3}, {:.3}) (target z {grasp_z:.3}): width {:.4} grasped {}; after lift width {:.4} grasped {}",
        tcp.x,
        tcp.y,
        tcp.z,
        closed.gripper_width,
        closed.gripper_grasped,
        after.gripper_width,
        after.gripper_grasped
    );
    if held {
        // Gently: a swing turns a long object in the fingers.
        let carried = robot
            .move_to(&poses.drop, speed.min(0.4))
            .map_err(phase("carry"))?;
        watch.reached(GraspPhase::AtDropOff, &carried)?;
        // Set it down: the object reaches at most `standoff` below the TCP, so
        // this leaves it at most 1.2 cm above the drop-off floor (a fall of
        // 0.49 m/s; fragile objects break above 0.6).
        let high = duqim_shared::panda::tcp_pose(&poses.drop);
        let floor = cell.drop_off.centre.z;
        let low_z = (floor + f64::from(g.standoff) + 0.012).min(high.translation.z);
        let (dx, dy) = DROP_SLOTS[slot % DROP_SLOTS.len()];
        let mut low = high;
        low.translation += DVec3::new(dx, dy, 0.0);
        low.translation.z = low_z;
        let q_low = solve_tcp(&low, &poses.drop).ok();
        tracing::debug!(
            "set down: standoff {:.3}, TCP from z {:.3} to {low_z:.3} (reachable: {})",
            g.standoff,
            high.translation.z,
            q_low.is_some()
        );
        if let Some(q) = &q_low {
            // Slowly: a tilted object may reach lower than `standoff` and touch
            // down early; the controller's tracking guard then stops the arm,
            // which is as good as arriving.
            match robot.move_to(q, 0.1) {
                Err(PlannerError::Interrupted) => return Err(PlannerError::Interrupted),
                Err(e) => {
                    let z = duqim_shared::panda::tcp_pose(&robot.state()?.q)
                        .translation
                        .z;
                    tracing::warn!(
                        "set down stopped early, {:.1} cm above its end: {e}",
                        100.0 * (z - low_z)
                    );
                }
                Ok(_) => lower_until_touch(robot, &low, q, floor)?,
            }
        }
        robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
        let released = robot.pause(300_000_000)?;
        if q_low.is_some() {
            // Straight up out of the box first: a joint-space move back to
            // the drop pose, up to 8 cm aside, swept the open fingers through
            // the object just let go (a cup knocked over at 0.4 m/s broke).
            let from = duqim_shared::panda::tcp_pose(&released.q).translation;
            let up = straight_path(
                from,
                DVec3::new(from.x, from.y, high.translation.z),
                high.matrix3.y_axis,
                LEAVE_STEP,
                &released.q,
            );
            // Where no straight way up solves, the joint-space move alone, as before.
            for q in up.iter().flatten() {
                robot.move_to(q, speed.min(0.4)).map_err(phase("leave"))?;
            }
            robot.move_to(&poses.drop, speed).map_err(phase("leave"))?;
        }
    } else {
        robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    }
    robot
        .move_to(&poses.observe, speed)
        .map_err(phase("return"))?;
    Ok(if held {
        GraspOutcome::Held
    } else {
        GraspOutcome::Empty
    })
}
/// Waypoints of the straight way up from a set-down (m): vertical moves
/// bow less than the sideways ones [`STRAIGHT_STEP`] is for, and the open
/// fingers clear an object let go by 2 cm or more.
const LEAVE_STEP: f64 = 0.05;
/// Steps of the set-down's guarded descent below its planned end (m).
const TOUCH_STEP: f64 = 0.005;
/// How much higher than commanded (m) the hand must stand, beyond what it
/// stood at the planned end, for the object to be on something.
const TOUCH_LAG: f64 = 0.002;

/// Lowers the hand from `at` (reached, joints `q`) in [`TOUCH_STEP`]s until
/// the held object stands on something, at most until the fingertips are
/// 5 mm above the drop-off floor `floor`.
///
/// The planned end trusts `standoff`, the reach of the object below the TCP
/// as the pads saw its surroundings; an object standing on a support hidden
/// under it reaches less (a cup on the end of a package, both pads over the
/// bin floor: it reached 3.7 cm, not 8.3, and fell 5.8 cm and broke). The
/// arm is stiff but not rigid: standing on something, it stops short of
/// where it is sent, and the held weight no longer pulls it down; that
/// shows as the TCP higher than commanded. Only the robot's own joint
/// readings decide.
fn lower_until_touch(
    robot: &mut Robot,
    at: &glam::DAffine3,
    q: &duqim_shared::panda::Joints,
    floor: f64,
) -> Result<()> {
    let lag = |s: &JointState, z: f64| duqim_shared::panda::tcp_pose(&s.q).translation.z - z;
    let start = robot.pause(50_000_000)?;
    let lag0 = lag(&start, at.translation.z);
    // Higher than commanded already: it touched down on the way (it reaches
    // further than `standoff`), and the tracking guard did not trip.
    let deepest = if lag0 > TOUCH_LAG {
        f64::INFINITY
    } else {
        floor + FINGERTIP_BELOW_TCP + 0.005
    };
    let (mut target, mut seed) = (*at, *q);
    let (mut steps, mut lifted) = (0, 0.0);
    while target.translation.z - TOUCH_STEP >= deepest {
        target.translation.z -= TOUCH_STEP;
        let Ok(next) = solve_tcp(&target, &seed) else {
            break;
        };
        match robot.move_to(&next, 0.3) {
            Err(PlannerError::Interrupted) => return Err(PlannerError::Interrupted),
            // The tracking guard: pressed on something.
            Err(_) => break,
            Ok(_) => {}
        }
        steps += 1;
        let s = robot.pause(50_000_000)?;
        lifted = lag(&s, target.translation.z) - lag0;
        if lifted > TOUCH_LAG {
            break;
        }
        seed = next;
    }
    tracing::debug!(
        "set down: {steps} step(s) of {:.0} mm further, TCP at z {:.3}, {:.1} mm above it ({:.1} mm at the planned end)",
        1000.0 * TOUCH_STEP,
        target.translation.z,
        1000.0 * lifted,
        1000.0 * lag0
    );
    Ok(())
}
