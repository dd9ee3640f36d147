//! One bin-clearing episode: observe, decide (Alg. 1), view and fuse, or grasp
//! and carry to the drop-off box, until perception sees an empty bin or the
//! failure state (10 consecutive failed grasps) is reached. The loop decides;
//! the motions are the skills in [`crate::skills`].

use std::time::{Duration, Instant};

use duqim_shared::adjacency::{Adjacency, Association, Posterior};
use duqim_shared::msg::{
    ActionKind, GraspCandidate, GripperAction, PlannerAction, SceneEstimate, action_flags,
};
use duqim_shared::panda::limits::GRIPPER_MAX_WIDTH;
use glam::DVec3;

use crate::association::associate;
use crate::decision::{Decision, DecisionConfig, Policy, decide};
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::score::{ActionRecord, AttemptEnd, Attribution, EpisodeScore, Scorer};
use crate::skills::{
    EPS, GraspOutcome, MAX_PUSHES, PUSH_DISTANCE, Push, before_weak_grasp, execute_grasp,
    execute_push, push_target, recover,
};
use crate::views::{Viewpoint, best_view, candidate_views};
use crate::workcell::{Poses, Workcell};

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
    /// Hold the simulator's clock (lockstep: `duqim-sim run --planner-clock`),
    /// so that the episode repeats exactly at any load.
    pub planner_clock: bool,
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
            planner_clock: false,
        }
    }
}

fn positions(s: &SceneEstimate) -> Vec<Option<DVec3>> {
    (0..s.n_objects as usize)
        .map(|i| {
            s.position(i)
                .map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into()))
        })
        .collect()
}

/// Whether `g` is nearly the grasp at `at` closing along `closing`: the same
/// place within 1.5 cm and the same closing direction within 25°.
fn same_grasp(g: &GraspCandidate, at: DVec3, closing: DVec3) -> bool {
    let p = g.pose.to_affine();
    let d = p.translation - at;
    (d.x * d.x + d.y * d.y).sqrt() < 0.015 && p.matrix3.y_axis.dot(closing).abs() > 0.9
}

/// Candidates with the quality of any that repeat a recent failure cut to a
/// third. A blocked grasp is among them and is not ruled out: on the dev seeds
/// (300–309) ruling it out until the bin changed removed the blocked attempts
/// but cleared 5 of 10 piles instead of 7 (a look later often offers it again
/// on a pile that has settled).
fn penalised(grasps: &[GraspCandidate], failed: &[(DVec3, DVec3)]) -> Vec<GraspCandidate> {
    grasps
        .iter()
        .map(|g| {
            // Each earlier failure of nearly this grasp divides its quality by
            // three: a spot that failed twice is rarely worth a third try.
            let repeats = failed
                .iter()
                .filter(|&&(at, closing)| same_grasp(g, at, closing))
                .count();
            let mut g = *g;
            g.quality /= 3f32.powi(repeats as i32);
            g
        })
        .collect()
}

/// The last resort's decision: `policy` on the grasps as perception rated
/// them (no failure penalty), with the view budget counted as spent.
fn unpenalised(
    policy: Policy,
    a: &Adjacency,
    raw: &[GraspCandidate],
    cfg: &DecisionConfig,
) -> Decision {
    decide(policy, a, raw, cfg.max_views, cfg)
}

/// What a decision leaves to do in this round.
enum Next {
    /// Decide again on what this round now knows.
    Decide,
    /// The round is over: look at the bin afresh.
    Look,
}

/// What one round knows: the views taken since the last grasp or push, fused.
struct Round {
    scene: SceneEstimate,
    posterior: Posterior,
    positions: Vec<Option<DVec3>>,
    /// Camera positions of the views fused so far.
    observed: Vec<DVec3>,
    /// Candidate views taken (indices into the episode's views).
    used: Vec<usize>,
    /// Views taken beyond the first.
    extra: usize,
    /// This round's grasp candidates; ones the arm cannot execute drop out.
    candidates: Vec<GraspCandidate>,
    /// Robot time of the latest decision (ns).
    decided_ns: u64,
    /// The last resort (see [`Episode::last_resort`]) was taken this round.
    last_resort: bool,
}

/// One episode: the robot, the scorer and the counters that end it.
struct Episode<'a> {
    cfg: &'a EpisodeConfig,
    robot: Robot,
    scorer: Scorer,
    poses: Poses,
    views: Vec<Viewpoint>,
    /// Consecutive failed grasps (as the gripper saw them).
    failures: usize,
    /// Grasps, pushes and views so far.
    actions: usize,
    /// Consecutive looks that saw an empty bin.
    empty: usize,
    /// Consecutive rounds without a grasp or a push.
    no_grasp: usize,
    /// Objects carried to the drop-off box so far (as the gripper saw it).
    delivered: usize,
    /// Recent failed grasps (position, closing direction).
    failed: Vec<(DVec3, DVec3)>,
    /// Where objects were pushed from.
    pushed: Vec<DVec3>,
}

