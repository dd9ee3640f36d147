//! Push: slide an object that has no grasp away from the wall it lies against,
//! or, with none near a wall, away from the neighbour it lies against.

use duqim_shared::msg::GripperAction;
use duqim_shared::panda::Joints;
use duqim_shared::panda::limits::{
    FINGERTIP_BELOW_TCP, GRIPPER_MAX_WIDTH, HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_WIDTH,
};
use glam::DVec3;

use super::{EPS, STRAIGHT_STEP, phase, straight_path};
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::workcell::{Poses, Workcell, solve_tcp, top_down};

/// Objects whose centre is this close to a wall (m) and that have no grasp
/// are slid away from it.
const PUSH_NEAR_WALL: f64 = 0.08;
/// Objects whose centres are this close (m, horizontally) at about the same
/// height, with no grasp, are slid apart: two long supports side by side,
/// 1–3 cm apart, leave no room for a finger between them and are too long to
/// grasp along.
const PUSH_NEAR_NEIGHBOUR: f64 = 0.09;
/// Centres further apart in height than this (m) are a stack or a tall
/// object beside a low one, not two objects side by side: a top is not slid
/// off its support.
const NEIGHBOUR_MAX_DZ: f64 = 0.02;
/// How far (mm) the push's start may move off the wall to clear it.
const MAX_START_SHIFT_MM: u32 = 20;
/// How far a push slides an object (m).
pub const PUSH_DISTANCE: f64 = 0.07;
/// Pushes per episode at most.
pub const MAX_PUSHES: usize = 12;
/// Detections whose top is lower than this above the bin floor (m) are the
/// floor itself (Adj-Net's false detections in an emptied bin): nothing to push.
const PUSH_MIN_HEIGHT: f64 = 0.008;

/// A push chosen by [`push_target`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// The object's index among the positions given (the detection's index).
    pub index: usize,
    /// The object's top (m, base frame).
    pub top: DVec3,
    /// The horizontal unit direction to slide it along.
    pub away: DVec3,
}

/// The object to slide and the way to slide it: of the detected objects near
/// a wall, the one nearest, away from every wall within [`PUSH_NEAR_WALL`];
/// with none near a wall, of the objects beside another (see
/// [`PUSH_NEAR_NEIGHBOUR`]), the one nearest its neighbour, away from it,
/// where the slide ends inside the bin. Objects already pushed twice from
/// about here, and detections no higher than the floor, are left alone.
pub fn push_target(
    positions: &[Option<DVec3>],
    bin: &duqim_shared::workcell::Container,
    pushed: &[DVec3],
) -> Option<Push> {
    let objects = objects(positions, bin);
    let mut best: Option<(f64, Push)> = None;
    for &(index, p) in &objects {
        let Some((gap, away)) = off_the_wall(p, bin) else {
            continue;
        };
        if !pushed_twice(p, pushed) {
            keep_nearer(
                &mut best,
                gap,
                Push {
                    index,
                    top: p,
                    away,
                },
            );
        }
    }
    best.map(|(_, push)| push)
        .or_else(|| apart(&objects, bin, pushed))
}

/// The push that comes before a weak grasp: the object `index` (of
/// `positions`), slid away from the walls within [`PUSH_NEAR_WALL`] when its
/// best grasp's `quality` is below `below`, its top no higher than the rim,
/// and it was not pushed twice from about there already. By a wall the
/// grasps left are the ones that close along it or catch an edge, and on the
/// dev seeds those below quality 0.2 failed more often than not
/// (`results/grasp_changes.md`, "a push before a weak grasp"); a slide into
/// the open could offer the grasps across it again. A top above the rim is a tall object or a stack:
/// pressed at its top it topples (a bottle standing on a package fell off
/// it) instead of sliding.
pub fn before_weak_grasp(
    index: usize,
    quality: f32,
    below: f32,
    positions: &[Option<DVec3>],
    bin: &duqim_shared::workcell::Container,
    pushed: &[DVec3],
) -> Option<Push> {
    if quality >= below {
        return None;
    }
    let &(index, p) = objects(positions, bin).iter().find(|(i, _)| *i == index)?;
    if p.z > bin.rim_z() {
        return None;
    }
    let (_, away) = off_the_wall(p, bin)?;
    (!pushed_twice(p, pushed)).then_some(Push {
        index,
        top: p,
        away,
    })
}

