//! `duqim-perception eval-grasp`: the rectangle metric on held-out views.
//!
//! The Cornell protocol GR-ConvNet reports: a predicted grasp is right if
//! its rectangle overlaps a ground-truth one by IoU > 25 % with angles within
//! 30°. Ground truth is the sidecar's `grasps` list (`duqim-sim dataset`,
//! from the true geometry), or `grasps_object` for a network trained on
//! labels from each object's own geometry (`--labels object`). Reported per view (the image's top-1 grasp, as
//! the Cornell figures) and per object (the best grasp inside each annotated
//! object's box that has ground truth, what the planner uses), for the
//! network and, on the same boxes, for the analytic detector.

use std::path::{Path, PathBuf};
use std::time::Instant;

use duqim_shared::grasp::{ImageGrasp, image_rectangle};
use duqim_shared::msg::{BoundingBox, CameraFrameHeader, GraspCandidate};
use duqim_shared::panda::limits::FINGER_PAD_WIDTH;
use hdrhistogram::Histogram;
use serde_json::{Value, json};

use super::dataset;
use crate::error::{PerceptionError, Result};
use crate::frame::FrameView;
use crate::grasp::{GraspConfig, HeightMap, candidates_in_box};
use crate::grasp_net::{GraspNet, MapGraspConfig, angle_and_width, grasps_from_maps, peaks};

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct GraspEvalConfig {
    /// Data-set folders written by `duqim-sim dataset`.
    pub data: Vec<PathBuf>,
    /// Split to read.
    pub split: String,
    /// The grasp network.
    pub model: PathBuf,
    /// Intra-op threads.
    pub threads: usize,
    /// Which labels are the ground truth.
    pub labels: LabelScope,
}

/// The label scope of a data set's grasps (`duqim-sim`'s `LabelScope`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LabelScope {
    /// What the hand meets in the cell (sidecar `grasps`).
    Scene,
    /// Each object's own geometry over the floor (sidecar `grasps_object`).
    Object,
}

impl LabelScope {
    fn key(self) -> &'static str {
        match self {
            Self::Scene => "grasps",
            Self::Object => "grasps_object",
        }
    }
}

/// Hits over trials.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rate {
    /// Right grasps.
    pub hits: u64,
    /// Grasps scored.
    pub trials: u64,
}

impl Rate {
    fn add(&mut self, hit: bool) {
        self.trials += 1;
        self.hits += u64::from(hit);
    }

    /// Per cent right (0 with no trials).
    pub fn percent(&self) -> f64 {
        if self.trials == 0 {
            0.0
        } else {
            100.0 * self.hits as f64 / self.trials as f64
        }
    }
}

/// The figures of one evaluation.
#[derive(Debug, Clone)]
pub struct GraspEvalResult {
    /// Views read.
    pub views: u64,
    /// The network's top-1 grasp per view (views with any ground truth).
    pub network_view: Rate,
    /// The network's best raw map peak per object with ground truth.
    pub network_object: Rate,
    /// The network's best grasp per object after the hand-fit check (objects
    /// without a fitting grasp count as misses).
    pub network_object_fitted: Rate,
    /// The analytic detector's best grasp per object (misses likewise).
    pub analytic_object: Rate,
    /// Network inference (µs), model run only.
    pub latency_us: Histogram<u64>,
}