impl<'a> Episode<'a> {
    fn open(cfg: &'a EpisodeConfig) -> Result<Self> {
        let mut robot = Robot::open(&cfg.prefix)?;
        robot.timeout = cfg.timeout;
        if cfg.planner_clock {
            robot.hold_clock()?;
        }
        let scorer = if cfg.scored {
            Scorer::open(&cfg.prefix, cfg.timeout)?
        } else {
            Scorer::unscored()?
        };
        let poses = Poses::new(&cfg.cell)?;
        let views = if cfg.policy.is_duqim() {
            candidate_views(&cfg.cell)
        } else {
            Vec::new()
        };
        Ok(Self {
            cfg,
            robot,
            scorer,
            poses,
            views,
            failures: 0,
            actions: 0,
            empty: 0,
            no_grasp: 0,
            delivered: 0,
            failed: Vec::new(),
            pushed: Vec::new(),
        })
    }

    /// Why the episode ends before another look, if it does.
    fn limit_reached(&self) -> Option<String> {
        if self.failures >= self.cfg.max_failures {
            return Some(format!("{} consecutive failed grasps", self.failures));
        }
        if self.actions >= self.cfg.max_actions {
            return Some(format!("action limit ({})", self.cfg.max_actions));
        }
        (self.no_grasp >= 3).then(|| "no graspable object in three rounds".to_owned())
    }

    /// Looks at the bin and decides until a grasp or push ends the round;
    /// `Some(reason)` when the episode ends instead.
    fn round(&mut self) -> Result<Option<String>> {
        let scene = self.robot.capture()?;
        if scene.n_objects == 0 {
            self.empty += 1;
            return Ok((self.empty >= 2).then(|| "bin empty".to_owned()));
        }
        self.empty = 0;
        let mut round = Round {
            posterior: Posterior::from_view(&scene.adjacency()?),
            positions: positions(&scene),
            observed: vec![scene.camera_pose.to_affine().translation],
            used: Vec::new(),
            extra: 0,
            candidates: penalised(scene.grasps(), &self.failed),
            decided_ns: 0,
            last_resort: false,
            scene,
        };
        loop {
            let a = round.posterior.adjacency();
            round.decided_ns = self.robot.robot_ns();
            let next = match decide(
                self.cfg.policy,
                &a,
                &round.candidates,
                round.extra,
                &self.cfg.decision,
            ) {
                Decision::View { h_max } => self.view(&mut round, &a, h_max)?,
                Decision::Grasp {
                    grasp,
                    p_safe,
                    h_max,
                    forced,
                } => match self.weak(&round, &grasp) {
                    Some(push) => self.push(&mut round, Some(push))?,
                    None => self.grasp(&mut round, grasp, p_safe, h_max, forced)?,
                },
                Decision::NoGrasp => self.push(&mut round, None)?,
            };
            if let Next::Look = next {
                break;
            }
        }
        if !round.used.is_empty() {
            self.robot.move_to(&self.poses.observe, self.cfg.speed)?;
        }
        Ok(None)
    }

    /// The message for the action just recorded (the record's last), on
    /// `belief`; the caller fills in what the kind adds.
    fn action(&self, round: &Round, kind: ActionKind, belief: &Adjacency) -> PlannerAction {
        let mut a = PlannerAction::new(self.actions.saturating_sub(1) as u64, kind, belief);
        a.decided_ns = round.decided_ns;
        a.ended_ns = self.robot.robot_ns();
        a.scene_seq = round.scene.seq;
        a.views = round.extra as u32 + 1;
        if self.cfg.policy.is_duqim() {
            a.flags |= action_flags::BELIEF_USED;
        }
        a
    }

