//! Planner → anyone who listens (the recorder): each action the planner took,
//! with what it knew when it chose it.
//!
//! One message per action the episode record counts, in the record's order
//! (`seq` is the action's index there), published when the action ends. The
//! planner does not read it back and no process decides on it: it exists so
//! that a recording can show the belief (the fused matrix of eq. 4, P(¬ε) of
//! eq. 3, H_max of eq. 7) beside the action it led to.

use iceoryx2::prelude::ZeroCopySend;

use super::{GraspCandidate, assert_layout, wire_enum};
use crate::MAX_OBJECTS;
use crate::adjacency::Adjacency;
use crate::error::{Error, Result};
use crate::validate;

wire_enum! {
    /// What the planner did.
    ActionKind {
        /// Moved the camera to another viewpoint and fused what it saw (Alg. 1's view).
        View = 1,
        /// Grasped, lifted and carried an object to the drop-off box.
        Grasp = 2,
        /// Slid an object with the closed fingers (no grasp was found).
        Push = 3,
    }
}

/// Bits of [`PlannerAction::flags`].
pub mod action_flags {
    /// The policy decided on the belief (Alg. 1); the baseline ignores it.
    pub const BELIEF_USED: u8 = 1;
    /// The view budget was spent, so Alg. 1 grasped without `H_max ≤ H_th`.
    pub const FORCED: u8 = 2;
    /// The gripper held something after the lift (what the robot knows; not the score).
    pub const HELD: u8 = 4;
}

/// `duqim/v1/planner/action`: one action and the belief it was chosen on.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("duqim::v1::PlannerAction")]
pub struct PlannerAction {
    /// The action's index in the episode record, from 0.
    pub seq: u64,
    /// Robot time (the joint state's stamp, ns) when the action was chosen.
    pub decided_ns: u64,
    /// Robot time when it ended.
    pub ended_ns: u64,
    /// The [`SceneEstimate::seq`](super::SceneEstimate::seq) whose objects
    /// the matrix's rows index: the newest view fused.
    pub scene_seq: u64,
    /// [`ActionKind`] code.
    pub kind: u32,
    /// Objects in the belief, `≤ MAX_OBJECTS`.
    pub n_objects: u32,
    /// Views fused into the belief this round, the first included.
    pub views: u32,
    /// The object grasped or pushed (a row of the matrix); -1 for a view.
    pub object: i32,
    /// `H_max` (eq. 7, nats) of the belief the action was chosen on.
    pub h_max: f32,
    /// `P(¬ε)` of the grasped object when chosen; 0 for other actions.
    pub p_safe: f32,
    /// The candidate viewpoint moved to, -1 for other actions.
    pub view: i32,
    /// [`action_flags`] bits.
    pub flags: u8,
    /// Reserved, zero.
    pub _pad: [u8; 3],
    /// The fused matrix, `adjacency[i][j]` = P(i rests on j): after the new
    /// view for a view, the one chosen on otherwise. Top-left `n × n` valid.
    pub adjacency: [[f32; MAX_OBJECTS]; MAX_OBJECTS],
    /// `P(¬ε_i)` (eq. 3) of that matrix.
    pub safe: [f32; MAX_OBJECTS],
    /// The grasp executed (a grasp), else all zero.
    pub grasp: GraspCandidate,
    /// Base-frame point the action aimed at (m): the grasp, the push's start,
    /// the view's camera.
    pub target: [f64; 3],
    /// A push's direction in the base frame (unit), else zero.
    pub direction: [f64; 3],
}
assert_layout!(PlannerAction, size = 4424, align = 8);

/// How far a carried `P(¬ε)` may be from eq. 3 of the carried matrix: the
/// same product taken in another order differs in the last bits only.
const SAFE_TOLERANCE: f32 = 1e-5;

impl PlannerAction {
    /// Action `seq` of `kind` on the belief `belief`: the matrix, its `P(¬ε)`
    /// and `H_max` filled in, everything else zero (object and view -1).
    pub fn new(seq: u64, kind: ActionKind, belief: &Adjacency) -> Self {
        let n = belief.len();
        let mut adjacency = [[0.0; MAX_OBJECTS]; MAX_OBJECTS];
        for i in 0..n {
            adjacency[i][..n].copy_from_slice(belief.row(i));
        }
        Self {
            seq,
            decided_ns: 0,
            ended_ns: 0,
            scene_seq: 0,
            kind: kind.code(),
            n_objects: n as u32,
            views: 1,
            object: -1,
            h_max: belief.max_entropy().map_or(0.0, |(_, h)| h),
            p_safe: 0.0,
            view: -1,
            flags: 0,
            _pad: [0; 3],
            adjacency,
            safe: belief.safe_grasp_probs(),
            grasp: GraspCandidate::default(),
            target: [0.0; 3],
            direction: [0.0; 3],
        }
    }

