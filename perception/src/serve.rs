//! The perception process: camera frames in, scene estimates out, over iceoryx2.
//!
//! Each new frame is read in place from shared memory (only the newest is
//! processed when several wait), turned into boxes + adjacency by the chosen
//! backend and into grasps by the grasp network (or the analytic depth-based
//! detector), and published with the frame's camera pose and intrinsics; the
//! network's maps go out zero-copy on their own service first, so a scene's
//! maps are there when the scene arrives. SIGINT/SIGTERM end the loop.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use duqim_shared::MAX_OBJECTS;
use duqim_shared::clock::monotonic_ns;
use duqim_shared::grasp::MAP_PLANES;
use duqim_shared::msg::{
    BoundingBox, CameraFrameHeader, FrameRefusal, GraspMapHeader, GroundTruth, MAX_CLASSES,
    MAX_GRASPS, PerceptionBackend, SceneEstimate,
};
use duqim_shared::services::{self, Ipc};
use hdrhistogram::Histogram;
use iceoryx2::port::publisher::Publisher;

use crate::adjnet::{AdjNet, decode};
use crate::error::{PerceptionError, Result, ipc};
use crate::frame::FrameView;
use crate::grasp::{GraspConfig, HeightMap, fill_in, grasps};
use crate::grasp_net::{GraspNet, MapGraspConfig, grasps_from_maps};
use crate::oracle::Oracle;
use crate::position::object_position;

/// What turns a frame into boxes and a matrix.
#[derive(Debug)]
pub enum Backend {
    /// Adj-Net with its P(object) threshold.
    AdjNet {
        /// The loaded model.
        model: Box<AdjNet>,
        /// Keep detections with P(object) at least this.
        threshold: f32,
        /// Duplicate suppression IoU (1 = off).
        nms_iou: f32,
    },
    /// The ground-truth oracle (simulation only, labelled as such).
    Oracle(Box<Oracle>),
}

/// Where grasps come from.
#[derive(Debug)]
pub enum GraspSource {
    /// The grasp network's maps, vetted by the hand-fit check.
    Network {
        /// The loaded network.
        model: Box<GraspNet>,
        /// How grasps are read off its maps.
        maps: MapGraspConfig,
    },
    /// The analytic depth-based detector.
    Analytic,
}

impl GraspSource {
    /// The maps of the last frame, if the source is the network.
    pub fn maps(&self) -> Option<&[f32]> {
        match self {
            Self::Network { model, .. } => Some(model.maps()),
            Self::Analytic => None,
        }
    }
}