    /// Alg. 1's view: the most informative reachable viewpoint, fused (eq. 4).
    fn view(&mut self, round: &mut Round, a: &Adjacency, h_max: f32) -> Result<Next> {
        let cfg = self.cfg;
        let scene = &round.scene;
        let size = (scene.intrinsics.cx * 2.0, scene.intrinsics.cy * 2.0);
        let Some(v) = best_view(
            &self.views,
            &round.used,
            a,
            &round.positions,
            &round.observed,
            &scene.intrinsics,
            (size.0 as u32, size.1 as u32),
        ) else {
            round.extra = cfg.decision.max_views;
            return Ok(Next::Decide);
        };
        round.used.push(v);
        tracing::info!("H_max {h_max:.3} > H_th: view {v}");
        if let Err(e) = self.robot.move_to(&self.views[v].q, cfg.speed) {
            // A view the arm could not reach this time: try another.
            tracing::warn!("view {v} failed: {e}");
            recover(&mut self.robot, &self.poses, cfg.speed, &e)?;
            return Ok(Next::Decide);
        }
        let next = self.robot.capture()?;
        let next_pos = positions(&next);
        let map = associate(&round.positions, &next_pos, cfg.gate);
        round.posterior.fuse(
            &next.adjacency()?,
            &Association::new(&map, round.posterior.len())?,
        )?;
        round.positions = next_pos;
        round
            .observed
            .push(next.camera_pose.to_affine().translation);
        round.candidates = penalised(next.grasps(), &self.failed);
        round.scene = next;
        round.extra += 1;
        self.actions += 1;
        self.scorer.record(ActionRecord::view(h_max))?;
        let mut action = self.action(round, ActionKind::View, &round.posterior.adjacency());
        action.h_max = h_max;
        action.view = v as i32;
        action.target = round.observed.last().map_or([0.0; 3], |c| c.to_array());
        self.robot.publish_action(&action)?;
        Ok(Next::Decide)
    }

    /// Alg. 1's grasp (or the baseline's): pick, carry, and judge by the gripper.
    fn grasp(
        &mut self,
        round: &mut Round,
        grasp: GraspCandidate,
        p_safe: f32,
        h_max: f32,
        forced: bool,
    ) -> Result<Next> {
        let cfg = self.cfg;
        let at = grasp.pose.to_affine().translation;
        self.scorer.action_started(at)?;
        tracing::info!(
            "grasp object {} at ({:.3}, {:.3}, {:.3}), width {:.3}, quality {:.2}, P(safe) {p_safe:.2}, H_max {h_max:.3}{}",
            grasp.object,
            at.x,
            at.y,
            at.z,
            grasp.width,
            grasp.quality,
            if forced { " (view budget spent)" } else { "" }
        );
        let (outcome, note, end) = match execute_grasp(
            &mut self.robot,
            &cfg.cell,
            &self.poses,
            &grasp,
            cfg.speed,
            self.delivered,
            &mut self.scorer,
        ) {
            Ok(o) => {
                let end = if matches!(o, GraspOutcome::Blocked(_)) {
                    AttemptEnd::Blocked
                } else {
                    AttemptEnd::Ran
                };
                (o, None, end)
            }
            Err(e @ PlannerError::Motion { .. }) => {
                // A tracking error (e.g. a collision) or a refused
                // motion mid-grasp: a failed attempt.
                tracing::warn!("grasp aborted: {e}");
                let phase = e.phase().unwrap_or("unknown").to_owned();
                recover(&mut self.robot, &self.poses, cfg.speed, &e)?;
                (
                    GraspOutcome::Empty,
                    Some(e.to_string()),
                    AttemptEnd::Aborted { phase },
                )
            }
            Err(e) => return Err(e),
        };
        if let GraspOutcome::Skipped(why) = &outcome {
            // Not an attempt: nothing moved. Decide again without it.
            tracing::warn!("grasp skipped: {why}");
            round.candidates.retain(|c| c != &grasp);
            return Ok(Next::Decide);
        }
        self.no_grasp = 0;
        // Decisions use only what the robot knows: the gripper
        // held something after the lift. Ground truth only labels.
        let held = outcome == GraspOutcome::Held;
        let who = self.scorer.action_ended(held, true)?;
        let success = if self.scorer.scored() {
            who.success
        } else {
            held
        };
        tracing::info!(
            "-> {outcome:?} (scorer: object {:?} by {:?}, in the drop-off box: {success})",
            who.object,
            who.by
        );
        if held {
            self.delivered += 1;
            self.failures = 0;
        } else {
            self.failures += 1;
            if self.failed.len() == 6 {
                self.failed.remove(0);
            }
            self.failed
                .push((at, grasp.pose.to_affine().matrix3.y_axis));
        }
        self.actions += 1;
        let who = Attribution { success, ..who };
        let failure = self.scorer.grasp_failure(&who, &end);
        if let Some((f, _)) = &failure {
            tracing::warn!("(scorer: failed: {})", f.name());
        }
        let record = ActionRecord::grasp(who, held, note, failure).aimed(at, Some(grasp.quality));
        self.scorer.record(if cfg.policy.is_duqim() {
            record.decided(h_max, p_safe, forced)
        } else {
            record
        })?;
        let mut action = self.action(round, ActionKind::Grasp, &round.posterior.adjacency());
        action.object = grasp.object;
        // The baseline decides without P(¬ε) (NaN): record the belief's value.
        action.p_safe = if p_safe.is_finite() {
            p_safe
        } else {
            usize::try_from(grasp.object)
                .map_or(0.0, |i| action.safe().get(i).copied().unwrap_or(0.0))
        };
        if h_max.is_finite() {
            action.h_max = h_max;
        }
        action.grasp = grasp;
        action.target = at.to_array();
        if forced {
            action.flags |= action_flags::FORCED;
        }
        if held {
            action.flags |= action_flags::HELD;
        }
        self.robot.publish_action(&action)?;
        if let Some(last) = self.scorer.last()
            && last.broke + last.spilled > 0
        {
            tracing::info!(
                "(scorer: {} broken, {} spilled during it: objects {:?}; grasped {:?})",
                last.broke,
                last.spilled,
                last.damaged,
                last.object
            );
        }
        Ok(Next::Look)
    }

