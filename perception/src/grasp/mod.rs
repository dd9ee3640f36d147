//! Top-down grasps from depth.
//!
//! - [`height_map`]: the frame's depth as a base-frame height map;
//! - [`hand`]: whether the Franka Hand fits a placement (pads opened
//!   [`GRASP_OPENING_MARGIN`](duqim_shared::panda::limits::GRASP_OPENING_MARGIN)
//!   wider than the grasp, inside the 80 mm stroke and the bin, free down to
//!   their tips; the 20 cm housing clear of walls and taller neighbours), which
//!   vets the grasp network's grasps ([`crate::grasp_net`]) as well;
//! - [`contact`]: whether the pads reach the object's widest section (a
//!   round object closed above it is squeezed out of the fingers): quality
//!   falls where they do not, and where they hold a long object off its
//!   middle;
//! - [`analytic`]: the analytic detector, up to two candidates per detected
//!   object, with the network's contract; quality falls near the end of the
//!   stroke, with a shallow contact, pads only partly on the object and unseen
//!   space under them.

use duqim_shared::grasp::Q_TH;
use duqim_shared::msg::{BoundingBox, GraspCandidate};
use duqim_shared::panda::limits;
use duqim_shared::workcell::{self, Container};

use crate::frame::FrameView;

pub mod analytic;
pub mod contact;
pub mod hand;
pub mod height_map;

pub use analytic::candidates_in_box;
pub(crate) use contact::{balance_factor, widest_factor};
pub use hand::Misfit;
pub(crate) use hand::{Placement, candidate, hand_fits};
pub use height_map::HeightMap;

/// Tunables of the analytic grasp detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspConfig {
    /// Points within this height (m) of the highest one seed the object.
    pub top_band: f64,
    /// Clearance added to the measured width (m).
    pub width_margin: f64,
    /// Pixel stride when sampling a box.
    pub stride: usize,
    /// Deepest the fingertips go below the top surface (m).
    pub max_depth: f64,
    /// Shallowest useful contact (m).
    pub min_depth: f64,
    /// Free height the fingertips need above anything under them (m).
    pub clearance: f64,
    /// Height-map cell size (m).
    pub cell: f64,
    /// The bin the grasps must stay inside (the cell's description).
    pub bin: Container,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            top_band: 0.006,
            width_margin: 0.012,
            stride: 2,
            max_depth: 0.04,
            min_depth: 0.007,
            clearance: 0.003,
            cell: 0.003,
            bin: workcell::BIN,
        }
    }
}

/// The best grasp on the object in `b`, if one fits the hand (builds the
/// height map; use [`grasps`] for several boxes of one frame).
pub fn grasp_in_box(
    frame: &FrameView<'_>,
    b: &BoundingBox,
    object: i32,
    cfg: &GraspConfig,
) -> Option<GraspCandidate> {
    let map = HeightMap::from_frame(frame, cfg.cell)?;
    candidates_in_box(frame, &map, b, object, cfg)
        .into_iter()
        .next()
}

/// Up to two grasps per box (where they fit), best quality first.
pub fn grasps(
    frame: &FrameView<'_>,
    boxes: &[BoundingBox],
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let Some(map) = HeightMap::from_frame(frame, cfg.cell) else {
        return Vec::new();
    };
    let mut out: Vec<GraspCandidate> = boxes
        .iter()
        .enumerate()
        .flat_map(|(i, b)| candidates_in_box(frame, &map, b, i as i32, cfg))
        .collect();
    out.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    out
}

/// Whether both pads of `g`, opened as the hand opens them, lie inside the
/// walls of `bin` (rather than passing over one above its rim).
fn pads_inside(g: &GraspCandidate, bin: &Container) -> bool {
    let t = g.pose.to_affine();
    let closing = t.matrix3.y_axis.truncate();
    let opening = limits::opening(f64::from(g.width));
    closing
        .try_normalize()
        .is_some_and(|c| bin.pads_inside(t.translation.truncate(), c, opening))
}

/// Adds the analytic detector's grasps for every box that `found` (the
/// grasp network's) has none for of quality [`Q_TH`] or more with both pads
/// inside the bin's walls, and sorts all best first.
///
/// The network predicts one closing angle per pixel; where the hand fits
/// none of its peaks at that angle (an upright can by a wall, the network
/// closing towards the wall), fits them only over a wall (the fingertips
/// held above the rim, so only as deep as the object rises above it), or
/// only where they rate below what the planner acts on, the analytic
/// detector searches the object's own directions on the same height map,
/// with its own quality. The network's grasps stay beside them.
pub fn fill_in(
    frame: &FrameView<'_>,
    map: &HeightMap,
    boxes: &[BoundingBox],
    cfg: &GraspConfig,
    found: &mut Vec<GraspCandidate>,
) {
    for (k, b) in boxes.iter().enumerate() {
        if found
            .iter()
            .any(|g| g.object == k as i32 && g.quality >= Q_TH && pads_inside(g, &cfg.bin))
        {
            continue;
        }
        let more = candidates_in_box(frame, map, b, k as i32, cfg);
        tracing::info!(
            "object {k}: the analytic detector adds {} grasp(s){}",
            more.len(),
            more.first().map_or(String::new(), |g| format!(
                ", best quality {:.2}",
                g.quality
            ))
        );
        found.extend(more);
    }
    found.sort_by(|a, b| b.quality.total_cmp(&a.quality));
}
