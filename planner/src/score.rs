//! The SCORER: episode figures against the simulator's ground truth.
//!
//! Only this module reads ground truth, and nothing it reads feeds a
//! decision: it labels each attempt with the object actually under the
//! gripper, whether that object supported another at that moment (an order
//! error), and whether it ended in the drop-off box. Figures follow the
//! paper's Table III.

use std::time::{Duration, Instant};

use duqim_shared::msg::{GroundTruth, object_flags};
use duqim_shared::services::{self, Ipc};
use glam::DVec3;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::Serialize;

use crate::error::{PlannerError, Result, ipc};

/// One action of an episode.
#[derive(Debug, Clone, Serialize)]
pub struct ActionRecord {
    /// `grasp` or `view`.
    pub kind: &'static str,
    /// Truth id of the object under the grasp (grasps; `None` if none within 5 cm).
    pub object: Option<u32>,
    /// The object supported another when the grasp began.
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
    /// Fragile objects broken during this action (filled in by [`Scorer::record`]).
    pub broke: u32,
    /// Objects that left the bin other than into the drop-off box during it.
    pub spilled: u32,
    /// Truth ids of the objects newly broken or fallen (filled in by [`Scorer::record`]).
    pub damaged: Vec<u32>,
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
    /// successes / attempts (%).
    pub grasp_success_pct: f64,
    /// successes / (attempts + pushes + views) (%).
    pub action_efficiency_pct: f64,
    /// order errors / attempts (%).
    pub order_error_pct: f64,
    /// Objects at the start.
    pub objects: usize,
    /// Objects in the drop-off box at the end.
    pub cleared: usize,
    /// Objects still in the bin at the end.
    pub remaining: usize,
    /// Objects that fell outside both containers.
    pub spilled: u32,
    /// Fragile objects broken.
    pub broken: u32,
    /// Every object left the bin.
    pub completed: bool,
    /// Why the episode ended.
    pub end: String,
    /// Robot (simulated) seconds.
    pub robot_seconds: f64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Every action, in order.
    pub actions: Vec<ActionRecord>,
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
    /// Broken and fell events counted by the last record.
    events: (u32, u32),
    /// The truth at the last record.
    previous: Option<GroundTruth>,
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
        let truth = services::open::<GroundTruth>(&node, prefix, &services::GROUND_TRUTH)?
            .subscriber_builder()
            .create()
            .map_err(ipc("ground truth subscriber"))?;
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
        s.events = s
            .latest
            .map_or((0, 0), |t| (t.broken_events, t.fell_events));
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
            events: (0, 0),
            previous: None,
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

    /// Labels a grasp about to start at base-frame `at`: (object id, order error).
    pub fn grasp_started(&mut self, at: DVec3) -> Result<(Option<u32>, bool)> {
        let Some(t) = self.refresh()?.copied() else {
            return Ok((None, false));
        };
        let best = t
            .objects()
            .iter()
            .enumerate()
            .filter(|(_, o)| o.flags & object_flags::IN_BIN != 0)
            .map(|(i, o)| {
                let p = DVec3::from_array(o.pose.position);
                (i, ((p.x - at.x).powi(2) + (p.y - at.y).powi(2)).sqrt(), p.z)
            })
            .filter(|&(_, d, _)| d < 0.05)
            // Under the fingers, the topmost object is the one grasped.
            .max_by(|a, b| a.2.total_cmp(&b.2));
        Ok(match best {
            Some((i, _, _)) => (Some(t.objects[i].id), t.supports_any(i)),
            None => (None, false),
        })
    }

    /// Whether object `id` is in the drop-off box now.
    pub fn cleared(&mut self, id: u32) -> Result<bool> {
        Ok(self.refresh()?.is_some_and(|t| {
            t.objects()
                .iter()
                .any(|o| o.id == id && o.flags & object_flags::CLEARED != 0)
        }))
    }

    /// Records an action, with the breakages and spills since the previous one.
    pub fn record(&mut self, mut a: ActionRecord) -> Result<()> {
        if let Some(t) = self.refresh()?.copied() {
            a.broke = t.broken_events.saturating_sub(self.events.0);
            a.spilled = t.fell_events.saturating_sub(self.events.1);
            self.events = (t.broken_events, t.fell_events);
            let bad = object_flags::BROKEN | object_flags::FELL;
            if let Some(before) = &self.previous {
                a.damaged = t
                    .objects()
                    .iter()
                    .zip(before.objects())
                    .filter(|(now, was)| now.flags & bad & !was.flags != 0)
                    .map(|(now, _)| now.id)
                    .collect();
            }
            self.previous = Some(t);
        }
        match a.kind {
            "grasp" => {
                self.score.grasp_attempts += 1;
                self.score.grasp_successes += usize::from(a.success);
                self.score.order_errors += usize::from(a.order_error);
            }
            "push" => self.score.pushes += 1,
            _ => self.score.views_added += 1,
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
    ) -> Result<EpisodeScore> {
        self.refresh()?;
        let mut s = self.score;
        if let Some(t) = self.latest {
            let objs = t.objects();
            s.cleared = objs
                .iter()
                .filter(|o| o.flags & object_flags::CLEARED != 0)
                .count();
            s.remaining = objs
                .iter()
                .filter(|o| o.flags & object_flags::IN_BIN != 0)
                .count();
            s.spilled = t.fell_events;
            s.broken = t.broken_events;
            s.completed = s.remaining == 0;
        }
        s.grasp_success_pct = pct(s.grasp_successes, s.grasp_attempts);
        s.action_efficiency_pct = pct(
            s.grasp_successes,
            s.grasp_attempts + s.pushes + s.views_added,
        );
        s.order_error_pct = pct(s.order_errors, s.grasp_attempts);
        s.end = end.to_owned();
        s.robot_seconds = robot_seconds;
        s.wall_seconds = wall_seconds;
        Ok(s)
    }
}