/// For an object at `p` within [`PUSH_NEAR_WALL`] of a wall: the gap to the
/// nearest wall and the unit direction away from every near one.
fn off_the_wall(p: DVec3, bin: &duqim_shared::workcell::Container) -> Option<(f64, DVec3)> {
    let d = p.truncate() - bin.centre.truncate();
    let gaps = [
        (bin.half_inner[0] - d.x, DVec3::NEG_X),
        (bin.half_inner[0] + d.x, DVec3::X),
        (bin.half_inner[1] - d.y, DVec3::NEG_Y),
        (bin.half_inner[1] + d.y, DVec3::Y),
    ];
    let near = gaps.iter().filter(|(g, _)| *g < PUSH_NEAR_WALL);
    let away = near.clone().fold(DVec3::ZERO, |a, (_, n)| a + *n);
    let gap = near.map(|(g, _)| *g).fold(f64::MAX, f64::min);
    away.try_normalize().map(|away| (gap, away))
}

/// Keeps `push` if its gap (to a wall or a neighbour) is the smallest so far.
fn keep_nearer(best: &mut Option<(f64, Push)>, gap: f64, push: Push) {
    if best.is_none_or(|(g, _)| gap < g) {
        *best = Some((gap, push));
    }
}

/// The detections a push may move, with their indices: inside the bin and
/// higher than its floor.
fn objects(
    positions: &[Option<DVec3>],
    bin: &duqim_shared::workcell::Container,
) -> Vec<(usize, DVec3)> {
    positions
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .filter(|(_, p)| bin.contains_xy(*p, 0.0) && p.z >= bin.centre.z + PUSH_MIN_HEIGHT)
        .collect()
}

/// Whether an object at `p` was pushed twice from about there already.
fn pushed_twice(p: DVec3, pushed: &[DVec3]) -> bool {
    pushed
        .iter()
        .filter(|q| (q.truncate() - p.truncate()).length() < 0.02)
        .count()
        >= 2
}

/// Of the `objects` side by side, the one nearest its neighbour and the way
/// away from that neighbour, if the slide ends inside the bin.
fn apart(
    objects: &[(usize, DVec3)],
    bin: &duqim_shared::workcell::Container,
    pushed: &[DVec3],
) -> Option<Push> {
    let mut best: Option<(f64, Push)> = None;
    for (i, &(index, p)) in objects.iter().enumerate() {
        if pushed_twice(p, pushed) {
            continue;
        }
        for (j, &(_, q)) in objects.iter().enumerate() {
            let d = (p - q).truncate();
            let gap = d.length();
            if i == j || gap >= PUSH_NEAR_NEIGHBOUR || (p.z - q.z).abs() > NEIGHBOUR_MAX_DZ {
                continue;
            }
            let Some(away) = d.try_normalize() else {
                continue;
            };
            let away = away.extend(0.0);
            if bin.contains_xy(p + away * PUSH_DISTANCE, 0.03) {
                keep_nearer(
                    &mut best,
                    gap,
                    Push {
                        index,
                        top: p,
                        away,
                    },
                );
            }
        }
    }
    best.map(|(_, push)| push)
}

