//! Evaluation on VMRD-layout data sets, apart from the serving path.
//!
//! This file: `duqim-perception eval`, VMRN metrics, calibration and latency of
//! an Adj-Net model. [`metrics`]: the metrics themselves (one IoU, the wire
//! box's); [`dataset`]: reading the sets; [`grasp`]: the grasp network's
//! rectangle metric (`duqim-perception grasp-eval`).

pub mod dataset;
pub mod grasp;
pub mod metrics;

use std::path::{Path, PathBuf};
use std::time::Instant;

use hdrhistogram::Histogram;
use serde_json::json;

use crate::adjnet::{AdjNet, decode};
use crate::error::{PerceptionError, Result};
use crate::frame::FrameView;
use metrics::{
    DetectedImage, EntropyTotals, RelationTotals, Report, image_entropy, match_greedy, score_image,
};

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Data-set folders (VMRD layout).
    pub data: Vec<PathBuf>,
    /// Split to read.
    pub split: String,
    /// The model.
    pub model: PathBuf,
    /// P(object) threshold.
    pub threshold: f32,
    /// Duplicate suppression IoU (1 = off).
    pub nms_iou: f32,
    /// Intra-op threads.
    pub threads: usize,
    /// Algorithm 1's entropy threshold H_th (nats), for the certainty figures.
    pub h_th: f32,
}

/// The figures of one evaluation.
#[derive(Debug, Clone)]
pub struct EvalResult {
    /// Relationship metrics and calibration.
    pub report: Report,
    /// Inference latency (µs), model run only.
    pub latency_us: Histogram<u64>,
    /// H_max per view against H_th, by family.
    pub entropy: std::collections::BTreeMap<String, EntropyTotals>,
}

/// Runs the model over every image of the split(s).
pub fn evaluate(cfg: &EvalConfig) -> Result<EvalResult> {
    let mut model = AdjNet::load(&cfg.model, cfg.threads)?;
    let c = model.contract();
    let mut report = Report::default();
    let mut latency = Histogram::<u64>::new_with_bounds(1, 60_000_000, 3)
        .map_err(|e| PerceptionError::Config(e.to_string()))?;
    let mut entries = Vec::new();
    for d in &cfg.data {
        entries.extend(dataset::split(d, &cfg.split)?);
    }
    if entries.is_empty() {
        return Err(PerceptionError::Config(format!(
            "no images in split {:?} of {:?}",
            cfg.split, cfg.data
        )));
    }
    let mut pairs = Vec::new();
    let mut entropy = std::collections::BTreeMap::<String, EntropyTotals>::new();
    for e in &entries {
        let truth = dataset::read_truth(&e.annotation)?;
        // An RGB model reads the image alone; an RGB-D one the view's frame
        // (its depth and sidecar as well).
        let (w, h, raw) = if c.channels == 4 {
            let view = dataset::read_frame(&e.root, &e.id)?;
            let frame = FrameView::new(view.header, &view.bytes)?;
            let t = Instant::now();
            let raw = model.infer_frame(&frame)?;
            latency.saturating_record(t.elapsed().as_micros() as u64);
            (frame.width(), frame.height(), raw)
        } else {
            let (w, h, rgb) = dataset::read_rgb(&e.image)?;
            let t = Instant::now();
            let raw = model.infer(&rgb, w, h)?;
            latency.saturating_record(t.elapsed().as_micros() as u64);
            (w, h, raw)
        };
        let d = decode(raw, &c, cfg.threshold, cfg.nms_iou, w as f32, h as f32)?;
        let det = DetectedImage {
            boxes: d
                .boxes
                .iter()
                .map(|b| [b.x_min, b.y_min, b.x_max, b.y_max])
                .collect(),
            classes: d
                .class_probs
                .iter()
                .map(|p| {
                    // The most likely real class (binary models: always 0).
                    (0..p.len() - 1)
                        .max_by(|&a, &b| p[a].total_cmp(&p[b]))
                        .unwrap_or(0)
                })
                .collect(),
            adj: (0..d.adjacency.len())
                .map(|i| d.adjacency.row(i).to_vec())
                .collect(),
        };
        pairs.clear();
        let s = score_image(&det, &truth, &mut pairs);
        report.add(&e.family, &s, &pairs);
        let h = image_entropy(&det, &match_greedy(&det, &truth, 0.5));
        entropy
            .entry(e.family.clone())
            .or_default()
            .add(&h, cfg.h_th);
        entropy
            .entry("overall".into())
            .or_default()
            .add(&h, cfg.h_th);
    }
    Ok(EvalResult {
        report,
        latency_us: latency,
        entropy,
    })
}

