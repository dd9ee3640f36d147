//! The grasp network (GR-ConvNet-style) through ONNX Runtime, and grasps from its maps.
//!
//! Contract (written by `training/grasp/export.py`, documented in
//! `models/README.md`): input `rgbd` f32 `[B, 4, H, W]` (R, G, B in 0–255,
//! depth in metres, 0 = no reading; the graph normalises), output `maps` f32
//! `[B, 4, H, W]`: quality in [0, 1], cos 2θ, sin 2θ (θ the image angle of
//! the closing direction) and the opening in units of
//! [`WIDTH_SCALE`](duqim_shared::grasp::WIDTH_SCALE).
//!
//! Grasps are the quality map's local maxima inside each detected box. Each
//! becomes a 6-D pose from depth, intrinsics and the camera pose (the image
//! angle turned into a horizontal closing direction on the plane at the
//! grasp's height), and is kept only where the hand fits: the same height-map
//! check ([`hand_fits`]) the analytic detector uses picks the deepest
//! fingertip height at which pads and housing are clear.

use std::path::{Path, PathBuf};

use duqim_shared::grasp::{MAP_PLANES, WIDTH_SCALE, closing_direction};
use duqim_shared::msg::{BoundingBox, GraspCandidate, GraspPlane};
use duqim_shared::panda::limits::GRIPPER_MAX_WIDTH;
use ort::session::Session;
use ort::value::TensorRef;

use crate::error::{PerceptionError, Result};
use crate::frame::FrameView;
use crate::grasp::{
    GraspConfig, HeightMap, Misfit, Placement, balance_factor, candidate, hand_fits, widest_factor,
};
use crate::runtime;

/// The model's name in contract errors.
const MODEL_NAME: &str = "the grasp network";
/// Input name.
pub const INPUT: &str = "rgbd";
/// Output name.
pub const OUTPUT: &str = "maps";

/// A loaded grasp network with its input and output buffers.
pub struct GraspNet {
    session: Session,
    width: usize,
    height: usize,
    path: PathBuf,
    input: Vec<f32>,
    maps: Vec<f32>,
}

impl core::fmt::Debug for GraspNet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("GraspNet")
            .field("path", &self.path)
            .field("size", &(self.width, self.height))
            .finish_non_exhaustive()
    }
}

impl GraspNet {
    /// Loads `path` with `threads` intra-op threads and checks its contract.
    pub fn load(path: &Path, threads: usize) -> Result<Self> {
        let session = runtime::session(path, threads)?;
        let bad = |detail: String| PerceptionError::ModelContract {
            path: path.to_path_buf(),
            model: MODEL_NAME,
            detail,
        };
        let io = runtime::check_io(path, MODEL_NAME, &session, &[INPUT], &[OUTPUT])?;
        let shape = &io.inputs[0];
        if shape.len() != 4 || shape[1] != 4 || shape[2] < 16 || shape[3] < 16 {
            return Err(bad(format!(
                "input shape is {shape:?}, expected [batch, 4, H, W]"
            )));
        }
        let (height, width) = (shape[2] as usize, shape[3] as usize);
        let out = &io.outputs[0];
        if out.len() != 4 || out[1] != MAP_PLANES as i64 || out[2..] != shape[2..] {
            return Err(bad(format!(
                "output shape is {out:?}, expected [batch, {MAP_PLANES}, {height}, {width}]"
            )));
        }
        Ok(Self {
            session,
            width,
            height,
            path: path.to_path_buf(),
            input: vec![0.0; 4 * width * height],
            maps: vec![0.0; MAP_PLANES * width * height],
        })
    }

    /// Input (and map) width and height (px).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The maps of the last run (zeros before the first).
    pub fn maps(&self) -> &[f32] {
        &self.maps
    }

    /// Runs the network on a frame; returns the maps (`MAP_PLANES` planes, row-major).
    pub fn infer(&mut self, frame: &FrameView<'_>) -> Result<&[f32]> {
        fill_input(&mut self.input, frame, self.width, self.height)?;
        self.run()
    }