    /// With no usable grasp and no push left, the policy's choice among this
    /// view's grasps as perception rated them, before earlier failures cut
    /// their quality ([`penalised`]): a grasp that failed once is better than
    /// ending the episode with the object in the bin (dev seed 316, run 1,
    /// ended with three objects whose grasps the penalty had put below
    /// q_th). Once a round, and no more views.
    fn last_resort(&mut self, round: &mut Round) -> Result<Option<Next>> {
        if round.last_resort {
            return Ok(None);
        }
        round.last_resort = true;
        let cfg = self.cfg;
        let a = round.posterior.adjacency();
        match unpenalised(cfg.policy, &a, round.scene.grasps(), &cfg.decision) {
            Decision::Grasp {
                grasp,
                p_safe,
                h_max,
                forced,
            } => {
                tracing::info!(
                    "no grasp and no push left: the best grasp before earlier failures' penalty"
                );
                self.grasp(round, grasp, p_safe, h_max, forced).map(Some)
            }
            _ => Ok(None),
        }
    }

    /// The push to make instead of `grasp`, a weak grasp on an object by a
    /// wall (see [`before_weak_grasp`]), while pushes are left.
    fn weak(&self, round: &Round, grasp: &GraspCandidate) -> Option<Push> {
        let index = usize::try_from(grasp.object).ok()?;
        (self.pushed.len() < MAX_PUSHES)
            .then(|| {
                before_weak_grasp(
                    index,
                    grasp.quality,
                    self.cfg.decision.push_below,
                    &round.positions,
                    &self.cfg.cell.bin,
                    &self.pushed,
                )
            })
            .flatten()
    }

    /// Slides `chosen` (a weak grasp's object), or with no grasp at all an
    /// object that lies against a wall away from it, and looks again.
    fn push(&mut self, round: &mut Round, chosen: Option<Push>) -> Result<Next> {
        let cfg = self.cfg;
        let weak = chosen.is_some();
        let target = chosen.or_else(|| {
            (self.pushed.len() < MAX_PUSHES)
                .then(|| push_target(&round.positions, &cfg.cell.bin, &self.pushed))
                .flatten()
        });
        let Some(Push {
            index,
            top: p,
            away,
        }) = target
        else {
            if let Some(next) = self.last_resort(round)? {
                return Ok(next);
            }
            tracing::info!(
                "no grasp for any of the {} objects seen, and no push ({} of {MAX_PUSHES} made; none of the objects left lies within reach of a wall or each was pushed twice)",
                round.positions.iter().flatten().count(),
                self.pushed.len()
            );
            self.no_grasp += 1;
            return Ok(Next::Look);
        };
        self.pushed.push(p);
        self.scorer.action_started(p)?;
        tracing::info!(
            "{}: push the object at ({:.3}, {:.3}, {:.3}) by {PUSH_DISTANCE} m along ({:.2}, {:.2})",
            if weak {
                "a weak grasp by a wall"
            } else {
                "no grasp"
            },
            p.x,
            p.y,
            p.z,
            away.x,
            away.y
        );
        let note = match execute_push(&mut self.robot, &cfg.cell, &self.poses, p, away, cfg.speed) {
            Ok(None) => None,
            Ok(Some(why)) => {
                tracing::warn!("push skipped: {why}");
                return Ok(Next::Decide);
            }
            Err(e @ PlannerError::Motion { .. }) => {
                tracing::warn!("push aborted: {e}");
                recover(&mut self.robot, &self.poses, cfg.speed, &e)?;
                Some(e.to_string())
            }
            Err(e) => return Err(e),
        };
        self.actions += 1;
        let who = self.scorer.action_ended(false, false)?;
        let cause = if weak { "weak_grasp" } else { "no_grasp" };
        self.scorer
            .record(ActionRecord::push(who, note).aimed(p, None).because(cause))?;
        let mut action = self.action(round, ActionKind::Push, &round.posterior.adjacency());
        action.object = index as i32;
        action.target = p.to_array();
        action.direction = away.to_array();
        self.robot.publish_action(&action)?;
        Ok(Next::Look)
    }
}