    /// The action's kind (a corrupt code is an error).
    pub fn action_kind(&self) -> Result<ActionKind> {
        ActionKind::try_from(self.kind)
    }

    /// The matrix as the algebra's type (validated).
    pub fn belief(&self) -> Result<Adjacency> {
        Adjacency::from_rows(self.n_objects as usize, &self.adjacency)
    }

    /// The valid `P(¬ε)` entries.
    pub fn safe(&self) -> &[f32] {
        &self.safe[..(self.n_objects as usize).min(MAX_OBJECTS)]
    }

    /// Full check: a known kind, counts within capacity, every number finite,
    /// probabilities in [0, 1], `H_max` in [0, ln 2], indices in range.
    pub fn validate(&self) -> Result<()> {
        self.action_kind()?;
        let n = self.n_objects as usize;
        if n > MAX_OBJECTS {
            return Err(Error::Capacity {
                what: "action.n_objects",
                capacity: MAX_OBJECTS,
                got: n,
            });
        }
        let belief = self.belief()?;
        for &p in self.safe() {
            validate::probability("action.safe", p)?;
        }
        // `safe` is eq. 3 of the matrix, carried so that a reader of the
        // record needs no algebra; one that disagrees with it is refused.
        let derived = belief.safe_grasp_probs();
        if let Some(i) = (0..n).find(|&i| (derived[i] - self.safe[i]).abs() > SAFE_TOLERANCE) {
            return Err(Error::Inconsistent {
                what: "action.safe",
                from: "action.adjacency (eq. 3)",
                detail: format!(
                    "P(¬ε_{i}) is {} but the matrix gives {}",
                    self.safe[i], derived[i]
                ),
            });
        }
        validate::probability("action.p_safe", self.p_safe)?;
        validate::in_range(
            "action.h_max",
            f64::from(self.h_max),
            0.0,
            core::f64::consts::LN_2 + 1e-6,
        )?;
        if self.object < -1 || self.object >= n as i32 {
            return Err(Error::OutOfRange {
                what: "action.object",
                value: f64::from(self.object),
                min: -1.0,
                max: n as f64 - 1.0,
            });
        }
        self.grasp.pose.validate()?;
        validate::all_finite_f32(
            "action.grasp",
            &[self.grasp.width, self.grasp.quality, self.grasp.angle],
        )?;
        validate::all_finite("action.target", &self.target)?;
        validate::all_finite("action.direction", &self.direction)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn belief() -> Adjacency {
        // Object 0 rests on 1 with 0.9.
        Adjacency::from_fn(3, |i, j| if (i, j) == (0, 1) { 0.9 } else { 0.05 }).unwrap()
    }

    #[test]
    fn carries_the_belief_and_its_algebra() {
        let a = PlannerAction::new(4, ActionKind::View, &belief());
        a.validate().unwrap();
        assert_eq!(a.action_kind().unwrap(), ActionKind::View);
        assert_eq!(a.belief().unwrap(), belief());
        // Eq. 3: nothing rests on 1 with (1 − 0.9)(1 − 0.05).
        assert!((a.safe()[1] - 0.1 * 0.95).abs() < 1e-6, "{:?}", a.safe());
        assert_eq!(a.h_max, belief().max_entropy().unwrap().1);
        assert_eq!((a.object, a.view), (-1, -1));
    }

    #[test]
    fn refuses_what_a_corrupt_sender_could_send() {
        let good = PlannerAction::new(0, ActionKind::Grasp, &belief());
        let mut bad = good;
        bad.kind = 9;
        assert!(bad.validate().is_err());
        let mut bad = good;
        bad.n_objects = 40;
        assert!(bad.validate().unwrap_err().to_string().contains("40"));
        let mut bad = good;
        bad.adjacency[0][1] = f32::NAN;
        assert!(bad.validate().is_err());
        let mut bad = good;
        bad.h_max = f32::INFINITY;
        assert!(bad.validate().is_err());
        let mut bad = good;
        bad.object = 3;
        assert!(bad.validate().is_err());
        let mut bad = good;
        bad.target[2] = f64::NAN;
        assert!(bad.validate().is_err());
        let mut bad = good;
        bad.safe[2] = 1.5;
        assert!(bad.validate().is_err());
        // A probability, but not the matrix's.
        let mut bad = good;
        bad.safe[1] = 0.5;
        let err = bad.validate().unwrap_err().to_string();
        assert!(
            err.contains("P(¬ε_1) is 0.5") && err.contains("eq. 3"),
            "{err}"
        );
    }
}
