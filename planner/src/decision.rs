//! Action selection (Alg. 1, Sec. IV-B) and the grasp-quality-only baseline.
//!
//! From the (fused) adjacency matrix: P(¬ε_i) (eq. 3) and H_max (eq. 7). If
//! H_max ≤ H_th the robot grasps: the best-quality candidate on an object
//! that is safe to grasp (P(¬ε_i) ≥ `safe_threshold`); otherwise it takes
//! another view. After `max_views` extra views without certainty it grasps
//! the safest object anyway (the paper views until certain; a bound keeps an
//! episode finite). The baseline ignores the hierarchy: best quality, never a view.
//! A second rule, one step beyond the paper (`duqim-target`), asks for
//! certainty only about the object it is about to grasp: it grasps when the
//! binary entropy of that object's P(¬ε) is at most H_th, and views otherwise,
//! so an uncertain relation elsewhere in the bin costs no view.

use duqim_shared::adjacency::Adjacency;
use duqim_shared::msg::GraspCandidate;

/// Which policy decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Policy {
    /// DUQIM-Net: hierarchy-aware, multi-view; Alg. 1's H_max over all objects.
    Duqim,
    /// DUQIM-Net with the target rule: the entropy of the chosen object's P(¬ε).
    #[serde(rename = "duqim-target")]
    DuqimTarget,
    /// Grasp quality only (the paper's GR-ConvNet baseline).
    Baseline,
}

impl Policy {
    /// Whether the policy reasons about the hierarchy (takes views, records H_max).
    pub fn is_duqim(self) -> bool {
        matches!(self, Self::Duqim | Self::DuqimTarget)
    }
}

/// Thresholds of the decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionConfig {
    /// H_th (nats); the paper's 0.45.
    pub h_th: f32,
    /// An object is safe to grasp when P(¬ε_i) is at least this.
    pub safe_threshold: f32,
    /// Grasp candidates below this quality are ignored (q_th).
    pub q_th: f32,
    /// Extra views per decision before grasping the safest object regardless.
    pub max_views: usize,
    /// A chosen grasp below this quality on an object within reach of a wall
    /// is preceded by a push away from it (twice at most from one place);
    /// 0 never pushes before a grasp.
    pub push_below: f32,
}

/// [`DecisionConfig::push_below`]'s default: off. On the random dev seeds
/// 300–319, 0.2 (where grasps by a wall failed more often than not) left grasp
/// success and deliveries as they were and cleared fewer piles
/// (`results/grasp_changes.md`, "a push before a weak grasp"); the option
/// stays to reproduce that row and to try it on other cells.
pub const PUSH_BELOW: f32 = 0.0;

impl Default for DecisionConfig {
    fn default() -> Self {
        Self {
            h_th: 0.45,
            safe_threshold: 0.5,
            q_th: duqim_shared::grasp::Q_TH,
            max_views: 3,
            push_below: PUSH_BELOW,
        }
    }
}

impl DecisionConfig {
    /// Rejects thresholds outside their ranges.
    pub fn validate(&self) -> crate::error::Result<()> {
        let ln2 = core::f32::consts::LN_2;
        if !(0.0..=ln2).contains(&self.h_th) {
            return Err(crate::error::PlannerError::Config(format!(
                "H_th {} must be in [0, ln 2 = {ln2:.3}] nats",
                self.h_th
            )));
        }
        for (what, v) in [
            ("safe threshold", self.safe_threshold),
            ("q_th", self.q_th),
            ("push-below quality", self.push_below),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(crate::error::PlannerError::Config(format!(
                    "{what} {v} must be in [0, 1]"
                )));
            }
        }
        Ok(())
    }
}

/// What to do next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Grasp with this candidate.
    Grasp {
        /// The candidate (its `object` indexes the current matrix).
        grasp: GraspCandidate,
        /// P(¬ε) of the object grasped.
        p_safe: f32,
        /// H_max when deciding.
        h_max: f32,
        /// True when the view budget forced the grasp above H_th.
        forced: bool,
    },
    /// Take another view.
    View {
        /// H_max when deciding.
        h_max: f32,
    },
    /// No usable grasp candidate (nothing seen, or nothing fits the hand).
    NoGrasp,
}

/// Binary entropy (nats) of a probability, as eq. 7 takes it per object.
fn binary_entropy(p: f32) -> f32 {
    let h = |x: f32| if x > 0.0 { -x * x.ln() } else { 0.0 };
    h(p) + h(1.0 - p)
}