/// Slides the object whose top is at `p` by [`PUSH_DISTANCE`] along `away`:
/// closed fingertips pressed just into its top, on the wall side of its
/// centre as far as the pads clear the wall, dragged straight, lifted
/// straight. The hand's housing runs along
/// the wall, so it stays over the bin.
pub fn execute_push(
    robot: &mut Robot,
    cell: &Workcell,
    poses: &Poses,
    p: DVec3,
    away: DVec3,
    speed: f64,
) -> Result<Option<String>> {
    let closing = DVec3::new(-away.y, away.x, 0.0);
    // From 1 cm on the wall side of the top, moved away from the wall until
    // the closed pads (22 mm wide along `away`) clear it: an object close to
    // a wall is pressed nearer its top (before, a pad came down on the wall
    // and the tracking guard stopped the push).
    let mut start = p - away * 0.01;
    let mut shifted = 0;
    while !cell
        .bin
        .pads_inside(start.truncate(), closing.truncate(), 0.0)
    {
        if shifted == MAX_START_SHIFT_MM {
            return Ok(Some("the fingertips do not fit beside the wall".into()));
        }
        start += away * 0.001;
        shifted += 1;
    }
    let floor = cell.bin.centre.z + FINGERTIP_BELOW_TCP + 0.003;
    let tcp_z = (p.z - 0.005 + FINGERTIP_BELOW_TCP).max(floor);
    let end = start + away * PUSH_DISTANCE;
    if !cell.bin.contains_xy(end, 0.03) {
        return Ok(Some("no room to slide it".into()));
    }
    let housing_low = tcp_z + HAND_BODY_ABOVE_TCP < cell.bin.rim_z() + 0.005;
    let behind = start - away * (HAND_BODY_HALF_WIDTH + 0.005);
    if housing_low && !cell.bin.contains_xy(behind, 0.0) {
        return Ok(Some("the hand's housing would hit the wall".into()));
    }
    let high = cell.bin.rim_z() + 0.08;
    let seed = robot.state()?.q;
    let plan = (|| -> Result<_> {
        let q_pre = solve_tcp(
            &top_down(DVec3::new(start.x, start.y, high), closing),
            &seed,
        )?;
        let at = |p: DVec3, z: f64| DVec3::new(p.x, p.y, z);
        let down = straight_path(
            at(start, high),
            at(start, tcp_z),
            closing,
            STRAIGHT_STEP,
            &q_pre,
        )?;
        let drag = straight_path(
            at(start, tcp_z),
            at(end, tcp_z),
            closing,
            0.01,
            &down[down.len() - 1],
        )?;
        let up = straight_path(
            at(end, tcp_z),
            at(end, high),
            closing,
            STRAIGHT_STEP,
            &drag[drag.len() - 1],
        )?;
        Ok((q_pre, down, drag, up))
    })();
    let (q_pre, down, drag, up) = match plan {
        Ok(p) => p,
        Err(PlannerError::Unreachable(why)) => return Ok(Some(why)),
        Err(e) => return Err(e),
    };
    robot.hand(GripperAction::Move, 0.0, 0.0, EPS)?;
    robot.move_to(&q_pre, speed).map_err(phase("push: above"))?;
    for (name, path, speed) in [
        ("push: down", &down, 0.2),
        ("push: slide", &drag, 0.1),
        ("push: up", &up, 0.3),
    ] {
        for q in path {
            robot.move_to(q, speed).map_err(phase(name))?;
        }
        if let Some(last) = path.last() {
            log_reached(robot, name, last)?;
        }
    }
    robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    robot
        .move_to(&poses.observe, speed)
        .map_err(phase("push: return"))?;
    Ok(None)
}