fn data_err(path: &Path, detail: impl Into<String>) -> PerceptionError {
    PerceptionError::Data {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// One view read back: its frame bytes and header, boxes and ground truth.
struct View {
    header: CameraFrameHeader,
    bytes: Vec<u8>,
    /// Annotated objects: (scene index, box).
    objects: Vec<(usize, BoundingBox)>,
    /// Ground-truth rectangles: (scene index, rectangle).
    truth: Vec<(usize, ImageGrasp)>,
}

fn read_view(root: &Path, id: &str, labels: LabelScope) -> Result<View> {
    let dataset::Frame {
        header,
        bytes,
        sidecar: side,
        sidecar_path,
    } = dataset::read_frame(root, id)?;
    let p = &sidecar_path;
    let num = dataset::number;
    let annotated = side["annotated"].as_array().cloned().unwrap_or_default();
    let boxes = side["boxes"].as_array().cloned().unwrap_or_default();
    if annotated.len() != boxes.len() {
        return Err(data_err(
            p,
            format!(
                "{} annotated objects but {} boxes",
                annotated.len(),
                boxes.len()
            ),
        ));
    }
    let index = |v: &Value, what: &str| -> Result<usize> {
        v.as_u64()
            .map(|i| i as usize)
            .ok_or_else(|| data_err(p, format!("{what} is not a non-negative integer")))
    };
    let mut objects = Vec::new();
    for (i, b) in annotated.iter().zip(&boxes) {
        let bb = BoundingBox {
            x_min: num(&b[0], p, "box")? as f32,
            y_min: num(&b[1], p, "box")? as f32,
            x_max: num(&b[2], p, "box")? as f32 + 1.0,
            y_max: num(&b[3], p, "box")? as f32 + 1.0,
            score: 1.0,
        };
        objects.push((index(i, "annotated index")?, bb));
    }
    let grasps = side[labels.key()].as_array().ok_or_else(|| {
        data_err(
            p,
            format!(
                "no \"{}\" list: regenerate the data set with this duqim-sim (it writes grasp labels in both scopes)",
                labels.key()
            ),
        )
    })?;
    let mut truth = Vec::new();
    for g in grasps {
        let f = |k: usize| num(&g[k], p, "grasp");
        truth.push((
            index(&g[6], "grasp object index")?,
            ImageGrasp {
                u: f(0)?,
                v: f(1)?,
                angle: f(2)?,
                length: f(3)?,
                height: f(4)?,
            },
        ));
    }
    Ok(View {
        header,
        bytes,
        objects,
        truth,
    })
}

/// The rectangle of a grasp at pixel (`u`, `v`) with image angle and opening.
fn rectangle(
    frame: &FrameView<'_>,
    (u, v): (usize, usize),
    angle: f64,
    width: f64,
) -> Option<ImageGrasp> {
    let p = frame.point(u, v)?;
    let h = frame.header();
    let pose = h.camera_pose.to_affine();
    let d = duqim_shared::grasp::closing_direction(
        &pose,
        &h.intrinsics,
        (u as f64 + 0.5, v as f64 + 0.5),
        p.z,
        angle,
    )?;
    image_rectangle(&pose, &h.intrinsics, p, d, width, FINGER_PAD_WIDTH)
}

/// The rectangle of a published candidate: its centre on the surface seen
/// there (the TCP itself is below the top) and its closing axis.
fn candidate_rectangle(
    frame: &FrameView<'_>,
    map: &HeightMap,
    g: &GraspCandidate,
) -> Option<ImageGrasp> {
    let pose = g.pose.to_affine();
    let closing = pose.matrix3.y_axis.truncate();
    let centre = pose.translation.truncate();
    let (top, known) = map.max_in(centre, closing, 0.004, 0.004);
    if known == 0.0 {
        return None;
    }
    let h = frame.header();
    image_rectangle(
        &h.camera_pose.to_affine(),
        &h.intrinsics,
        centre.extend(top),
        closing,
        f64::from(g.width),
        FINGER_PAD_WIDTH,
    )
}

fn hit(pred: Option<ImageGrasp>, truth: &[(usize, ImageGrasp)], object: Option<usize>) -> bool {
    pred.is_some_and(|p| {
        truth
            .iter()
            .filter(|(i, _)| object.is_none_or(|o| o == *i))
            .any(|(_, t)| p.matches(t))
    })
}

/// Runs the network and the analytic detector over every view of the split(s).
pub fn evaluate(cfg: &GraspEvalConfig) -> Result<GraspEvalResult> {
    let mut model = GraspNet::load(&cfg.model, cfg.threads)?;
    let gcfg = GraspConfig::default();
    let mcfg = MapGraspConfig::default();
    let mut r = GraspEvalResult {
        views: 0,
        network_view: Rate::default(),
        network_object: Rate::default(),
        network_object_fitted: Rate::default(),
        analytic_object: Rate::default(),
        latency_us: Histogram::new_with_bounds(1, 60_000_000, 3)
            .map_err(|e| PerceptionError::Config(e.to_string()))?,
    };
    for root in &cfg.data {
        for e in dataset::split(root, &cfg.split)? {
            let view = read_view(root, &e.id, cfg.labels)?;
            let frame = FrameView::new(view.header, &view.bytes)?;
            let t = Instant::now();
            let maps = model.infer(&frame)?;
            r.latency_us
                .saturating_record(t.elapsed().as_micros() as u64);
            r.views += 1;
            let (w, h) = (frame.width(), frame.height());
            let n = w * h;
            let whole = BoundingBox {
                x_min: 0.0,
                y_min: 0.0,
                x_max: w as f32,
                y_max: h as f32,
                score: 1.0,
            };
            if !view.truth.is_empty() {
                let top = peaks(&maps[..n], w, h, &whole, 0.0, 1).first().copied();
                let pred = top.and_then(|(u, v, _)| {
                    let (a, width) = angle_and_width(maps, n, v * w + u);
                    rectangle(&frame, (u, v), a, width)
                });
                r.network_view.add(hit(pred, &view.truth, None));
            }
            let map = HeightMap::from_frame(&frame, gcfg.cell);
            for &(i, b) in &view.objects {
                if !view.truth.iter().any(|(o, _)| *o == i) {
                    continue;
                }
                let raw = peaks(&maps[..n], w, h, &b, 0.0, 1)
                    .first()
                    .and_then(|&(u, v, _)| {
                        let (a, width) = angle_and_width(maps, n, v * w + u);
                        rectangle(&frame, (u, v), a, width)
                    });
                r.network_object.add(hit(raw, &view.truth, Some(i)));
                let (fitted, analytic) = match &map {
                    Some(map) => (
                        grasps_from_maps(&frame, map, maps, &[b], &gcfg, &mcfg)
                            .first()
                            .and_then(|g| candidate_rectangle(&frame, map, g)),
                        candidates_in_box(&frame, map, &b, 0, &gcfg)
                            .first()
                            .and_then(|g| candidate_rectangle(&frame, map, g)),
                    ),
                    None => (None, None),
                };
                r.network_object_fitted
                    .add(hit(fitted, &view.truth, Some(i)));
                r.analytic_object.add(hit(analytic, &view.truth, Some(i)));
            }
        }
    }
    if r.views == 0 {
        return Err(PerceptionError::Config(format!(
            "no views in split {:?} of {:?}",
            cfg.split, cfg.data
        )));
    }
    Ok(r)
}

/// The result as JSON.
pub fn to_json(cfg: &GraspEvalConfig, r: &GraspEvalResult) -> Value {
    let rate = |x: &Rate| json!({"percent": x.percent(), "hits": x.hits, "trials": x.trials});
    let l = &r.latency_us;
    json!({
        "model": cfg.model.display().to_string(),
        "data": cfg.data.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "split": cfg.split,
        "threads": cfg.threads,
        "labels": cfg.labels,
        "views": r.views,
        "metric": "IoU > 0.25 and angle within 30 degrees of a ground-truth rectangle",
        "network_top1_per_view": rate(&r.network_view),
        "network_top1_per_object": rate(&r.network_object),
        "network_top1_per_object_hand_fit": rate(&r.network_object_fitted),
        "analytic_top1_per_object": rate(&r.analytic_object),
        "latency_ms": {"median": l.value_at_quantile(0.5) as f64 / 1e3, "p99": l.value_at_quantile(0.99) as f64 / 1e3,
                        "max": l.max() as f64 / 1e3, "samples": l.len()},
    })
}

/// A plain-text table of the result.
pub fn table(r: &GraspEvalResult) -> String {
    let row = |name: &str, x: &Rate| {
        format!(
            "{name:<38} {:>6.1} % ({}/{})\n",
            x.percent(),
            x.hits,
            x.trials
        )
    };
    let l = &r.latency_us;
    let mut s = format!(
        "{} views; rectangle metric (IoU > 25 %, angle within 30°)\n",
        r.views
    );
    s.push_str(&row("network, top-1 per view", &r.network_view));
    s.push_str(&row("network, top-1 per object", &r.network_object));
    s.push_str(&row(
        "network, top-1 per object, hand fits",
        &r.network_object_fitted,
    ));
    s.push_str(&row("analytic, top-1 per object", &r.analytic_object));
    s.push_str(&format!(
        "inference median {:.2} ms, p99 {:.2} ms\n",
        l.value_at_quantile(0.5) as f64 / 1e3,
        l.value_at_quantile(0.99) as f64 / 1e3
    ));
    s
}