    /// Runs the network on a prepared input (`[4, H, W]`, the contract's values).
    pub fn infer_input(&mut self, input: &[f32]) -> Result<&[f32]> {
        if input.len() != self.input.len() {
            return Err(PerceptionError::Frame(format!(
                "grasp network input has {} values, expected {} (4×{}×{})",
                input.len(),
                self.input.len(),
                self.height,
                self.width
            )));
        }
        self.input.copy_from_slice(input);
        self.run()
    }

    fn run(&mut self) -> Result<&[f32]> {
        let input = TensorRef::from_array_view((
            [1usize, 4, self.height, self.width],
            self.input.as_slice(),
        ))
        .map_err(|e| PerceptionError::Inference(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![INPUT => input])
            .map_err(|e| PerceptionError::Inference(e.to_string()))?;
        let value = outputs
            .get(OUTPUT)
            .ok_or_else(|| PerceptionError::Inference(format!("no output {OUTPUT}")))?;
        let (_, data) = value
            .try_extract_tensor::<f32>()
            .map_err(|e| PerceptionError::Inference(format!("{OUTPUT}: {e}")))?;
        if data.len() != self.maps.len() {
            return Err(PerceptionError::Inference(format!(
                "{OUTPUT} has {} values, expected {}",
                data.len(),
                self.maps.len()
            )));
        }
        if let Some(bad) = data.iter().find(|v| !v.is_finite()) {
            return Err(PerceptionError::Inference(format!(
                "{OUTPUT} holds {bad}: the model produced a non-finite value"
            )));
        }
        self.maps.copy_from_slice(data);
        Ok(&self.maps)
    }
}

/// A frame → the network's input: RGB planes (0–255) and depth (m), 0 where
/// there is no reading or only the robot's own fingers ([`SELF_RANGE`](crate::frame::SELF_RANGE)).
pub fn fill_input(
    input: &mut [f32],
    frame: &FrameView<'_>,
    width: usize,
    height: usize,
) -> Result<()> {
    crate::frame::fill_rgbd(input, frame, "the grasp network", width, height)
}

/// How grasps are read off the maps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapGraspConfig {
    /// Peaks below this quality are ignored.
    pub min_quality: f32,
    /// Grasps kept per object.
    pub per_object: usize,
    /// Peaks tried per object (those the hand does not fit are skipped).
    pub tries: usize,
    /// A peak is the highest value within this many pixels; kept peaks are
    /// at least this far apart.
    pub radius: usize,
}

impl Default for MapGraspConfig {
    fn default() -> Self {
        Self {
            min_quality: 0.1,
            per_object: 3,
            tries: 10,
            radius: 4,
        }
    }
}

/// The image angle (rad) and opening (m) the maps hold at pixel index `i`.
pub fn angle_and_width(maps: &[f32], n: usize, i: usize) -> (f64, f64) {
    let at = |plane: GraspPlane| f64::from(maps[plane as usize * n + i]);
    let angle = 0.5 * at(GraspPlane::Sin2).atan2(at(GraspPlane::Cos2));
    let width = (at(GraspPlane::Width) * WIDTH_SCALE).clamp(0.01, GRIPPER_MAX_WIDTH);
    (angle, width)
}

