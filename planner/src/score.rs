//! The SCORER: episode figures against the simulator's ground truth.
//!
//! Only this module reads ground truth, and nothing it reads feeds a
//! decision: the planner counts failures and penalises grasps from the
//! gripper's own judgement (held after the lift). The scorer labels each
//! grasp with the object it actually moved: the one that entered the drop-off
//! box during it, else (when the gripper held something) the one it carried
//! furthest, else the one under the fingers when it began. The attempt is an
//! order error when that object supported another as the grasp began; a push
//! is one when the object under the pushing fingers did. Figures follow the
//! paper's Table III; its order error counts grasps and pushes.

use std::time::{Duration, Instant};

use duqim_shared::msg::{GroundTruth, JointState, ObjectTruth, ShapeKind, object_flags};
use duqim_shared::services::{self, Ipc};
use glam::DVec3;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::Serialize;

use crate::error::{PlannerError, Result, ipc};
use crate::skills::{GraspPhase, GraspWatch};

/// What an action was.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionKind {
    /// A grasp attempt (executed: the arm moved).
    Grasp,
    /// A push of an object away from a wall.
    Push,
    /// An extra view.
    View,
}

/// One action of an episode.
#[derive(Debug, Clone, Serialize)]
pub struct ActionRecord {
    /// `grasp`, `push` or `view`.
    pub kind: ActionKind,
    /// Truth id of the object the grasp or push moved (`None`: none found).
    pub object: Option<u32>,
    /// How `object` was found: `delivered` (it entered the drop-off box
    /// during the grasp), `carried` (the gripper held it; it moved furthest),
    /// `aimed` (the object under the fingers when the action began).
    pub attributed: Option<&'static str>,
    /// `object`'s shape (`box`, `cylinder`, `plate`, `tube`) and whether it
    /// is fragile (a glass bottle among the cylinders): which objects the
    /// failures fall on.
    pub object_shape: Option<&'static str>,
    /// See `object_shape`.
    pub object_fragile: Option<bool>,
    /// The object supported another when the grasp or push began.
    pub order_error: bool,
    /// The planner saw something held after the lift (gripper width).
    pub held: bool,
    /// The object ended in the drop-off box (ground truth).
    pub success: bool,
    /// H_max when deciding (nats; DUQIM only).
    pub h_max: Option<f32>,
    /// P(¬ε) of the chosen object (DUQIM only).
    pub p_safe: Option<f32>,
    /// The view budget forced the grasp above H_th.
    pub forced: bool,
    /// Why a grasp was not executed or failed, if so.
    pub note: Option<String>,
    /// Why a grasp attempt failed, one reason (`None` when it succeeded, and
    /// for pushes and views); see [`Failure`].
    pub failure: Option<Failure>,
    /// The grasp phase a guard stopped (with [`Failure::Aborted`]).
    pub failure_phase: Option<String>,
    /// Fragile objects broken during this action (filled in by [`Scorer::record`]).
    pub broke: u32,
    /// Objects that left the bin other than into the drop-off box during it.
    pub spilled: u32,
    /// Of `spilled`, objects that lay in the drop-off box when the action
    /// began: delivered before, knocked or rolled out of the box since (by
    /// a later set-down, most often). Filled in by [`Scorer::record`].
    pub spilled_delivered: u32,
    /// Truth ids of the objects newly broken or fallen (filled in by [`Scorer::record`]).
    pub damaged: Vec<u32>,
    /// Where the grasp's TCP or the push's fingertips were aimed (m, base
    /// frame), as the planner chose it.
    pub target: Option<[f64; 3]>,
    /// The chosen grasp candidate's quality (grasps only).
    pub quality: Option<f32>,
    /// Why a push was made: `no_grasp` (no usable grasp anywhere) or
    /// `weak_grasp` (the chosen grasp was weak and its object lies by a wall).
    pub cause: Option<&'static str>,
}

impl ActionRecord {
    fn new(kind: ActionKind) -> Self {
        Self {
            kind,
            object: None,
            attributed: None,
            object_shape: None,
            object_fragile: None,
            order_error: false,
            held: false,
            success: false,
            h_max: None,
            p_safe: None,
            forced: false,
            note: None,
            failure: None,
            failure_phase: None,
            broke: 0,
            spilled: 0,
            spilled_delivered: 0,
            damaged: Vec::new(),
            target: None,
            quality: None,
            cause: None,
        }
    }

    /// Where the action was aimed and, for a grasp, its candidate's quality.
    pub fn aimed(self, target: glam::DVec3, quality: Option<f32>) -> Self {
        Self {
            target: Some(target.to_array()),
            quality,
            ..self
        }
    }