/// Options of [`serve`].
#[derive(Debug)]
pub struct ServeConfig {
    /// Service-name prefix (tests run side by side).
    pub prefix: String,
    /// The backend.
    pub backend: Backend,
    /// Grasp source.
    pub grasps: GraspSource,
    /// Grasp detector settings (depths, clearances; both sources).
    pub grasp: GraspConfig,
    /// Stop after this many estimates (`None`: until a signal).
    pub max_frames: Option<u64>,
    /// Stop if no frame arrives for this long (`None`: wait forever).
    pub idle_timeout: Option<Duration>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct ServeReport {
    /// Estimates published.
    pub estimates: u64,
    /// Frames skipped because a newer one was waiting.
    pub skipped: u64,
    /// Frames refused (bad header or size), with the last reason.
    pub refused: u64,
    /// Why the last refused frame was refused.
    pub last_refusal: Option<String>,
    /// Frame processing time (µs): receive → publish.
    pub processing_us: Histogram<u64>,
}

/// Builds one estimate from a frame (and, for the oracle, its ground truth).
pub fn estimate(
    backend: &mut Backend,
    source: &mut GraspSource,
    frame: &FrameView<'_>,
    truth: Option<&GroundTruth>,
    grasp_cfg: &GraspConfig,
) -> Result<SceneEstimate> {
    let mut out = SceneEstimate::empty();
    let h = frame.header();
    out.source_frame_seq = h.seq;
    out.source_stamp_ns = h.stamp_ns;
    out.camera_pose = h.camera_pose;
    out.intrinsics = h.intrinsics;
    let boxes: Vec<BoundingBox> = match backend {
        Backend::AdjNet {
            model,
            threshold,
            nms_iou,
        } => {
            let c = model.contract();
            let raw = model.infer_frame(frame)?;
            let d = decode(
                raw,
                &c,
                *threshold,
                *nms_iou,
                frame.width() as f32,
                frame.height() as f32,
            )?;
            out.backend = PerceptionBackend::AdjNet.code();
            out.n_classes = c.classes.min(MAX_CLASSES) as u32;
            for (row, p) in out.class_probs.iter_mut().zip(&d.class_probs) {
                let k = p.len().min(MAX_CLASSES);
                row[..k].copy_from_slice(&p[..k]);
            }
            out.set_adjacency(&d.adjacency);
            d.boxes
        }
        Backend::Oracle(oracle) => {
            let truth = truth.ok_or_else(|| {
                PerceptionError::Frame(format!("no ground truth for frame {}", h.seq))
            })?;
            let v = oracle.estimate(truth, h)?;
            out.backend = PerceptionBackend::Oracle.code();
            out.n_classes = 2;
            for row in out.class_probs.iter_mut().take(v.boxes.len()) {
                row[0] = 1.0;
            }
            out.set_adjacency(&v.adjacency);
            v.boxes
        }
    };
    let n = boxes.len().min(MAX_OBJECTS);
    out.boxes[..n].copy_from_slice(&boxes[..n]);
    out.n_objects = n as u32;
    for (i, b) in boxes[..n].iter().enumerate() {
        if let Some(p) = object_position(frame, b, &grasp_cfg.bin) {
            out.positions[i] = p.as_vec3().to_array();
            out.position_valid |= 1 << i;
        }
    }
    let g = match source {
        GraspSource::Network { model, maps } => {
            let m = model.infer(frame)?;
            HeightMap::from_frame(frame, grasp_cfg.cell).map_or_else(Vec::new, |map| {
                let mut g = grasps_from_maps(frame, &map, m, &boxes[..n], grasp_cfg, maps);
                fill_in(frame, &map, &boxes[..n], grasp_cfg, &mut g);
                g
            })
        }
        GraspSource::Analytic => grasps(frame, &boxes[..n], grasp_cfg),
    };
    let k = g.len().min(MAX_GRASPS);
    // What a grasp that went wrong was chosen from: the camera this frame was
    // taken from and every grasp offered (`RUST_LOG=duqim_perception::serve=debug`).
    if tracing::enabled!(tracing::Level::DEBUG) {
        let (p, o) = (h.camera_pose.position, h.camera_pose.orientation);
        tracing::debug!(
            "frame {}: camera at ({:.4}, {:.4}, {:.4}) rotation [{:.4}, {:.4}, {:.4}, {:.4}], {n} objects, {} grasps",
            h.seq,
            p[0],
            p[1],
            p[2],
            o[0],
            o[1],
            o[2],
            o[3],
            g.len()
        );
        for c in &g[..k] {
            let t = c.pose.position;
            tracing::debug!(
                "  object {}: TCP ({:.3}, {:.3}, {:.3}) width {:.3} quality {:.3}",
                c.object,
                t[0],
                t[1],
                t[2],
                c.width,
                c.quality
            );
        }
    }
    out.grasps[..k].copy_from_slice(&g[..k]);
    out.n_grasps = k as u32;
    out.validate()?;
    Ok(out)
}

fn publish(p: &Publisher<Ipc, SceneEstimate, ()>, mut s: SceneEstimate, seq: u64) -> Result<()> {
    s.seq = seq;
    s.stamp_ns = monotonic_ns();
    let sample = p.loan_uninit().map_err(ipc("loan scene"))?;
    sample.write_payload(s).send().map_err(ipc("send scene"))?;
    Ok(())
}

/// Publishes the network's maps of the frame `h` zero-copy.
fn publish_maps(
    p: &Publisher<Ipc, [f32], GraspMapHeader>,
    h: &CameraFrameHeader,
    maps: &[f32],
    seq: u64,
) -> Result<()> {
    let header = GraspMapHeader {
        seq,
        stamp_ns: monotonic_ns(),
        source_frame_seq: h.seq,
        source_stamp_ns: h.stamp_ns,
        width: h.width,
        height: h.height,
        planes: MAP_PLANES as u32,
        _pad: 0,
        camera_pose: h.camera_pose,
        intrinsics: h.intrinsics,
    };
    header.validate(maps.len())?;
    let mut sample = p
        .loan_slice_uninit(maps.len())
        .map_err(ipc("loan grasp maps"))?;
    *sample.user_header_mut() = header;
    sample
        .write_from_slice(maps)
        .send()
        .map_err(ipc("send grasp maps"))?;
    Ok(())
}

/// Serves scene estimates until a signal, `max_frames` or the idle timeout.
pub fn serve(mut cfg: ServeConfig) -> Result<ServeReport> {
    let node = services::process_node("duqim-perception", &cfg.prefix)?;
    let camera = services::slice_subscriber(&node, &cfg.prefix, &services::CAMERA_FRAME)?;
    let truth_sub = if matches!(cfg.backend, Backend::Oracle(_)) {
        Some(services::subscriber(
            &node,
            &cfg.prefix,
            &services::GROUND_TRUTH,
        )?)
    } else {
        None
    };
    let scene = services::publisher(&node, &cfg.prefix, &services::SCENE)?;
    let refusals = services::publisher(&node, &cfg.prefix, &services::FRAME_REFUSAL)?;
    let maps_pub = if matches!(cfg.grasps, GraspSource::Network { .. }) {
        Some(services::slice_publisher(
            &node,
            &cfg.prefix,
            &services::GRASP_MAPS,
        )?)
    } else {
        None
    };
    let mut report = ServeReport {
        estimates: 0,
        skipped: 0,
        refused: 0,
        last_refusal: None,
        processing_us: Histogram::new_with_bounds(1, 60_000_000, 3)
            .map_err(|e| PerceptionError::Config(e.to_string()))?,
    };
    tracing::info!(
        "ready ({}, {} grasps)",
        match &cfg.backend {
            Backend::AdjNet { .. } => "Adj-Net",
            Backend::Oracle(_) => "ORACLE",
        },
        match &cfg.grasps {
            GraspSource::Network { .. } => "grasp network",
            GraspSource::Analytic => "analytic",
        }
    );
    // Truths that go with frames (frame_seq ≠ 0), newest last.
    let mut truths: VecDeque<GroundTruth> = VecDeque::with_capacity(8);
    let mut last_frame = Instant::now();
    let drain_truths = |truths: &mut VecDeque<GroundTruth>| -> Result<()> {
        if let Some(sub) = &truth_sub {
            while let Some(t) = sub.receive().map_err(ipc("ground truth receive"))? {
                if t.frame_seq != 0 {
                    if truths.len() == 8 {
                        truths.pop_front();
                    }
                    truths.push_back(*t.payload());
                }
            }
        }
        Ok(())
    };
    loop {
        if !services::keep_running(&node, Duration::from_micros(500)) {
            break;
        }
        drain_truths(&mut truths)?;
        let mut newest = None;
        while let Some(s) = camera.receive().map_err(ipc("camera receive"))? {
            if newest.is_some() {
                report.skipped += 1;
            }
            newest = Some(s);
        }
        let Some(sample) = newest else {
            if cfg.idle_timeout.is_some_and(|t| last_frame.elapsed() > t) {
                break;
            }
            continue;
        };
        last_frame = Instant::now();
        let t0 = Instant::now();
        let header: CameraFrameHeader = *sample.user_header();
        let view = match FrameView::new(header, sample.payload()) {
            Ok(v) => v,
            Err(e) => {
                refuse(&mut report, &refusals, &header, &e)?;
                continue;
            }
        };
        let truth = if truth_sub.is_some() {
            // The simulator sends a frame's truth right after the frame.
            let deadline = Instant::now() + Duration::from_millis(200);
            loop {
                drain_truths(&mut truths)?;
                if let Some(t) = truths.iter().rev().find(|t| t.frame_seq == header.seq) {
                    break Some(*t);
                }
                if Instant::now() > deadline {
                    break None;
                }
                std::thread::sleep(Duration::from_micros(200));
            }
        } else {
            None
        };
        match estimate(
            &mut cfg.backend,
            &mut cfg.grasps,
            &view,
            truth.as_ref(),
            &cfg.grasp,
        ) {
            Ok(s) => {
                drop(sample);
                if let (Some(p), Some(m)) = (&maps_pub, cfg.grasps.maps()) {
                    publish_maps(p, &header, m, report.estimates + 1)?;
                }
                publish(&scene, s, report.estimates + 1)?;
                report.estimates += 1;
                report
                    .processing_us
                    .saturating_record(t0.elapsed().as_micros() as u64);
            }
            // A frame the models cannot take, or one they answered with
            // non-finite values: refused and counted, the next one may do.
            Err(e @ (PerceptionError::Frame(_) | PerceptionError::Inference(_))) => {
                refuse(&mut report, &refusals, &header, &e)?;
            }
            Err(e) => return Err(e),
        }
        if cfg.max_frames.is_some_and(|m| report.estimates >= m) {
            break;
        }
    }
    Ok(report)
}

/// Counts a refused frame and says why: to the planner, which waits for this
/// frame's estimate (`duqim/v1/perception/refusal`), and in the log, at once
/// for the first and then for every hundredth, so that a camera whose frames
/// the models cannot take shows while it happens, not only in the report.
fn refuse(
    report: &mut ServeReport,
    refusals: &Publisher<Ipc, FrameRefusal, ()>,
    frame: &CameraFrameHeader,
    why: &dyn core::fmt::Display,
) -> Result<()> {
    report.refused += 1;
    let why = why.to_string();
    let seq = frame.seq;
    if report.refused == 1 || report.refused.is_multiple_of(100) {
        tracing::warn!("frame {seq} refused ({} so far): {why}", report.refused);
    }
    refusals
        .send_copy(FrameRefusal::new(seq, frame.stamp_ns, &why))
        .map_err(ipc("send frame refusal"))?;
    report.last_refusal = Some(why);
    Ok(())
}