/// For reading a push afterwards (RUST_LOG=duqim_planner::skills=debug):
/// where the TCP stopped at the end of a phase against where it was sent,
/// and the joints (a fingertip left short above an object is pressing on it;
/// one that reached its target through the slide lost the object).
fn log_reached(robot: &mut Robot, name: &str, aimed: &Joints) -> Result<()> {
    // Not even a state read unless the line is wanted.
    if !tracing::enabled!(tracing::Level::DEBUG) {
        return Ok(());
    }
    let q = robot.state()?.q;
    let reached = duqim_shared::panda::tcp_pose(&q).translation;
    let aimed = duqim_shared::panda::tcp_pose(aimed).translation;
    tracing::debug!(
        "{name}: the TCP at ({:.3}, {:.3}, {:.3}), aimed at ({:.3}, {:.3}, {:.3}), joints {q:.2?}",
        reached.x,
        reached.y,
        reached.z,
        aimed.x,
        aimed.y,
        aimed.z
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::workcell::BIN;

    #[test]
    fn pushes_go_away_from_the_nearest_wall_and_never_at_the_bare_floor() {
        let near = BIN.centre + DVec3::new(BIN.half_inner[0] - 0.03, 0.01, 0.03);
        let Push { index, top, away } = push_target(&[None, Some(near)], &BIN, &[]).unwrap();
        assert_eq!((index, top), (1, near));
        assert!((away - DVec3::NEG_X).length() < 1e-9, "{away}");
        // Two walls near a corner: away from both.
        let corner = BIN.centre + DVec3::new(0.14, -0.19, 0.03);
        let away = push_target(&[Some(corner)], &BIN, &[]).unwrap().away;
        assert!((away - DVec3::new(-1.0, 1.0, 0.0).normalize()).length() < 1e-9);
        // The nearest of two.
        let nearer = BIN.centre + DVec3::new(0.0, BIN.half_inner[1] - 0.01, 0.03);
        assert_eq!(
            push_target(&[Some(near), Some(nearer)], &BIN, &[])
                .unwrap()
                .index,
            1
        );
        // A detection of the floor itself, the bin's middle, outside the bin: nothing.
        let floor = DVec3::new(near.x, near.y, BIN.centre.z + 0.003);
        assert!(push_target(&[Some(floor)], &BIN, &[]).is_none());
        assert!(push_target(&[Some(BIN.centre + DVec3::Z * 0.03)], &BIN, &[]).is_none());
        assert!(push_target(&[Some(DVec3::new(0.9, 0.0, 0.03)), None], &BIN, &[]).is_none());
        // Pushed twice from about here already: left alone.
        assert!(push_target(&[Some(near)], &BIN, &[near, near + DVec3::X * 0.005]).is_none());
    }

    #[test]
    fn a_weak_grasp_by_a_wall_is_pushed_first_a_good_one_a_tall_one_or_one_in_the_open_is_not() {
        let near = BIN.centre + DVec3::new(BIN.half_inner[0] - 0.03, 0.01, 0.03);
        let open = BIN.centre + DVec3::new(0.0, 0.01, 0.03);
        let at = [Some(open), Some(near)];
        let Push { index, top, away } = before_weak_grasp(1, 0.1, 0.3, &at, &BIN, &[]).unwrap();
        assert_eq!((index, top), (1, near));
        assert!((away - DVec3::NEG_X).length() < 1e-9, "{away}");
        // Good enough to try, in the open, unseen, or pushed twice already: no push.
        assert!(before_weak_grasp(1, 0.3, 0.3, &at, &BIN, &[]).is_none());
        assert!(before_weak_grasp(0, 0.1, 0.3, &at, &BIN, &[]).is_none());
        assert!(before_weak_grasp(2, 0.1, 0.3, &at, &BIN, &[]).is_none());
        assert!(before_weak_grasp(1, 0.1, 0.3, &at, &BIN, &[near, near]).is_none());
        // Its top above the rim (a bottle standing by the wall): it would topple.
        let tall = near + DVec3::Z * (BIN.rim_z() - near.z + 0.01);
        assert!(before_weak_grasp(0, 0.1, 0.3, &[Some(tall)], &BIN, &[]).is_none());
        // A threshold of 0 never pushes.
        assert!(before_weak_grasp(1, 0.0, 0.0, &at, &BIN, &[]).is_none());
    }

    #[test]
    fn two_objects_side_by_side_in_the_middle_are_slid_apart_but_a_stack_is_not() {
        // Two pencil cases 6 cm apart (centre to centre) in the bin's middle.
        let a = BIN.centre + DVec3::new(0.0, -0.03, 0.03);
        let b = BIN.centre + DVec3::new(0.0, 0.03, 0.03);
        let Push {
            index,
            top: p,
            away,
        } = push_target(&[Some(a), Some(b)], &BIN, &[]).unwrap();
        assert_eq!(p, [a, b][index]);
        let other = [b, a][index];
        // Away from the other one, horizontally.
        assert!((away - (p - other).truncate().normalize().extend(0.0)).length() < 1e-9);
        // A wall push comes first.
        let walled = BIN.centre + DVec3::new(BIN.half_inner[0] - 0.03, 0.1, 0.03);
        assert_eq!(
            push_target(&[Some(a), Some(b), Some(walled)], &BIN, &[])
                .unwrap()
                .index,
            2
        );
        // A top on its support (its centre 4 cm higher) is not a neighbour.
        let top = a + DVec3::new(0.02, 0.0, 0.04);
        assert!(push_target(&[Some(a), Some(top)], &BIN, &[]).is_none());
        // Far apart: nothing to separate.
        let far = a + DVec3::new(0.0, 0.12, 0.0);
        assert!(push_target(&[Some(a), Some(far)], &BIN, &[]).is_none());
        // Each pushed twice already: left alone.
        assert!(push_target(&[Some(a), Some(b)], &BIN, &[a, a, b, b]).is_none());
    }
}