    /// Why a push was made (see [`ActionRecord::cause`]).
    pub fn because(self, cause: &'static str) -> Self {
        Self {
            cause: Some(cause),
            ..self
        }
    }

    /// An extra view, taken because H_max was above H_th.
    pub fn view(h_max: f32) -> Self {
        Self {
            h_max: Some(h_max),
            ..Self::new(ActionKind::View)
        }
    }

    /// A grasp attempt labelled by `who`; `held` is the gripper's judgement,
    /// `failure` the scorer's reason when it failed ([`Scorer::grasp_failure`]).
    pub fn grasp(
        who: Attribution,
        held: bool,
        note: Option<String>,
        failure: Option<(Failure, Option<String>)>,
    ) -> Self {
        let (failure, failure_phase) = failure.map_or((None, None), |(f, p)| (Some(f), p));
        Self {
            object: who.object,
            attributed: who.by,
            object_shape: who.shape,
            object_fragile: who.fragile,
            order_error: who.order_error,
            held,
            success: who.success,
            note,
            failure,
            failure_phase,
            ..Self::new(ActionKind::Grasp)
        }
    }

    /// The decision behind a grasp (DUQIM-Net's rows only).
    pub fn decided(self, h_max: f32, p_safe: f32, forced: bool) -> Self {
        Self {
            h_max: Some(h_max),
            p_safe: Some(p_safe),
            forced,
            ..self
        }
    }

    /// A push labelled by `who`.
    pub fn push(who: Attribution, note: Option<String>) -> Self {
        Self {
            object: who.object,
            attributed: who.by,
            object_shape: who.shape,
            object_fragile: who.fragile,
            order_error: who.order_error,
            note,
            ..Self::new(ActionKind::Push)
        }
    }
}

/// Why a grasp attempt failed: one reason per failed attempt, the first that
/// applies in this order (the order the attempt unfolds in).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// A guard stopped the motion (tracking error, joint limit) or the
    /// controller refused it; `failure_phase` names the phase.
    Aborted,
    /// The fingers met something above the grasp height on the way down and
    /// went back up without closing.
    Blocked,
    /// The fingers closed on nothing: no contact at closing.
    Missed,
    /// A neighbour rose with the object in the lift (two or more objects
    /// lifted), and the grasp did not deliver.
    NeighbourLifted,
    /// Held at closing, nothing in the hand after the lift.
    SlippedInLift,
    /// Held after the lift, nothing in the hand at the drop-off pose.
    DroppedInCarry,
    /// Held to the drop-off pose, yet nothing entered the box (set down or
    /// bounced outside it).
    OutsideBox,
}

impl Failure {
    /// Every reason, in the order they are tried (and tabled).
    pub const ALL: [Self; 7] = [
        Self::Aborted,
        Self::Blocked,
        Self::Missed,
        Self::NeighbourLifted,
        Self::SlippedInLift,
        Self::DroppedInCarry,
        Self::OutsideBox,
    ];

    /// The name in the episode files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Aborted => "aborted",
            Self::Blocked => "blocked",
            Self::Missed => "missed",
            Self::NeighbourLifted => "neighbour_lifted",
            Self::SlippedInLift => "slipped_in_lift",
            Self::DroppedInCarry => "dropped_in_carry",
            Self::OutsideBox => "outside_box",
        }
    }
}

/// How a grasp attempt ended, as the planner saw it.
#[derive(Debug, Clone, PartialEq)]
pub enum AttemptEnd {
    /// It ran to the end (held or not).
    Ran,
    /// The fingers were stopped above the grasp height.
    Blocked,
    /// A motion of phase `phase` was aborted or refused.
    Aborted {
        /// The grasp phase (`approach`, `lift`, `carry`, ...).
        phase: String,
    },
}

/// The hand (and, in the simulator, the truth) at one grasp phase.
#[derive(Debug, Clone, Copy)]
pub struct PhaseSeen {
    /// Which phase.
    pub phase: GraspPhase,
    /// Finger width then (m).
    pub width: f64,
    /// The hand's grasped flag then.
    pub grasped: bool,
    /// The truth then, where there is one.
    pub truth: Option<GroundTruth>,
}

/// Below this width (m) the fingers hold nothing (the planner's own test).
const EMPTY_WIDTH: f64 = 0.004;
/// An object that rose this much (m) during the lift was lifted.
const LIFTED: f64 = 0.03;
/// Objects this close to the TCP (m) are logged at each grasp phase.
const NEAR_HAND: f64 = 0.15;

