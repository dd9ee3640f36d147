//! One bin-clearing episode: observe, decide (Alg. 1), view and fuse, or grasp
//! and carry to the drop-off box, until perception sees an empty bin or the
//! failure state (10 consecutive failed grasps) is reached.

use std::time::{Duration, Instant};

use duqim_shared::adjacency::{Association, Posterior};
use duqim_shared::msg::{GraspCandidate, GripperAction, SceneEstimate};
use duqim_shared::panda::Joints;
use duqim_shared::panda::limits::{
    FINGER_PAD_THICKNESS, FINGERTIP_BELOW_TCP, GRASP_OPENING_MARGIN, GRIPPER_MAX_WIDTH,
    HAND_BODY_ABOVE_TCP, HAND_BODY_HALF_WIDTH,
};
use glam::DVec3;

use crate::association::associate;
use crate::decision::{Decision, DecisionConfig, Policy, decide};
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::score::{ActionRecord, Attribution, EpisodeScore, Scorer};
use crate::views::{Viewpoint, best_view, candidate_views};
use crate::workcell::{Poses, Workcell, solve_tcp, top_down};

/// Options of an episode.
#[derive(Debug, Clone)]
pub struct EpisodeConfig {
    /// Service-name prefix.
    pub prefix: String,
    /// Which policy decides.
    pub policy: Policy,
    /// Alg. 1 thresholds.
    pub decision: DecisionConfig,
    /// Consecutive failed grasps that end the episode (the paper's 10).
    pub max_failures: usize,
    /// Actions (grasps + views) after which the episode ends.
    pub max_actions: usize,
    /// Association gate (m).
    pub gate: f64,
    /// Velocity/acceleration scale of transfer motions.
    pub speed: f64,
    /// The cell.
    pub cell: Workcell,
    /// Wall-clock limit on any wait for another process.
    pub timeout: Duration,
    /// Score against the simulator's ground truth; false in a real cell.
    pub scored: bool,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            prefix: String::new(),
            policy: Policy::Duqim,
            decision: DecisionConfig::default(),
            max_failures: 10,
            max_actions: 80,
            gate: 0.06,
            speed: 0.6,
            cell: Workcell::default(),
            timeout: Duration::from_secs(60),
            scored: true,
        }
    }
}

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

fn positions(s: &SceneEstimate) -> Vec<Option<DVec3>> {
    (0..s.n_objects as usize)
        .map(|i| {
            s.position(i)
                .map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into()))
        })
        .collect()
}

/// Finger tolerances of plain moves (unused by the hand for `Move`).
const EPS: (f64, f64) = (0.005, 0.005);

/// Names the grasp phase in a motion error.
fn phase(name: &'static str) -> impl Fn(PlannerError) -> PlannerError {
    move |e| match e {
        PlannerError::Motion { id, reason } => PlannerError::Motion {
            id,
            reason: format!("{name}: {reason}"),
        },
        other => other,
    }
}

/// Where the `k`-th delivered object is set down, relative to the drop-off
/// box's centre: spread out, so that objects do not land on each other.
const DROP_SLOTS: [(f64, f64); 5] = [
    (-0.06, -0.05),
    (0.06, 0.05),
    (-0.06, 0.05),
    (0.06, -0.05),
    (0.0, 0.0),
];

/// Distance between the waypoints of a straight TCP path (m).
const STRAIGHT_STEP: f64 = 0.02;