/// Local maxima of `quality` (`width`×`height`) among the pixels of `b`, at
/// least `min`, best first, each at least `radius` px from a better one kept.
pub fn peaks(
    quality: &[f32],
    width: usize,
    height: usize,
    b: &BoundingBox,
    min: f32,
    radius: usize,
) -> Vec<(usize, usize, f32)> {
    let clampu = |x: f32, hi: usize| (x.max(0.0) as usize).min(hi);
    let (u0, u1) = (clampu(b.x_min, width), clampu(b.x_max.ceil(), width));
    let (v0, v1) = (clampu(b.y_min, height), clampu(b.y_max.ceil(), height));
    let r = radius as isize;
    let mut found = Vec::new();
    for v in v0..v1 {
        for u in u0..u1 {
            let q = quality[v * width + u];
            if q < min {
                continue;
            }
            let mut top = true;
            'window: for dv in -r..=r {
                for du in -r..=r {
                    // Only the box's own pixels compete: a better value just
                    // outside it (a neighbour's grasp) must not hide this one.
                    let (x, y) = (u as isize + du, v as isize + dv);
                    if (du, dv) == (0, 0)
                        || x < u0 as isize
                        || y < v0 as isize
                        || x as usize >= u1
                        || y as usize >= v1
                    {
                        continue;
                    }
                    let other = quality[y as usize * width + x as usize];
                    // Ties go to the first pixel in raster order.
                    if other > q || (other == q && (dv < 0 || (dv == 0 && du < 0))) {
                        top = false;
                        break 'window;
                    }
                }
            }
            if top {
                found.push((u, v, q));
            }
        }
    }
    found.sort_by(|a, b| b.2.total_cmp(&a.2));
    let mut kept: Vec<(usize, usize, f32)> = Vec::new();
    for p in found {
        let far = kept.iter().all(|k| {
            let (du, dv) = (k.0.abs_diff(p.0), k.1.abs_diff(p.1));
            du.max(dv) >= radius
        });
        if far {
            kept.push(p);
        }
    }
    kept
}

/// The hand's placement for the network's grasp at pixel (`u`, `v`): the
/// deepest fingertip height (as the analytic detector tries them) at which
/// the hand fits; if it fits at none, why not at the shallowest
/// ([`Misfit::Unseen`] where the pixel has no depth or the angle does not
/// map onto the base frame).
fn placement(
    frame: &FrameView<'_>,
    map: &HeightMap,
    (u, v): (usize, usize),
    angle: f64,
    width: f64,
    quality: f64,
    cfg: &GraspConfig,
) -> std::result::Result<Placement, Misfit> {
    let p = frame.point(u, v).ok_or(Misfit::Unseen)?;
    let h = frame.header();
    let closing = closing_direction(
        frame.camera(),
        &h.intrinsics,
        (u as f64 + 0.5, v as f64 + 0.5),
        p.z,
        angle,
    )
    .ok_or(Misfit::Unseen)?;
    let centre = p.truncate();
    // The top near the centre, robust to the pixel being on an edge.
    let (top, known) = map.max_in(centre, closing, 0.004, 0.004);
    let top = if known > 0.0 { top.max(p.z) } else { p.z };
    // A peak whose own pixel sees a surface below the deepest fingertips,
    // with the top taken from a taller neighbour's edge within the window,
    // is beside that object: the closing line misses its top, and the pads
    // would meet its side off the axis and squeeze it out (hierarchy scene
    // 100: a standing bottle and a cup grasped 2-3 cm off their axes on the
    // support beside them, slipped or missed in every run).
    if top - p.z > cfg.max_depth {
        return Err(Misfit::BesideTop);
    }
    let depths = [1.0, 0.8, 0.6, 0.43, 0.3]
        .map(|f| cfg.max_depth * f)
        .into_iter()
        .chain(std::iter::once(cfg.min_depth))
        .filter(|d| *d >= cfg.min_depth);
    let mut why = Misfit::Unseen;
    for depth in depths {
        let tip_z = top - depth;
        match hand_fits(map, centre, closing, width, tip_z, cfg) {
            Err(m) => why = m,
            Ok((floor, seen)) => {
                // The deepest fit: shallower ones reach the widest section less.
                let reach = widest_factor(frame, centre, closing, width, top, tip_z)
                    * balance_factor(frame, centre, closing, top);
                let contact = (depth / (0.6 * cfg.max_depth)).min(1.0);
                return Ok(Placement {
                    centre,
                    closing,
                    tip_z,
                    support: if floor > f64::MIN {
                        floor
                    } else {
                        tip_z - 0.05
                    },
                    width,
                    quality: (quality * contact * reach * (0.3 + 0.7 * seen)).clamp(0.0, 1.0),
                });
            }
        }
    }
    Err(why)
}