/// Why a grasp attempt failed, from how it ended, the hand at each phase and
/// (for a neighbour that rose with it) the truth when it began; `None` when it
/// succeeded. Every failed attempt gets exactly one reason.
pub fn classify(
    success: bool,
    end: &AttemptEnd,
    phases: &[PhaseSeen],
    start: Option<&GroundTruth>,
) -> Option<Failure> {
    if success {
        return None;
    }
    match end {
        AttemptEnd::Aborted { .. } => return Some(Failure::Aborted),
        AttemptEnd::Blocked => return Some(Failure::Blocked),
        AttemptEnd::Ran => {}
    }
    let at = |p: GraspPhase| phases.iter().find(|s| s.phase == p);
    let holds = |s: &PhaseSeen| s.grasped && s.width > EMPTY_WIDTH;
    if !at(GraspPhase::Closed).is_some_and(holds) {
        return Some(Failure::Missed);
    }
    let lifted = at(GraspPhase::Lifted);
    let risen = match (start, lifted.and_then(|l| l.truth.as_ref())) {
        (Some(before), Some(after)) => before
            .objects()
            .iter()
            .zip(after.objects())
            .filter(|(b, a)| {
                b.flags & object_flags::IN_BIN != 0
                    && a.pose.position[2] - b.pose.position[2] > LIFTED
            })
            .count(),
        _ => 0,
    };
    if risen >= 2 {
        return Some(Failure::NeighbourLifted);
    }
    if !lifted.is_some_and(holds) {
        return Some(Failure::SlippedInLift);
    }
    if !at(GraspPhase::AtDropOff).is_some_and(holds) {
        return Some(Failure::DroppedInCarry);
    }
    Some(Failure::OutsideBox)
}

/// The episode's figures (Table III) and its actions.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EpisodeScore {
    /// Grasps attempted.
    pub grasp_attempts: usize,
    /// Grasps that put an object in the drop-off box.
    pub grasp_successes: usize,
    /// Extra views taken.
    pub views_added: usize,
    /// Pushes: objects without a grasp slid away from a wall.
    pub pushes: usize,
    /// Attempts on an object that supported another.
    pub order_errors: usize,
    /// Pushes of an object that supported another.
    pub push_order_errors: usize,
    /// successes / attempts (%).
    pub grasp_success_pct: f64,
    /// successes / (attempts + pushes + views) (%).
    pub action_efficiency_pct: f64,
    /// order errors / attempts (%).
    pub order_error_pct: f64,
    /// (order errors + push order errors) / (attempts + pushes) (%): the
    /// paper's definition, over "pushing & grasping attempts".
    pub order_error_actions_pct: f64,
    /// Objects at the start.
    pub objects: usize,
    /// Objects in the drop-off box at the end.
    pub cleared: usize,
    /// Objects still in the bin at the end.
    pub remaining: usize,
    /// Their ids (the simulator's object order), to look up what was left.
    pub left_in_bin: Vec<u32>,
    /// Objects that fell outside both containers during the episode.
    pub spilled: u32,
    /// Of `spilled`, objects that had been delivered: they lay in the
    /// drop-off box when an action began and outside both containers when
    /// it ended (the actions' `spilled_delivered`, added up).
    pub spilled_delivered: u32,
    /// Fragile objects broken during the episode.
    pub broken: u32,
    /// Truth ids of the objects already outside the bin (or broken) when the
    /// episode began: a pile that lost them while it settled. No action
    /// caused them, so `spilled` and `broken` leave them out.
    pub outside_at_start: Vec<u32>,
    /// Every object left the bin.
    pub completed: bool,
    /// Why the episode ended.
    pub end: String,
    /// Robot (simulated) seconds.
    pub robot_seconds: f64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// What the controller's guards did.
    pub guards: crate::robot::GuardCounts,
    /// Every action, in order.
    pub actions: Vec<ActionRecord>,
}

impl EpisodeScore {
    /// The end-of-episode figures from ground truth: `first` as the episode
    /// began, `previous` as the last record saw it (`first` before any),
    /// `last` now. Breaks and spills that came after the
    /// last record (an object rolling out of the drop-off box once released)
    /// go to the last action, so the actions' figures add up to the
    /// episode's; those from before the first action are nobody's.
    fn close(&mut self, first: &GroundTruth, previous: &GroundTruth, last: &GroundTruth) {
        let objs = last.objects();
        self.cleared = objs
            .iter()
            .filter(|o| o.flags & object_flags::CLEARED != 0)
            .count();
        self.left_in_bin = objs
            .iter()
            .filter(|o| o.flags & object_flags::IN_BIN != 0)
            .map(|o| o.id)
            .collect();
        self.remaining = self.left_in_bin.len();
        self.completed = self.remaining == 0;
        self.outside_at_start = newly_damaged(first, None);
        self.broken = last.broken_events.saturating_sub(first.broken_events);
        self.spilled = last.fell_events.saturating_sub(first.fell_events);
        let late = (
            last.broken_events.saturating_sub(previous.broken_events),
            last.fell_events.saturating_sub(previous.fell_events),
        );
        if late != (0, 0)
            && let Some(a) = self.actions.last_mut()
        {
            a.broke += late.0;
            a.spilled += late.1;
            a.spilled_delivered += lost_from_drop_off(last, previous);
            a.damaged.extend(newly_damaged(last, Some(previous)));
        }
        self.spilled_delivered = self.actions.iter().map(|a| a.spilled_delivered).sum();
    }
}