fn totals_json(t: &RelationTotals) -> serde_json::Value {
    json!({
        "images": t.images, "OR": t.or(), "OP": t.op(), "IA": t.ia(),
        "detection_recall": t.detection_recall(), "detection_precision": t.detection_precision(),
        "tp": t.tp, "fp": t.fp, "gt": t.gt,
    })
}

/// The result as JSON (what `--json` writes).
pub fn to_json(cfg: &EvalConfig, r: &EvalResult) -> serde_json::Value {
    let l = &r.latency_us;
    json!({
        "model": cfg.model.display().to_string(),
        "data": cfg.data.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "split": cfg.split,
        "threshold": cfg.threshold,
        "nms_iou": cfg.nms_iou,
        "threads": cfg.threads,
        "overall": totals_json(&r.report.overall),
        "ia_by_objects": r.report.by_count.iter().map(|(k, t)| (k.to_string(), json!({"images": t.images, "IA": t.ia()}))).collect::<serde_json::Map<_, _>>(),
        "by_family": r.report.by_family.iter().map(|(k, t)| (k.clone(), totals_json(t))).collect::<serde_json::Map<_, _>>(),
        "calibration": {"ece": r.report.calibration.ece(), "pairs": r.report.calibration.samples(), "bins": 10},
        "entropy": {"h_th": cfg.h_th, "by_family": r.entropy.iter().map(|(k, t)| (k.clone(), json!({
            "images": t.images, "mean_h_max": t.mean_h_max(),
            "certain_pct": t.percent(t.certain),
            "certain_without_false_pct": t.percent(t.certain_matched),
        }))).collect::<serde_json::Map<_, _>>()},
        "latency_ms": {"median": l.value_at_quantile(0.5) as f64 / 1e3, "p99": l.value_at_quantile(0.99) as f64 / 1e3,
                        "max": l.max() as f64 / 1e3, "samples": l.len()},
    })
}

/// A plain-text table of the result.
pub fn table(r: &EvalResult) -> String {
    let mut s = String::new();
    let row = |name: &str, t: &RelationTotals| {
        format!(
            "{name:<10} {:>6} {:>6.1} {:>6.1} {:>6.1} {:>8.1} {:>8.1}\n",
            t.images,
            t.or(),
            t.op(),
            t.ia(),
            t.detection_recall(),
            t.detection_precision()
        )
    };
    s.push_str("set        images     OR     OP     IA  det-rec det-prec\n");
    s.push_str(&row("overall", &r.report.overall));
    for (k, t) in &r.report.by_family {
        s.push_str(&row(k, t));
    }
    for (k, t) in &r.report.by_count {
        s.push_str(&row(&format!("IA-{k}"), t));
    }
    s.push_str("set        H_max mean  ≤ H_th %  ≤ H_th without false detections %\n");
    for (k, t) in &r.entropy {
        s.push_str(&format!(
            "{k:<10} {:>10.3} {:>9.1} {:>36.1}\n",
            t.mean_h_max(),
            t.percent(t.certain),
            t.percent(t.certain_matched)
        ));
    }
    let l = &r.latency_us;
    s.push_str(&format!(
        "ECE {:.4} over {} matched pairs; inference median {:.2} ms, p99 {:.2} ms\n",
        r.report.calibration.ece(),
        r.report.calibration.samples(),
        l.value_at_quantile(0.5) as f64 / 1e3,
        l.value_at_quantile(0.99) as f64 / 1e3
    ));
    s
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| PerceptionError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(path, text + "\n").map_err(|e| PerceptionError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}