/// Grasps from the network's maps for every box: up to `per_object` per
/// object where the hand fits, all sorted best first.
pub fn grasps_from_maps(
    frame: &FrameView<'_>,
    map: &HeightMap,
    maps: &[f32],
    boxes: &[BoundingBox],
    cfg: &GraspConfig,
    mcfg: &MapGraspConfig,
) -> Vec<GraspCandidate> {
    let (w, h) = (frame.width(), frame.height());
    let n = w * h;
    if maps.len() != MAP_PLANES * n {
        return Vec::new();
    }
    let quality = &maps[..n];
    let mut out = Vec::new();
    for (k, b) in boxes.iter().enumerate() {
        let mut kept = 0;
        let found = peaks(quality, w, h, b, mcfg.min_quality, mcfg.radius);
        let mut misfits = [0usize; Misfit::ALL.len()];
        for &(u, v, q) in found.iter().take(mcfg.tries) {
            if kept == mcfg.per_object {
                break;
            }
            let (angle, width) = angle_and_width(maps, n, v * w + u);
            match placement(frame, map, (u, v), angle, width, f64::from(q), cfg) {
                Ok(p) => {
                    if let Some(c) = candidate(frame, &p, k as i32) {
                        out.push(c);
                        kept += 1;
                    }
                }
                Err(m) => misfits[m as usize] += 1,
            }
        }
        if kept == 0 {
            // The record of an object left without a grasp: how many of the
            // network's peaks were tried and why the hand fitted none.
            let why: Vec<String> = Misfit::ALL
                .iter()
                .zip(misfits)
                .filter(|(_, c)| *c > 0)
                .map(|(m, c)| format!("{} {c}", m.name()))
                .collect();
            let best = found.first().and_then(|&(u, v, _)| frame.point(u, v));
            tracing::info!(
                "object {k}: no grasp; {} peaks of quality >= {} (best {:.2} at {}), tried {}: {}",
                found.len(),
                mcfg.min_quality,
                found.first().map_or(0.0, |p| p.2),
                best.map_or("no depth".to_owned(), |p| format!(
                    "({:.3}, {:.3}, {:.3})",
                    p.x, p.y, p.z
                )),
                found.len().min(mcfg.tries),
                if why.is_empty() {
                    "none".to_owned()
                } else {
                    why.join(", ")
                }
            );
        }
    }
    out.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peaks_are_local_maxima_inside_the_box_best_first_and_spread() {
        let (w, h) = (20, 10);
        let mut q = vec![0.0f32; w * h];
        q[3 * w + 4] = 0.9;
        q[3 * w + 5] = 0.8; // beside the first: not a peak
        q[6 * w + 14] = 0.5;
        q[2 * w + 18] = 0.95; // outside the box
        let b = BoundingBox {
            x_min: 0.0,
            y_min: 0.0,
            x_max: 16.0,
            y_max: 10.0,
            score: 1.0,
        };
        let p = peaks(&q, w, h, &b, 0.1, 3);
        assert_eq!(p, vec![(4, 3, 0.9), (14, 6, 0.5)]);
        // A plateau yields one peak, not one per pixel.
        let flat = vec![0.5f32; w * h];
        assert_eq!(peaks(&flat, w, h, &b, 0.1, 3).len(), 1);
        assert!(peaks(&q, w, h, &b, 0.95, 3).is_empty());
        // A better value just outside the box does not hide the box's own maximum.
        let mut edge = vec![0.0f32; w * h];
        edge[5 * w + 15] = 0.6;
        edge[5 * w + 16] = 0.9;
        assert_eq!(peaks(&edge, w, h, &b, 0.1, 3), vec![(15, 5, 0.6)]);
    }

    #[test]
    fn angle_and_width_decode_the_planes() {
        let n = 2;
        let a: f64 = -0.6;
        let maps = [
            0.5,
            0.5,
            (2.0 * a).cos() as f32,
            1.0,
            (2.0 * a).sin() as f32,
            0.0,
            0.52,
            5.0,
        ];
        let (angle, width) = angle_and_width(&maps, n, 0);
        assert!((angle - a).abs() < 1e-6);
        assert!((width - 0.052).abs() < 1e-6);
        // An opening beyond the stroke is clamped to it.
        assert_eq!(angle_and_width(&maps, n, 1).1, GRIPPER_MAX_WIDTH);
    }
}