/// Truth ids of the objects broken or fallen outside both containers in
/// `now` and not yet in `was` (every such object with `was` `None`).
fn newly_damaged(now: &GroundTruth, was: Option<&GroundTruth>) -> Vec<u32> {
    let bad = object_flags::BROKEN | object_flags::FELL;
    now.objects()
        .iter()
        .enumerate()
        .filter(|(i, o)| {
            let before = was.and_then(|w| w.objects().get(*i)).map_or(0, |w| w.flags);
            o.flags & bad & !before != 0
        })
        .map(|(_, o)| o.id)
        .collect()
}

/// Objects in the drop-off box in `was` that fell outside both containers
/// by `now`.
fn lost_from_drop_off(now: &GroundTruth, was: &GroundTruth) -> u32 {
    let n = now.objects().len().min(was.objects().len());
    let lost = now.objects()[..n]
        .iter()
        .zip(&was.objects()[..n])
        .filter(|(o, w)| {
            w.flags & object_flags::CLEARED != 0
                && w.flags & object_flags::FELL == 0
                && o.flags & object_flags::FELL != 0
        })
        .count();
    u32::try_from(lost).unwrap_or(u32::MAX)
}

fn pct(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        100.0 * a as f64 / b as f64
    }
}

/// Keeps the latest ground truth and turns actions into figures.
pub struct Scorer {
    _node: Node<Ipc>,
    /// `None` in a real cell: nothing to score against.
    truth: Option<Subscriber<Ipc, GroundTruth, ()>>,
    latest: Option<GroundTruth>,
    first: Option<GroundTruth>,
    score: EpisodeScore,
    /// The truth at the last record.
    previous: Option<GroundTruth>,
    /// The truth and the aimed point when the current grasp or push began.
    began: Option<(GroundTruth, DVec3)>,
    /// The current grasp's phases, as the hand and the truth saw them.
    phases: Vec<PhaseSeen>,
    /// The truth when the grasp whose phases these are began.
    phases_start: Option<GroundTruth>,
}

/// A grasp or push point this close to an object's bounding box (m) is on it.
const ON_OBJECT: f64 = 0.03;
/// An object carried less than this (m) was not what the gripper held.
const CARRIED: f64 = 0.03;

/// What a grasp or push did, per ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attribution {
    /// Truth id of the object moved.
    pub object: Option<u32>,
    /// How it was found (see [`ActionRecord::attributed`]).
    pub by: Option<&'static str>,
    /// Its shape (see [`ActionRecord::object_shape`]).
    pub shape: Option<&'static str>,
    /// It is fragile.
    pub fragile: Option<bool>,
    /// It supported another object when the action began.
    pub order_error: bool,
    /// An object entered the drop-off box during the action.
    pub success: bool,
}

/// Distance (m) from `p` to the bounding box of `o` (0 inside).
fn box_distance(o: &ObjectTruth, p: DVec3) -> f64 {
    let local = o.pose.to_affine().inverse().transform_point3(p);
    (local.abs() - DVec3::from_array(o.half_extents))
        .max(DVec3::ZERO)
        .length()
}

/// The in-bin object at `at`: the nearest bounding box within [`ON_OBJECT`];
/// of boxes that hold the point, the topmost (what the fingers meet first).
fn object_at(t: &GroundTruth, at: DVec3) -> Option<usize> {
    t.objects()
        .iter()
        .enumerate()
        .filter(|(_, o)| o.flags & object_flags::IN_BIN != 0)
        .map(|(i, o)| (i, box_distance(o, at), o.pose.position[2]))
        .filter(|&(_, d, _)| d <= ON_OBJECT)
        .min_by(|a, b| a.1.total_cmp(&b.1).then(b.2.total_cmp(&a.2)))
        .map(|(i, _, _)| i)
}

