//! End-to-end latency of the perception–decision path, measured live: camera
//! frame captured → scene estimate published → estimate received here →
//! Alg. 1 decision made (including the next-best-view choice when it asks for
//! a view). Needs the simulator in realtime mode, where every stamp comes from
//! the same `CLOCK_MONOTONIC`.

use duqim_shared::adjacency::Posterior;
use duqim_shared::clock::monotonic_ns;
use duqim_shared::report;
use hdrhistogram::Histogram;

use crate::decision::{Decision, DecisionConfig, Policy, decide};
use crate::error::{PlannerError, Result};
use crate::robot::Robot;
use crate::views::{Viewpoint, best_view};

/// The stages of one frame's path, in ns.
#[derive(Debug)]
pub struct LatencyReport {
    /// Capture stamp → estimate published (render, publish, inference, grasps).
    pub perception: Histogram<u64>,
    /// Estimate published → received by the planner.
    pub delivery: Histogram<u64>,
    /// Received → decision made.
    pub decision: Histogram<u64>,
    /// Capture stamp → decision made.
    pub total: Histogram<u64>,
}

impl Default for LatencyReport {
    fn default() -> Self {
        let h =
            || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds are valid");
        Self {
            perception: h(),
            delivery: h(),
            decision: h(),
            total: h(),
        }
    }
}

impl LatencyReport {
    /// The Markdown percentile table, in milliseconds.
    pub fn table(&self) -> String {
        let mut out = report::header("ms", "frames");
        for (name, h) in [
            ("frame captured → estimate published", &self.perception),
            ("estimate published → planner has it", &self.delivery),
            ("planner has it → decision", &self.decision),
            ("**frame captured → decision**", &self.total),
        ] {
            out += &report::row(name, h, 1e6, 3);
        }
        out
    }
}

/// Requests `frames` frames one after another and times each one's way to a
/// decision under `policy`.
pub fn probe(
    robot: &mut Robot,
    frames: usize,
    policy: Policy,
    cfg: &DecisionConfig,
    views: &[Viewpoint],
) -> Result<LatencyReport> {
    let mut report = LatencyReport::default();
    for _ in 0..frames {
        let s = robot.capture()?;
        let received = robot.last_received_ns();
        let now = monotonic_ns();
        // In lockstep the stamps are simulated time, far from the wall clock.
        if now.abs_diff(s.source_stamp_ns) > 10_000_000_000 {
            return Err(PlannerError::Config(
                "frame stamps are not on this machine's monotonic clock: start duqim-sim with --realtime to measure latency".into(),
            ));
        }
        let a = Posterior::from_view(&s.adjacency()?).adjacency();
        let d = decide(policy, &a, s.grasps(), 0, cfg);
        if let Decision::View { .. } = d {
            let positions: Vec<_> = (0..s.n_objects as usize)
                .map(|i| {
                    s.position(i)
                        .map(|p| glam::DVec3::new(p[0].into(), p[1].into(), p[2].into()))
                })
                .collect();
            let observed = [s.camera_pose.to_affine().translation];
            let size = (
                (s.intrinsics.cx * 2.0) as u32,
                (s.intrinsics.cy * 2.0) as u32,
            );
            std::hint::black_box(best_view(
                views,
                &[],
                &a,
                &positions,
                &observed,
                &s.intrinsics,
                size,
            ));
        }
        std::hint::black_box(d);
        let decided = monotonic_ns();
        let rec = |h: &mut Histogram<u64>, from: u64, to: u64| {
            h.saturating_record(to.saturating_sub(from).max(1))
        };
        rec(&mut report.perception, s.source_stamp_ns, s.stamp_ns);
        rec(&mut report.delivery, s.stamp_ns, received);
        rec(&mut report.decision, received, decided);
        rec(&mut report.total, s.source_stamp_ns, decided);
    }
    Ok(report)
}