/// Joint targets along the straight line from `from` to `to` with the hand
/// pointing down and closing along `closing`, one at most `step` apart, each
/// seeded by the previous. A single joint-space move between poses 12 cm
/// apart bows sideways by over a centimetre: enough for a pad to land on the
/// object's edge on the way down, to drag a grasped object along its
/// neighbours on the way up, or to lose the object being pushed.
fn straight_path(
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

/// Picks `g` and sets it down in slot `slot` of the drop-off box; returns
/// with the hand open above the bin.
pub fn execute_grasp(
    robot: &mut Robot,
    cell: &Workcell,
    poses: &Poses,
    g: &GraspCandidate,
    speed: f64,
    slot: usize,
) -> Result<GraspOutcome> {
    let pose = g.pose.to_affine();
    let closing = pose.matrix3.y_axis;
    let at = pose.translation;
    let open = (f64::from(g.width) + GRASP_OPENING_MARGIN).min(GRIPPER_MAX_WIDTH);
    let span = 0.5 * open + FINGER_PAD_THICKNESS; // pads' outer faces
    let clear = duqim_shared::workcell::PAD_WALL_CLEARANCE;
    if !cell.bin.contains_xy(at + closing * span, clear)
        || !cell.bin.contains_xy(at - closing * span, clear)
    {
        return Ok(GraspOutcome::Skipped("fingers would hit a bin wall".into()));
    }
    // Fingertips at least 2 mm above the bin floor.
    let grasp_z = at.z.max(cell.bin.centre.z + FINGERTIP_BELOW_TCP + 0.002);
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
        40.0,
        (target, (open - target - 0.003).max(0.0)),
    )?;
    // Let the squeeze build up before lifting.
    let closed = robot.pause(150_000_000)?;
    for q in &up {
        robot.move_to(q, 0.3).map_err(phase("lift"))?;
    }
    let after = robot.pause(200_000_000)?;
    let held = after.gripper_grasped != 0 && after.gripper_width > 0.004;
    let tcp = duqim_shared::panda::tcp_pose(&closed.q).translation;
    eprintln!(
        "duqim-planner:    closed at TCP ({:.3}, {:.3}, {:.3}) (target z {grasp_z:.3}): width {:.4} grasped {}; after lift width {:.4} grasped {}",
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
        robot
            .move_to(&poses.drop, speed.min(0.4))
            .map_err(phase("carry"))?;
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
        if let Some(q) = &q_low {
            // Slowly: a tilted object may reach lower than `standoff` and touch
            // down early; the controller's tracking guard then stops the arm,
            // which is as good as arriving.
            match robot.move_to(q, 0.1) {
                Err(PlannerError::Interrupted) => return Err(PlannerError::Interrupted),
                Err(e) => eprintln!("duqim-planner:    set down stopped early: {e}"),
                Ok(_) => {}
            }
        }
        robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
        robot.pause(300_000_000)?;
        if q_low.is_some() {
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

/// After a failed motion: open the hand and go back to the observation pose.
fn recover(robot: &mut Robot, poses: &Poses, speed: f64, cause: &PlannerError) -> Result<()> {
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
                eprintln!(
                    "duqim-planner: return to observe failed ({e}); moving the joints away from their limits"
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

/// Candidates with the quality of any that repeat a recent failure (same
/// place within 1.5 cm, same closing direction within 25°) cut to a third.
fn penalised(grasps: &[GraspCandidate], failed: &[(DVec3, DVec3)]) -> Vec<GraspCandidate> {
    grasps
        .iter()
        .map(|g| {
            let p = g.pose.to_affine();
            // Each earlier failure of nearly this grasp divides its quality by
            // three: a spot that failed twice is rarely worth a third try.
            let repeats = failed
                .iter()
                .filter(|(at, closing)| {
                    let d = p.translation - *at;
                    (d.x * d.x + d.y * d.y).sqrt() < 0.015
                        && p.matrix3.y_axis.dot(*closing).abs() > 0.9
                })
                .count();
            let mut g = *g;
            g.quality /= 3f32.powi(repeats as i32);
            g
        })
        .collect()
}

/// Objects whose centre is this close to a wall (m) and that have no grasp
/// are slid away from it.
const PUSH_NEAR_WALL: f64 = 0.08;
/// How far a push slides an object (m).
const PUSH_DISTANCE: f64 = 0.07;
/// Pushes per episode at most.
const MAX_PUSHES: usize = 12;
/// Detections whose top is lower than this above the bin floor (m) are the
/// floor itself (Adj-Net's false detections in an emptied bin): nothing to push.
const PUSH_MIN_HEIGHT: f64 = 0.008;

/// The object to slide and the way to slide it: of the detected objects near
/// a wall, the one nearest, away from every wall within [`PUSH_NEAR_WALL`].
/// Objects already pushed twice from about here, and detections no higher
/// than the floor, are left alone.
fn push_target(
    positions: &[Option<DVec3>],
    bin: &duqim_shared::workcell::Container,
    pushed: &[DVec3],
) -> Option<(DVec3, DVec3)> {
    let mut best: Option<(f64, DVec3, DVec3)> = None;
    for p in positions.iter().flatten() {
        if !bin.contains_xy(*p, 0.0) || p.z < bin.centre.z + PUSH_MIN_HEIGHT {
            continue;
        }
        let d = p.truncate() - bin.centre.truncate();
        let gaps = [
            (bin.half_inner[0] - d.x, DVec3::NEG_X),
            (bin.half_inner[0] + d.x, DVec3::X),
            (bin.half_inner[1] - d.y, DVec3::NEG_Y),
            (bin.half_inner[1] + d.y, DVec3::Y),
        ];
        let near: Vec<_> = gaps.iter().filter(|(g, _)| *g < PUSH_NEAR_WALL).collect();
        let away = near.iter().fold(DVec3::ZERO, |a, (_, n)| a + *n);
        let Some(away) = away.try_normalize() else {
            continue;
        };
        let gap = near.iter().map(|(g, _)| *g).fold(f64::MAX, f64::min);
        let again = pushed
            .iter()
            .filter(|q| (q.truncate() - p.truncate()).length() < 0.02)
            .count();
        if again < 2 && best.is_none_or(|(g, _, _)| gap < g) {
            best = Some((gap, *p, away));
        }
    }
    best.map(|(_, p, n)| (p, n))
}

/// Slides the object whose top is at `p` by [`PUSH_DISTANCE`] along `away`:
/// closed fingertips pressed just into its top, on the wall side of its
/// centre, dragged straight, lifted straight. The hand's housing runs along
/// the wall, so it stays over the bin.
fn execute_push(
    robot: &mut Robot,
    cell: &Workcell,
    poses: &Poses,
    p: DVec3,
    away: DVec3,
    speed: f64,
) -> Result<Option<String>> {
    let closing = DVec3::new(-away.y, away.x, 0.0);
    let start = p - away * 0.01;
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
    for q in &down {
        robot.move_to(q, 0.2).map_err(phase("push: down"))?;
    }
    for q in &drag {
        robot.move_to(q, 0.1).map_err(phase("push: slide"))?;
    }
    for q in &up {
        robot.move_to(q, 0.3).map_err(phase("push: up"))?;
    }
    robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    robot
        .move_to(&poses.observe, speed)
        .map_err(phase("push: return"))?;
    Ok(None)
}

/// Runs one episode against the processes under `cfg.prefix`.
pub fn run_episode(cfg: &EpisodeConfig) -> Result<EpisodeScore> {
    cfg.decision.validate()?;
    let wall = Instant::now();
    let mut robot = Robot::open(&cfg.prefix)?;
    robot.timeout = cfg.timeout;
    let mut scorer = if cfg.scored {
        Scorer::open(&cfg.prefix, cfg.timeout)?
    } else {
        Scorer::unscored()?
    };
    let poses = Poses::new(&cfg.cell)?;
    let views: Vec<Viewpoint> = if cfg.policy.is_duqim() {
        candidate_views(&cfg.cell)
    } else {
        Vec::new()
    };
    let t0 = robot.state()?.stamp_ns;
    robot.hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    robot.move_to(&poses.observe, cfg.speed)?;
    let (mut failures, mut actions, mut empty, mut no_grasp) = (0usize, 0usize, 0usize, 0usize);
    // Objects carried to the drop-off box so far (as the gripper saw it).
    let mut delivered = 0usize;
    // Recent failed grasps (position, closing direction).
    let mut failed: Vec<(DVec3, DVec3)> = Vec::new();
    // Where objects were pushed from.
    let mut pushed: Vec<DVec3> = Vec::new();
    let end = loop {
        if failures >= cfg.max_failures {
            break format!("{failures} consecutive failed grasps");
        }
        if actions >= cfg.max_actions {
            break format!("action limit ({})", cfg.max_actions);
        }
        if no_grasp >= 3 {
            break "no graspable object in three rounds".to_owned();
        }
        let mut scene = robot.capture()?;
        if scene.n_objects == 0 {
            empty += 1;
            if empty >= 2 {
                break "bin empty".to_owned();
            }
            continue;
        }
        empty = 0;
        let mut posterior = Posterior::from_view(&scene.adjacency()?);
        let mut pos = positions(&scene);
        let mut observed = vec![scene.camera_pose.to_affine().translation];
        let mut used: Vec<usize> = Vec::new();
        let mut extra = 0usize;
        // This round's candidates; ones the arm cannot execute drop out.
        let mut candidates = penalised(scene.grasps(), &failed);
        loop {
            let a = posterior.adjacency();
            match decide(cfg.policy, &a, &candidates, extra, &cfg.decision) {
                Decision::View { h_max } => {
                    let size = (scene.intrinsics.cx * 2.0, scene.intrinsics.cy * 2.0);
                    let Some(v) = best_view(
                        &views,
                        &used,
                        &a,
                        &pos,
                        &observed,
                        &scene.intrinsics,
                        (size.0 as u32, size.1 as u32),
                    ) else {
                        extra = cfg.decision.max_views;
                        continue;
                    };
                    used.push(v);
                    eprintln!("duqim-planner: H_max {h_max:.3} > H_th: view {v}");
                    if let Err(e) = robot.move_to(&views[v].q, cfg.speed) {
                        // A view the arm could not reach this time: try another.
                        eprintln!("duqim-planner: view {v} failed: {e}");
                        recover(&mut robot, &poses, cfg.speed, &e)?;
                        continue;
                    }
                    let next = robot.capture()?;
                    let next_pos = positions(&next);
                    let map = associate(&pos, &next_pos, cfg.gate);
                    posterior.fuse(
                        &next.adjacency()?,
                        &Association::new(&map, posterior.len())?,
                    )?;
                    pos = next_pos;
                    observed.push(next.camera_pose.to_affine().translation);
                    candidates = penalised(next.grasps(), &failed);
                    scene = next;
                    extra += 1;
                    actions += 1;
                    scorer.record(ActionRecord::view(h_max))?;
                }
                Decision::Grasp {
                    grasp,
                    p_safe,
                    h_max,
                    forced,
                } => {
                    let at = grasp.pose.to_affine().translation;
                    scorer.action_started(at)?;
                    eprintln!(
                        "duqim-planner: grasp object {} at ({:.3}, {:.3}, {:.3}), width {:.3}, quality {:.2}, P(safe) {p_safe:.2}, H_max {h_max:.3}{}",
                        grasp.object,
                        at.x,
                        at.y,
                        at.z,
                        grasp.width,
                        grasp.quality,
                        if forced { " (view budget spent)" } else { "" }
                    );
                    let (outcome, note) = match execute_grasp(
                        &mut robot, &cfg.cell, &poses, &grasp, cfg.speed, delivered,
                    ) {
                        Ok(o) => (o, None),
                        Err(e @ PlannerError::Motion { .. }) => {
                            // A tracking error (e.g. a collision) or a refused
                            // motion mid-grasp: a failed attempt.
                            eprintln!("duqim-planner: grasp aborted: {e}");
                            recover(&mut robot, &poses, cfg.speed, &e)?;
                            (GraspOutcome::Empty, Some(e.to_string()))
                        }
                        Err(e) => return Err(e),
                    };
                    if let GraspOutcome::Skipped(why) = &outcome {
                        // Not an attempt: nothing moved. Decide again without it.
                        eprintln!("duqim-planner: grasp skipped: {why}");
                        candidates.retain(|c| c != &grasp);
                        continue;
                    }
                    no_grasp = 0;
                    // Decisions use only what the robot knows: the gripper
                    // held something after the lift. Ground truth only labels.
                    let held = outcome == GraspOutcome::Held;
                    let who = scorer.action_ended(held, true)?;
                    let success = if scorer.scored() { who.success } else { held };
                    eprintln!(
                        "duqim-planner: -> {outcome:?} (scorer: object {:?} by {:?}, in the drop-off box: {success})",
                        who.object, who.by
                    );
                    if held {
                        delivered += 1;
                    }
                    failures = if held { 0 } else { failures + 1 };
                    if !held {
                        if failed.len() == 6 {
                            failed.remove(0);
                        }
                        failed.push((at, grasp.pose.to_affine().matrix3.y_axis));
                    }
                    actions += 1;
                    let record = ActionRecord::grasp(Attribution { success, ..who }, held, note);
                    scorer.record(if cfg.policy.is_duqim() {
                        record.decided(h_max, p_safe, forced)
                    } else {
                        record
                    })?;
                    if let Some(last) = scorer.last()
                        && last.broke + last.spilled > 0
                    {
                        eprintln!(
                            "duqim-planner:    (scorer: {} broken, {} spilled during it: objects {:?}; grasped {:?})",
                            last.broke, last.spilled, last.damaged, last.object
                        );
                    }
                    break;
                }
                Decision::NoGrasp => {
                    // Objects without a grasp that lie against a wall: slide
                    // one away from it and look again.
                    let target = (pushed.len() < MAX_PUSHES)
                        .then(|| push_target(&pos, &cfg.cell.bin, &pushed))
                        .flatten();
                    let Some((p, away)) = target else {
                        no_grasp += 1;
                        break;
                    };
                    pushed.push(p);
                    scorer.action_started(p)?;
                    eprintln!(
                        "duqim-planner: no grasp: push the object at ({:.3}, {:.3}, {:.3}) by {PUSH_DISTANCE} m along ({:.2}, {:.2})",
                        p.x, p.y, p.z, away.x, away.y
                    );
                    let note = match execute_push(&mut robot, &cfg.cell, &poses, p, away, cfg.speed)
                    {
                        Ok(None) => None,
                        Ok(Some(why)) => {
                            eprintln!("duqim-planner: push skipped: {why}");
                            continue;
                        }
                        Err(e @ PlannerError::Motion { .. }) => {
                            eprintln!("duqim-planner: push aborted: {e}");
                            recover(&mut robot, &poses, cfg.speed, &e)?;
                            Some(e.to_string())
                        }
                        Err(e) => return Err(e),
                    };
                    actions += 1;
                    let who = scorer.action_ended(false, false)?;
                    scorer.record(ActionRecord::push(who, note))?;
                    break;
                }
            }
        }
        if !used.is_empty() {
            robot.move_to(&poses.observe, cfg.speed)?;
        }
    };
    let robot_s = robot.state()?.stamp_ns.saturating_sub(t0) as f64 * 1e-9;
    scorer.finish(&end, robot_s, wall.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::workcell::BIN;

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

    #[test]
    fn pushes_go_away_from_the_nearest_wall_and_never_at_the_bare_floor() {
        let near = BIN.centre + DVec3::new(BIN.half_inner[0] - 0.03, 0.01, 0.03);
        let (p, away) = push_target(&[Some(near)], &BIN, &[]).unwrap();
        assert_eq!(p, near);
        assert!((away - DVec3::NEG_X).length() < 1e-9, "{away}");
        // Two walls near a corner: away from both.
        let corner = BIN.centre + DVec3::new(0.14, -0.19, 0.03);
        let (_, away) = push_target(&[Some(corner)], &BIN, &[]).unwrap();
        assert!((away - DVec3::new(-1.0, 1.0, 0.0).normalize()).length() < 1e-9);
        // The nearest of two.
        let nearer = BIN.centre + DVec3::new(0.0, BIN.half_inner[1] - 0.01, 0.03);
        assert_eq!(
            push_target(&[Some(near), Some(nearer)], &BIN, &[])
                .unwrap()
                .0,
            nearer
        );
        // A detection of the floor itself, the bin's middle, outside the bin: nothing.
        let floor = DVec3::new(near.x, near.y, BIN.centre.z + 0.003);
        assert!(push_target(&[Some(floor)], &BIN, &[]).is_none());
        assert!(push_target(&[Some(BIN.centre + DVec3::Z * 0.03)], &BIN, &[]).is_none());
        assert!(push_target(&[Some(DVec3::new(0.9, 0.0, 0.03)), None], &BIN, &[]).is_none());
        // Pushed twice from about here already: left alone.
        assert!(push_target(&[Some(near)], &BIN, &[near, near + DVec3::X * 0.005]).is_none());
    }
}