/// Labels an action from the truth when it began (`start`, aimed at `at`)
/// and now; `held` is the gripper's judgement, `grasp` whether it was a grasp.
fn attribute(
    start: &GroundTruth,
    now: &GroundTruth,
    at: DVec3,
    held: bool,
    grasp: bool,
) -> Attribution {
    let (before, after) = (start.objects(), now.objects());
    let pos = |o: &ObjectTruth| DVec3::from_array(o.pose.position);
    let in_box = |o: &ObjectTruth| o.flags & object_flags::CLEARED != 0;
    let aimed = |i: usize| before.get(i).map_or(f64::INFINITY, |o| box_distance(o, at));
    let delivered = (0..before.len().min(after.len()))
        .filter(|&i| in_box(&after[i]) && !in_box(&before[i]))
        .min_by(|&a, &b| aimed(a).total_cmp(&aimed(b)));
    let carried = || {
        (0..before.len().min(after.len()))
            .filter(|&i| before[i].flags & object_flags::IN_BIN != 0)
            .map(|i| (i, pos(&after[i]).distance(pos(&before[i]))))
            .filter(|&(_, d)| d >= CARRIED)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    };
    let (index, by) = match delivered {
        Some(i) if grasp => (Some(i), Some("delivered")),
        _ => match (grasp && held).then(carried).flatten() {
            Some(i) => (Some(i), Some("carried")),
            None => match object_at(start, at) {
                Some(i) => (Some(i), Some("aimed")),
                None => (None, None),
            },
        },
    };
    Attribution {
        object: index.map(|i| before[i].id),
        by,
        shape: index.and_then(|i| {
            ShapeKind::try_from(before[i].shape)
                .ok()
                .map(ShapeKind::name)
        }),
        fragile: index.map(|i| before[i].flags & object_flags::FRAGILE != 0),
        order_error: index.is_some_and(|i| start.supports_any(i)),
        success: grasp && delivered.is_some(),
    }
}

/// For reading an action afterwards (RUST_LOG=duqim_planner::score=debug):
/// how each object that began within [`NEAR_HAND`] of where the action was
/// aimed moved, and how its axis turned (a push that left an object in place,
/// or rolled it back).
fn log_moved(start: &GroundTruth, now: &GroundTruth, at: DVec3) {
    if !tracing::enabled!(tracing::Level::DEBUG) {
        return;
    }
    let axis = |o: &ObjectTruth| glam::DQuat::from_array(o.pose.orientation) * DVec3::Z;
    let tilt = |a: DVec3| a.z.abs().min(1.0).acos().to_degrees();
    for o in start.objects() {
        let p0 = DVec3::from_array(o.pose.position);
        if (p0 - at).length() >= NEAR_HAND {
            continue;
        }
        let Some(n) = now.objects().iter().find(|n| n.id == o.id) else {
            continue;
        };
        let p1 = DVec3::from_array(n.pose.position);
        let (a0, a1) = (axis(o), axis(n));
        tracing::debug!(
            "object {} ({:?}) from ({:.3}, {:.3}, {:.3}) to ({:.3}, {:.3}, {:.3}), moved {:.1} mm, its axis {:.0}° then {:.0}° from vertical, ({:.3}, {:.3}, {:.3}) then ({:.3}, {:.3}, {:.3})",
            o.id,
            o.half_extents,
            p0.x,
            p0.y,
            p0.z,
            p1.x,
            p1.y,
            p1.z,
            (p1 - p0).length() * 1e3,
            tilt(a0),
            tilt(a1),
            a0.x,
            a0.y,
            a0.z,
            a1.x,
            a1.y,
            a1.z
        );
    }
}

impl GraspWatch for Scorer {
    fn reached(&mut self, phase: GraspPhase, state: &JointState) -> Result<()> {
        let truth = self.refresh()?.copied();
        if let Some(gt) = &truth {
            // For reading a failure afterwards (RUST_LOG=duqim_planner::score=debug):
            // where each object near the hand is, relative to the TCP.
            let tcp = duqim_shared::panda::tcp_pose(&state.q).translation;
            for o in gt.objects() {
                let p = DVec3::from_array(o.pose.position) - tcp;
                if p.length() < NEAR_HAND {
                    let axis = glam::DQuat::from_array(o.pose.orientation) * DVec3::Z;
                    tracing::debug!(
                        "{phase:?}: object {} ({:?}) at ({:.3}, {:.3}, {:.3}) from the TCP, its axis {:.0}° from vertical",
                        o.id,
                        o.half_extents,
                        p.x,
                        p.y,
                        p.z,
                        axis.z.abs().min(1.0).acos().to_degrees()
                    );
                }
            }
        }
        self.phases.push(PhaseSeen {
            phase,
            width: state.gripper_width,
            grasped: state.gripper_grasped != 0,
            truth,
        });
        Ok(())
    }
}

impl core::fmt::Debug for Scorer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Scorer")
            .field("score", &self.score)
            .finish_non_exhaustive()
    }
}