/// P(¬ε_i) and H_max of `a` (H_max 0 without objects).
pub fn hierarchy(a: &Adjacency) -> ([f32; duqim_shared::MAX_OBJECTS], f32) {
    let p = a.safe_grasp_probs();
    let h = a.max_entropy().map_or(0.0, |(_, h)| h);
    (p, h)
}

/// Alg. 1's switch for `policy` after `views` extra views in this decision.
pub fn decide(
    policy: Policy,
    a: &Adjacency,
    grasps: &[GraspCandidate],
    views: usize,
    cfg: &DecisionConfig,
) -> Decision {
    let usable = |g: &&GraspCandidate| {
        g.quality >= cfg.q_th && g.object >= 0 && (g.object as usize) < a.len()
    };
    let best = |filter: &dyn Fn(&GraspCandidate) -> bool| {
        grasps
            .iter()
            .filter(usable)
            .filter(|g| filter(g))
            .max_by(|x, y| x.quality.total_cmp(&y.quality))
            .copied()
    };
    match policy {
        Policy::Baseline => match best(&|_| true) {
            Some(g) => Decision::Grasp {
                grasp: g,
                p_safe: f32::NAN,
                h_max: f32::NAN,
                forced: false,
            },
            None => Decision::NoGrasp,
        },
        Policy::Duqim | Policy::DuqimTarget => {
            // Nothing to grasp anywhere (an empty bin with a few false
            // detections): views would not change that.
            if a.is_empty() || !grasps.iter().any(|g| usable(&g)) {
                return Decision::NoGrasp;
            }
            let (p, h_max) = hierarchy(a);
            let views_left = views < cfg.max_views;
            let chosen = best(&|g| p[g.object as usize] >= cfg.safe_threshold);
            let certain = match (policy, chosen) {
                // The target rule: certainty about the object to be grasped.
                (Policy::DuqimTarget, Some(g)) => binary_entropy(p[g.object as usize]) <= cfg.h_th,
                _ => h_max <= cfg.h_th,
            };
            if !certain && views_left {
                return Decision::View { h_max };
            }
            if let Some(g) = chosen {
                return Decision::Grasp {
                    grasp: g,
                    p_safe: p[g.object as usize],
                    h_max,
                    forced: !certain,
                };
            }
            // Nothing safe has a grasp: one more look (another angle may show
            // a grasp on it), then the safest object that has one. More views
            // would not change a certain hierarchy.
            if views_left && (!certain || views == 0) {
                return Decision::View { h_max };
            }
            let mut objects: Vec<usize> = (0..a.len()).collect();
            objects.sort_by(|&i, &j| p[j].total_cmp(&p[i]));
            match objects
                .into_iter()
                .find_map(|i| best(&|g| g.object as usize == i))
            {
                Some(g) => Decision::Grasp {
                    grasp: g,
                    p_safe: p[g.object as usize],
                    h_max,
                    forced: true,
                },
                None => Decision::NoGrasp,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(object: i32, quality: f32) -> GraspCandidate {
        GraspCandidate {
            object,
            quality,
            width: 0.04,
            ..GraspCandidate::default()
        }
    }

    #[test]
    fn the_target_rule_grasps_a_certain_object_beside_an_uncertain_pair() {
        // Object 0 is certainly free; 1 and 2 may rest on each other (0.5).
        let a = Adjacency::from_fn(3, |i, j| match (i, j) {
            (1, 2) | (2, 1) => 0.5,
            _ => 0.001,
        })
        .unwrap();
        let grasps = [grasp(0, 0.9), grasp(1, 0.8)];
        let cfg = DecisionConfig::default();
        // The paper's rule: H_max over all objects is high, so it views.
        assert!(matches!(
            decide(Policy::Duqim, &a, &grasps, 0, &cfg),
            Decision::View { .. }
        ));
        // The target rule: object 0's own P(¬ε) is certain, so it grasps it.
        match decide(Policy::DuqimTarget, &a, &grasps, 0, &cfg) {
            Decision::Grasp { grasp, forced, .. } => {
                assert_eq!(grasp.object, 0);
                assert!(!forced);
            }
            d => panic!("{d:?}"),
        }
        // With only the uncertain object to grasp, the target rule views too.
        assert!(matches!(
            decide(Policy::DuqimTarget, &a, &[grasp(1, 0.8)], 0, &cfg),
            Decision::View { .. }
        ));
        assert!(binary_entropy(0.5) > 0.69 && binary_entropy(1.0) == 0.0);
    }

    /// 0 rests on 1, 1 rests on 2 (a certain three-stack).
    fn certain_stack() -> Adjacency {
        Adjacency::from_fn(3, |i, j| if j == i + 1 { 0.99 } else { 0.01 }).unwrap()
    }

    #[test]
    fn certain_matrix_grasps_the_top_object_even_if_a_lower_one_grasps_better() {
        let grasps = [grasp(2, 0.9), grasp(1, 0.8), grasp(0, 0.4)];
        let d = decide(
            Policy::Duqim,
            &certain_stack(),
            &grasps,
            0,
            &DecisionConfig::default(),
        );
        match d {
            Decision::Grasp {
                grasp,
                p_safe,
                h_max,
                forced,
            } => {
                assert_eq!(grasp.object, 0);
                assert!(p_safe > 0.95);
                assert!(h_max <= 0.45);
                assert!(!forced);
            }
            other => panic!("{other:?}"),
        }
        // The baseline takes the best quality: the bottom object.
        let b = decide(
            Policy::Baseline,
            &certain_stack(),
            &grasps,
            0,
            &DecisionConfig::default(),
        );
        assert!(matches!(b, Decision::Grasp { grasp, .. } if grasp.object == 2));
    }

    #[test]
    fn uncertain_matrix_asks_for_a_view_until_the_budget_is_spent() {
        // Whether 0 rests on 1 is a coin toss.
        let a = Adjacency::from_fn(2, |i, j| if (i, j) == (0, 1) { 0.5 } else { 0.3 }).unwrap();
        let grasps = [grasp(0, 0.9), grasp(1, 0.9)];
        let cfg = DecisionConfig::default();
        for views in 0..cfg.max_views {
            assert!(
                matches!(decide(Policy::Duqim, &a, &grasps, views, &cfg), Decision::View { h_max } if h_max > 0.45)
            );
        }
        let d = decide(Policy::Duqim, &a, &grasps, cfg.max_views, &cfg);
        assert!(matches!(d, Decision::Grasp { forced: true, .. }), "{d:?}");
        // The baseline never views.
        assert!(matches!(
            decide(Policy::Baseline, &a, &grasps, 0, &cfg),
            Decision::Grasp { .. }
        ));
    }

    #[test]
    fn low_quality_and_foreign_grasps_are_ignored() {
        let grasps = [grasp(0, 0.01), grasp(7, 0.9), grasp(-1, 0.9)];
        let cfg = DecisionConfig::default();
        assert_eq!(
            decide(Policy::Baseline, &certain_stack(), &grasps, 0, &cfg),
            Decision::NoGrasp
        );
        // DUQIM does not look around for grasps when none is usable at all,
        // not even with an uncertain matrix (an empty bin, false detections).
        let unsure = Adjacency::from_fn(3, |_, _| 0.5).unwrap();
        for (a, views) in [(certain_stack(), 0), (certain_stack(), 3), (unsure, 0)] {
            assert_eq!(
                decide(Policy::Duqim, &a, &grasps, views, &cfg),
                Decision::NoGrasp
            );
        }
        assert_eq!(
            decide(Policy::Duqim, &Adjacency::default(), &grasps, 0, &cfg),
            Decision::NoGrasp
        );
    }

    #[test]
    fn no_graspable_safe_object_means_one_more_view_then_the_safest_graspable_one() {
        // 0 on 1 (0.9), 1 on 2 (0.99): P(¬ε) ≈ 0.98, 0.099, 0.0099; all certain.
        let a = Adjacency::from_fn(3, |i, j| match (i, j) {
            (0, 1) => 0.9,
            (1, 2) => 0.99,
            _ => 0.01,
        })
        .unwrap();
        let grasps = [grasp(2, 0.9), grasp(1, 0.7)];
        let cfg = DecisionConfig::default();
        assert!(
            matches!(decide(Policy::Duqim, &a, &grasps, 0, &cfg), Decision::View { h_max } if h_max <= 0.45)
        );
        // Certain: one look is enough, the second decision grasps.
        for views in [1, cfg.max_views] {
            let d = decide(Policy::Duqim, &a, &grasps, views, &cfg);
            assert!(
                matches!(d, Decision::Grasp { grasp, forced: true, .. } if grasp.object == 1),
                "{d:?}"
            );
        }
    }

    #[test]
    fn thresholds_are_validated() {
        assert!(
            DecisionConfig {
                h_th: 0.8,
                ..DecisionConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            DecisionConfig {
                q_th: -0.1,
                ..DecisionConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            DecisionConfig {
                push_below: f32::NAN,
                ..DecisionConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(DecisionConfig::default().validate().is_ok());
    }
}