/// Runs one episode against the processes under `cfg.prefix`.
pub fn run_episode(cfg: &EpisodeConfig) -> Result<EpisodeScore> {
    cfg.decision.validate()?;
    let wall = Instant::now();
    let mut ep = Episode::open(cfg)?;
    let t0 = ep.robot.state()?.stamp_ns;
    ep.robot
        .hand(GripperAction::Move, GRIPPER_MAX_WIDTH, 0.0, EPS)?;
    ep.robot.move_to(&ep.poses.observe, cfg.speed)?;
    let end = loop {
        if let Some(end) = ep.limit_reached() {
            break end;
        }
        if let Some(end) = ep.round()? {
            break end;
        }
    };
    let robot_s = ep.robot.state()?.stamp_ns.saturating_sub(t0) as f64 * 1e-9;
    let guards = ep.robot.guards()?;
    ep.scorer
        .finish(&end, robot_s, wall.elapsed().as_secs_f64(), guards)
}

#[cfg(test)]
mod tests {
    use super::*;
    use duqim_shared::msg::Pose;
    use glam::{DAffine3, DMat3};

    /// A top-down grasp at (x, y) closing along `closing` (horizontal).
    fn grasp(x: f64, y: f64, closing: DVec3, quality: f32) -> GraspCandidate {
        let z = DVec3::NEG_Z;
        let m = DMat3::from_cols(closing.cross(z), closing, z);
        GraspCandidate {
            pose: Pose::from_affine(&DAffine3::from_mat3_translation(m, DVec3::new(x, y, 0.05))),
            quality,
            width: 0.04,
            ..GraspCandidate::default()
        }
    }

    #[test]
    fn a_failed_grasp_costs_a_third_of_its_quality_for_each_failure() {
        let here = grasp(0.5, 0.0, DVec3::X, 0.9);
        // 1 cm away, 10° off: the same grasp.
        let a = 10f64.to_radians();
        let again = grasp(0.51, 0.0, DVec3::new(a.cos(), a.sin(), 0.0), 0.9);
        // Across the first: another grasp at the same place.
        let across = grasp(0.5, 0.0, DVec3::Y, 0.8);
        let elsewhere = grasp(0.6, 0.1, DVec3::X, 0.7);
        let spot = (DVec3::new(0.5, 0.0, 0.05), DVec3::X);
        let kept = penalised(&[here, again, across, elsewhere], &[spot, spot]);
        let q: Vec<f32> = kept.iter().map(|g| g.quality).collect();
        let want = [0.1, 0.1, 0.8, 0.7];
        assert_eq!(q.len(), want.len());
        for (got, want) in q.iter().zip(want) {
            assert!(
                (got - want).abs() < 1e-6,
                "two failures cost a ninth: {q:?}"
            );
        }
    }

    #[test]
    fn the_last_resort_finds_the_grasp_the_penalty_put_below_q_th_and_never_views() {
        let cfg = DecisionConfig::default();
        // One object, nothing on it; its only grasp failed once nearby.
        let a = Adjacency::from_slice(1, &[0.0]).unwrap();
        let weak = GraspCandidate {
            object: 0,
            ..grasp(0.5, 0.0, DVec3::X, 0.07)
        };
        let spot = (DVec3::new(0.5, 0.0, 0.05), DVec3::X);
        for policy in [Policy::Baseline, Policy::Duqim] {
            let cut = penalised(&[weak], &[spot]);
            assert_eq!(decide(policy, &a, &cut, 0, &cfg), Decision::NoGrasp);
            assert!(matches!(
                unpenalised(policy, &a, &[weak], &cfg),
                Decision::Grasp { grasp, .. } if grasp == weak
            ));
        }
        // An uncertain hierarchy: DUQIM-Net would view, but not here.
        let unsure = Adjacency::from_slice(2, &[0.0, 0.5, 0.0, 0.0]).unwrap();
        assert!(!matches!(
            unpenalised(Policy::Duqim, &unsure, &[weak], &cfg),
            Decision::View { .. }
        ));
    }
}