impl Scorer {
    /// Subscribes to ground truth under `prefix` and waits for a first message.
    pub fn open(prefix: &str, timeout: Duration) -> Result<Self> {
        let node = services::node("duqim-scorer")?;
        let truth = services::subscriber(&node, prefix, &services::GROUND_TRUTH)?;
        let mut s = Self::with(node, Some(truth));
        let t = Instant::now();
        while s.refresh()?.is_none() {
            if t.elapsed() > timeout {
                return Err(PlannerError::Timeout {
                    what: "ground truth (for scoring)",
                    seconds: t.elapsed().as_secs_f64(),
                    process: "duqim-sim",
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        s.first = s.latest;
        s.previous = s.latest;
        s.score.objects = s.latest.map_or(0, |t| t.n_objects as usize);
        Ok(s)
    }

    /// A scorer for a real cell, where no ground truth exists: actions are
    /// counted, grasp success is the gripper's own judgement (held after the
    /// lift), and the order error and the clearing figures stay unknown (0).
    pub fn unscored() -> Result<Self> {
        Ok(Self::with(services::node("duqim-scorer")?, None))
    }

    fn with(node: Node<Ipc>, truth: Option<Subscriber<Ipc, GroundTruth, ()>>) -> Self {
        Self {
            _node: node,
            truth,
            latest: None,
            first: None,
            score: EpisodeScore::default(),
            previous: None,
            began: None,
            phases: Vec::new(),
            phases_start: None,
        }
    }

    /// Whether figures come from ground truth (the simulator).
    pub fn scored(&self) -> bool {
        self.truth.is_some()
    }

    /// Reads every waiting message; the newest truth.
    pub fn refresh(&mut self) -> Result<Option<&GroundTruth>> {
        let Some(truth) = &self.truth else {
            return Ok(None);
        };
        while let Some(t) = truth.receive().map_err(ipc("ground truth receive"))? {
            self.latest = Some(*t.payload());
        }
        Ok(self.latest.as_ref())
    }

    /// Objects still in the bin (per the latest truth).
    pub fn remaining(&mut self) -> Result<usize> {
        Ok(self.refresh()?.map_or(0, |t| {
            t.objects()
                .iter()
                .filter(|o| o.flags & object_flags::IN_BIN != 0)
                .count()
        }))
    }

    /// Notes the truth as a grasp or push aimed at base-frame `at` begins.
    pub fn action_started(&mut self, at: DVec3) -> Result<()> {
        self.began = self.refresh()?.copied().map(|t| (t, at));
        self.phases.clear();
        self.phases_start = self.began.map(|(t, _)| t);
        Ok(())
    }

    /// Why the grasp that just ended (labelled `who`) failed, with the phase a
    /// guard stopped; `None` when it succeeded. A label only: the planner's
    /// decisions never read it.
    pub fn grasp_failure(
        &self,
        who: &Attribution,
        end: &AttemptEnd,
    ) -> Option<(Failure, Option<String>)> {
        let failure = classify(who.success, end, &self.phases, self.phases_start.as_ref())?;
        let phase = match end {
            AttemptEnd::Aborted { phase } => Some(phase.clone()),
            _ => None,
        };
        Some((failure, phase))
    }

    /// Labels the grasp (or push) begun last: what it moved, whether that
    /// was an order error and whether an object reached the drop-off box.
    /// `held` is the gripper's judgement. Without ground truth: unknown.
    pub fn action_ended(&mut self, held: bool, grasp: bool) -> Result<Attribution> {
        let began = self.began.take();
        let now = self.refresh()?.copied();
        if let (Some((start, at)), Some(now)) = (&began, &now) {
            log_moved(start, now, *at);
        }
        Ok(match (began, now) {
            (Some((start, at)), Some(now)) => attribute(&start, &now, at, held, grasp),
            _ => Attribution {
                object: None,
                by: None,
                shape: None,
                fragile: None,
                order_error: false,
                success: false,
            },
        })
    }

    /// Records an action, with the breakages and spills since the previous one.
    pub fn record(&mut self, mut a: ActionRecord) -> Result<()> {
        if let Some(t) = self.refresh()?.copied() {
            // The events and flags the last record saw (the episode's start
            // before any).
            let (broke, fell) = self
                .previous
                .map_or((0, 0), |p| (p.broken_events, p.fell_events));
            a.broke = t.broken_events.saturating_sub(broke);
            a.spilled = t.fell_events.saturating_sub(fell);
            if let Some(before) = &self.previous {
                a.damaged = newly_damaged(&t, Some(before));
                a.spilled_delivered = lost_from_drop_off(&t, before);
            }
            self.previous = Some(t);
        }
        match a.kind {
            ActionKind::Grasp => {
                self.score.grasp_attempts += 1;
                self.score.grasp_successes += usize::from(a.success);
                self.score.order_errors += usize::from(a.order_error);
            }
            ActionKind::Push => {
                self.score.pushes += 1;
                self.score.push_order_errors += usize::from(a.order_error);
            }
            ActionKind::View => self.score.views_added += 1,
        }
        self.score.actions.push(a);
        Ok(())
    }

    /// The action recorded last.
    pub fn last(&self) -> Option<&ActionRecord> {
        self.score.actions.last()
    }

    /// The figures at the end of the episode.
    pub fn finish(
        mut self,
        end: &str,
        robot_seconds: f64,
        wall_seconds: f64,
        guards: crate::robot::GuardCounts,
    ) -> Result<EpisodeScore> {
        self.refresh()?;
        let mut s = self.score;
        if let (Some(first), Some(last)) = (self.first, self.latest) {
            s.close(&first, self.previous.as_ref().unwrap_or(&first), &last);
        }
        s.grasp_success_pct = pct(s.grasp_successes, s.grasp_attempts);
        s.action_efficiency_pct = pct(
            s.grasp_successes,
            s.grasp_attempts + s.pushes + s.views_added,
        );
        s.order_error_pct = pct(s.order_errors, s.grasp_attempts);
        s.order_error_actions_pct = pct(
            s.order_errors + s.push_order_errors,
            s.grasp_attempts + s.pushes,
        );
        s.end = end.to_owned();
        s.robot_seconds = robot_seconds;
        s.wall_seconds = wall_seconds;
        s.guards = guards;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A board (object 0) 20 cm long with a cup (object 1) on its +x end.
    fn board_and_cup() -> GroundTruth {
        let mut t = GroundTruth::empty();
        t.n_objects = 2;
        t.objects[0].id = 0;
        t.objects[0].pose.position = [0.5, 0.0, 0.02];
        t.objects[0].half_extents = [0.10, 0.03, 0.01];
        t.objects[1].id = 1;
        t.objects[1].pose.position = [0.57, 0.0, 0.065];
        t.objects[1].half_extents = [0.03, 0.03, 0.035];
        for o in &mut t.objects[..2] {
            o.flags = object_flags::IN_BIN;
        }
        t.objects[0].shape = ShapeKind::Plate.code();
        // A glass.
        t.objects[1].shape = ShapeKind::Cylinder.code();
        t.objects[1].flags |= object_flags::FRAGILE;
        t.support[1][0] = 1;
        t
    }

    /// A pile that lost an object while it settled is not charged for it,
    /// and an object that rolls out of the drop-off box after the last
    /// record is the last action's: the actions add up to the episode.
    #[test]
    fn spills_count_from_the_episodes_start_and_late_ones_go_to_the_last_action() {
        let mut first = board_and_cup();
        first.n_objects = 3;
        first.objects[2].id = 2;
        first.objects[2].flags = object_flags::FELL;
        first.fell_events = 1;
        // The grasp delivered the cup; its record saw nothing new.
        let mut previous = first;
        previous.objects[1].flags = object_flags::CLEARED;
        let mut s = EpisodeScore {
            actions: vec![ActionRecord::new(ActionKind::Grasp)],
            ..EpisodeScore::default()
        };
        // Then the cup rolled out of the box.
        let mut last = previous;
        last.objects[1].flags = object_flags::FELL;
        last.fell_events = 2;
        s.close(&first, &previous, &last);
        assert_eq!(s.outside_at_start, vec![2]);
        assert_eq!(
            s.spilled, 1,
            "only the cup, not the object lost before the start"
        );
        assert_eq!(s.broken, 0);
        assert_eq!(s.actions[0].spilled, 1);
        assert_eq!(s.actions[0].damaged, vec![1]);
        assert_eq!(s.actions.iter().map(|a| a.spilled).sum::<u32>(), s.spilled);
        assert_eq!(
            (s.spilled_delivered, s.actions[0].spilled_delivered),
            (1, 1),
            "the cup had been delivered"
        );
        assert_eq!(s.left_in_bin, vec![0]);
        assert!(!s.completed);
    }

    #[test]
    fn every_failed_grasp_gets_the_first_reason_that_applies() {
        let start = board_and_cup();
        let seen = |phase, width: f64, grasped, truth: Option<GroundTruth>| PhaseSeen {
            phase,
            width,
            grasped,
            truth,
        };
        let (c, l, d) = (
            GraspPhase::Closed,
            GraspPhase::Lifted,
            GraspPhase::AtDropOff,
        );
        let held = |p| seen(p, 0.03, true, Some(start));
        let empty = |p| seen(p, 0.0, false, Some(start));
        let run = AttemptEnd::Ran;
        let of =
            |end: &AttemptEnd, phases: &[PhaseSeen]| classify(false, end, phases, Some(&start));
        // A success has no reason, whatever the hand said.
        assert_eq!(classify(true, &run, &[empty(c)], Some(&start)), None);
        let aborted = AttemptEnd::Aborted {
            phase: "lift".into(),
        };
        assert_eq!(of(&aborted, &[held(c)]), Some(Failure::Aborted));
        assert_eq!(of(&AttemptEnd::Blocked, &[]), Some(Failure::Blocked));
        // The phase a blocked grasp reports is only heard, never read as a grasp.
        assert_eq!(
            of(&AttemptEnd::Blocked, &[empty(GraspPhase::Stopped)]),
            Some(Failure::Blocked)
        );
        assert_eq!(of(&run, &[empty(c), empty(l)]), Some(Failure::Missed));
        // Grasped flag set but the fingers met: nothing between them.
        assert_eq!(
            of(&run, &[seen(c, 0.001, true, None)]),
            Some(Failure::Missed)
        );
        assert_eq!(of(&run, &[held(c), empty(l)]), Some(Failure::SlippedInLift));
        assert_eq!(
            of(&run, &[held(c), held(l), empty(d)]),
            Some(Failure::DroppedInCarry)
        );
        assert_eq!(
            of(&run, &[held(c), held(l), held(d)]),
            Some(Failure::OutsideBox)
        );
        // Board and cup both rose 5 cm in the lift: the neighbour came too.
        let mut up = start;
        up.objects[0].pose.position[2] += 0.05;
        up.objects[1].pose.position[2] += 0.05;
        assert_eq!(
            of(&run, &[held(c), seen(l, 0.03, true, Some(up)), held(d)]),
            Some(Failure::NeighbourLifted)
        );
        // One object rising is the grasp itself.
        let mut one = start;
        one.objects[1].pose.position[2] += 0.05;
        assert_eq!(
            of(&run, &[held(c), seen(l, 0.03, true, Some(one)), held(d)]),
            Some(Failure::OutsideBox)
        );
        // Without ground truth (a real cell) the hand's story alone.
        assert_eq!(
            classify(false, &run, &[held(c), empty(l)], None),
            Some(Failure::SlippedInLift)
        );
    }

    #[test]
    fn a_support_grasped_at_its_free_end_is_an_order_error_though_its_centre_is_far() {
        let start = board_and_cup();
        // The fingers close on the board 8 cm from its centre: no object
        // centre lies within 5 cm, yet the board is what they hold.
        let at = DVec3::new(0.42, 0.0, 0.02);
        let mut now = start;
        now.objects[0].flags = object_flags::CLEARED;
        now.objects[0].pose.position = [0.25, 0.45, 0.02];
        // The cup slid off and fell over in the bin.
        now.objects[1].pose.position = [0.62, 0.03, 0.04];
        let a = attribute(&start, &now, at, true, true);
        assert_eq!(a.object, Some(0));
        assert_eq!(a.by, Some("delivered"));
        assert!(a.order_error && a.success);
    }

    #[test]
    fn a_held_object_dropped_on_the_way_is_the_one_carried_furthest() {
        let start = board_and_cup();
        // Aimed at the cup's edge, but the gripper lifted the board and lost it.
        let at = DVec3::new(0.545, 0.0, 0.06);
        let mut now = start;
        now.objects[0].pose.position = [0.40, 0.25, 0.0];
        now.objects[0].flags = object_flags::FELL;
        now.objects[1].pose.position = [0.575, 0.0, 0.06];
        let a = attribute(&start, &now, at, true, true);
        assert_eq!((a.object, a.by), (Some(0), Some("carried")));
        assert_eq!((a.shape, a.fragile), (Some("plate"), Some(false)));
        assert!(a.order_error && !a.success);
        // Not held: the grasp is judged on the object it aimed at, the
        // topmost under the fingers (the cup, which supports nothing).
        let a = attribute(&start, &now, at, false, true);
        assert_eq!((a.object, a.by), (Some(1), Some("aimed")));
        assert_eq!((a.shape, a.fragile), (Some("cylinder"), Some(true)));
        assert!(!a.order_error && !a.success);
    }

    #[test]
    fn pushes_and_misses_are_labelled_by_what_was_under_the_fingers() {
        let start = board_and_cup();
        let a = attribute(&start, &start, DVec3::new(0.45, 0.0, 0.02), false, false);
        assert_eq!((a.object, a.order_error, a.success), (Some(0), true, false));
        // Nothing within 3 cm of the point: no object, no order error.
        let a = attribute(&start, &start, DVec3::new(0.5, 0.15, 0.02), false, true);
        assert_eq!((a.object, a.by, a.order_error), (None, None, false));
        // A push never delivers, even if something reached the box meanwhile.
        let mut now = start;
        now.objects[1].flags = object_flags::CLEARED;
        assert!(!attribute(&start, &now, DVec3::new(0.45, 0.0, 0.02), false, false).success);
    }
}
