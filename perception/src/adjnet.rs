//! Adj-Net through ONNX Runtime: the I/O contract, preprocessing and decoding.
//!
//! Contract (written by `training/adjnet/export.py`, documented in
//! `models/README.md`): input `image` f32 `[B, C, H, W]`, C = 3 (RGB in
//! 0..255) or C = 4 (RGB-D: RGB, then depth in metres, 0 = no reading, as the
//! grasp network's input; the graph normalises both); outputs `class_logits` `[B, q, c+1]` (last = no
//! object), `boxes` `[B, q, 4]` normalised (cx, cy, w, h), `adjacency`
//! `[B, q, q]`, `adjacency[b, i, j]` = P(query i rests directly on query j).

use std::path::{Path, PathBuf};

use duqim_shared::MAX_OBJECTS;
use duqim_shared::adjacency::Adjacency;
use duqim_shared::msg::{BoundingBox, MAX_CLASSES};
use ort::session::Session;
use ort::value::TensorRef;

use crate::error::{PerceptionError, Result};
use crate::frame::{FrameView, fill_rgbd};
use crate::runtime;

/// The model's name in contract errors.
const MODEL_NAME: &str = "Adj-Net";
/// Input name.
pub const INPUT: &str = "image";
/// Output names, in order.
pub const OUTPUTS: [&str; 3] = ["class_logits", "boxes", "adjacency"];

/// What a loaded model takes and gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contract {
    /// Input channels: 3 (RGB) or 4 (RGB-D).
    pub channels: usize,
    /// Input height (px).
    pub height: usize,
    /// Input width (px).
    pub width: usize,
    /// Queries `q`.
    pub queries: usize,
    /// Classes including "no object" (`c + 1`).
    pub classes: usize,
}

/// The raw outputs of one image, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawOutputs {
    /// `[q, c+1]` class logits.
    pub class_logits: Vec<f32>,
    /// `[q, 4]` normalised cx, cy, w, h.
    pub boxes: Vec<f32>,
    /// `[q, q]` adjacency probabilities.
    pub adjacency: Vec<f32>,
}

/// Detections kept from one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detections {
    /// Boxes in pixels, best object probability first; `score` = P(object).
    pub boxes: Vec<BoundingBox>,
    /// Class probabilities per kept detection (`c + 1` entries, last = no object).
    pub class_probs: Vec<Vec<f32>>,
    /// The `N_V × N_V` adjacency among the kept detections (zero diagonal).
    pub adjacency: Adjacency,
    /// The query each detection came from.
    pub queries: Vec<usize>,
}

/// Checks a model's declared inputs and outputs against the contract.
fn contract_of(path: &Path, session: &Session) -> Result<Contract> {
    let bad = |detail: String| PerceptionError::ModelContract {
        path: path.to_path_buf(),
        model: MODEL_NAME,
        detail,
    };
    let io = runtime::check_io(path, MODEL_NAME, session, &[INPUT], &OUTPUTS)?;
    let shape = &io.inputs[0];
    if shape.len() != 4 || !(shape[1] == 3 || shape[1] == 4) || shape[2] < 16 || shape[3] < 16 {
        return Err(bad(format!(
            "input shape is {shape:?}, expected [batch, 3, H, W] (RGB) or [batch, 4, H, W] (RGB-D)"
        )));
    }
    let (height, width) = (shape[2] as usize, shape[3] as usize);
    let (logits, boxes, adj) = (&io.outputs[0], &io.outputs[1], &io.outputs[2]);
    if logits.len() != 3 || boxes.len() != 3 || adj.len() != 3 {
        return Err(bad(format!(
            "output ranks are {}, {}, {}; expected 3 each",
            logits.len(),
            boxes.len(),
            adj.len()
        )));
    }
    let (q, c) = (logits[1], logits[2]);
    if q < 1 || c < 2 || c as usize > MAX_CLASSES {
        return Err(bad(format!(
            "class_logits is {logits:?}; expected [batch, q, c+1] with 2 ≤ c+1 ≤ {MAX_CLASSES}"
        )));
    }
    if boxes[1] != q || boxes[2] != 4 {
        return Err(bad(format!("boxes is {boxes:?}, expected [batch, {q}, 4]")));
    }
    if adj[1] != q || adj[2] != q {
        return Err(bad(format!(
            "adjacency is {adj:?}, expected [batch, {q}, {q}]"
        )));
    }
    Ok(Contract {
        channels: shape[1] as usize,
        height,
        width,
        queries: q as usize,
        classes: c as usize,
    })
}

/// A loaded Adj-Net with its input buffer.
pub struct AdjNet {
    session: Session,
    contract: Contract,
    path: PathBuf,
    input: Vec<f32>,
    raw: RawOutputs,
}

impl core::fmt::Debug for AdjNet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AdjNet")
            .field("path", &self.path)
            .field("contract", &self.contract)
            .finish_non_exhaustive()
    }
}

impl AdjNet {
    /// Loads `path` with `threads` intra-op threads and checks its contract.
    pub fn load(path: &Path, threads: usize) -> Result<Self> {
        let session = runtime::session(path, threads)?;
        let contract = contract_of(path, &session)?;
        Ok(Self {
            input: vec![0.0; contract.channels * contract.height * contract.width],
            raw: RawOutputs {
                class_logits: vec![0.0; contract.queries * contract.classes],
                boxes: vec![0.0; contract.queries * 4],
                adjacency: vec![0.0; contract.queries * contract.queries],
            },
            session,
            contract,
            path: path.to_path_buf(),
        })
    }

    /// The model's contract.
    pub fn contract(&self) -> Contract {
        self.contract
    }

    /// Runs an RGB model on an RGB8 image (`width·height·3` bytes,
    /// row-major), read in place (e.g. straight from the camera's
    /// shared-memory slice). An RGB-D model needs the whole frame:
    /// [`AdjNet::infer_frame`].
    pub fn infer(&mut self, rgb: &[u8], width: usize, height: usize) -> Result<&RawOutputs> {
        if self.contract.channels != 3 {
            return Err(PerceptionError::Frame(format!(
                "{} takes RGB-D; give it the whole frame (AdjNet::infer_frame)",
                self.path.display()
            )));
        }
        fill_input(&mut self.input, rgb, width, height, &self.contract)?;
        self.run()
    }

    /// Runs the model on a camera frame: its RGB, and its depth too where the
    /// model takes RGB-D.
    pub fn infer_frame(&mut self, frame: &FrameView<'_>) -> Result<&RawOutputs> {
        let c = self.contract;
        if c.channels == 4 {
            fill_rgbd(&mut self.input, frame, MODEL_NAME, c.width, c.height)?;
        } else {
            fill_input(
                &mut self.input,
                frame.rgb(),
                frame.width(),
                frame.height(),
                &c,
            )?;
        }
        self.run()
    }

    /// One inference on the filled input buffer; every output checked finite.
    fn run(&mut self) -> Result<&RawOutputs> {
        let c = self.contract;
        let input = TensorRef::from_array_view((
            [1usize, c.channels, c.height, c.width],
            self.input.as_slice(),
        ))
        .map_err(|e| PerceptionError::Inference(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![INPUT => input])
            .map_err(|e| PerceptionError::Inference(e.to_string()))?;
        for (name, dst) in OUTPUTS.iter().zip([
            &mut self.raw.class_logits,
            &mut self.raw.boxes,
            &mut self.raw.adjacency,
        ]) {
            let value = outputs
                .get(name)
                .ok_or_else(|| PerceptionError::Inference(format!("no output {name}")))?;
            let (_, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| PerceptionError::Inference(format!("{name}: {e}")))?;
            if data.len() != dst.len() {
                return Err(PerceptionError::Inference(format!(
                    "{name} has {} values, expected {}",
                    data.len(),
                    dst.len()
                )));
            }
            if let Some(bad) = data.iter().find(|v| !v.is_finite()) {
                return Err(PerceptionError::Inference(format!(
                    "{name} holds {bad}: the model produced a non-finite value"
                )));
            }
            dst.copy_from_slice(data);
        }
        Ok(&self.raw)
    }
}

/// RGB8 HWC bytes → the model's f32 CHW input (values 0..255).
pub fn fill_input(
    input: &mut [f32],
    rgb: &[u8],
    width: usize,
    height: usize,
    c: &Contract,
) -> Result<()> {
    if width != c.width || height != c.height {
        return Err(PerceptionError::Frame(format!(
            "frame is {width}×{height} but the model takes {}×{}; run the camera at that size \
             (duqim-sim --width {} --height {})",
            c.width, c.height, c.width, c.height
        )));
    }
    let pixels = width * height;
    if rgb.len() != pixels * 3 {
        return Err(PerceptionError::Frame(format!(
            "RGB block has {} bytes, expected {} for {width}×{height}",
            rgb.len(),
            pixels * 3
        )));
    }
    let (r, rest) = input.split_at_mut(pixels);
    let (g, b) = rest.split_at_mut(pixels);
    for (k, px) in rgb.chunks_exact(3).enumerate() {
        r[k] = f32::from(px[0]);
        g[k] = f32::from(px[1]);
        b[k] = f32::from(px[2]);
    }
    Ok(())
}

/// Softmax of one row into `out`.
fn softmax(row: &[f32], out: &mut Vec<f32>) {
    let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    out.clear();
    out.extend(row.iter().map(|&x| (x - m).exp()));
    let s: f32 = out.iter().sum();
    out.iter_mut().for_each(|x| *x /= s);
}

/// P(object) a detection needs, the default of `duqim-perception run` and
/// `eval` and of `config/launch.conf`: chosen on the validation split for the
/// committed `models/adjnet.onnx` (the best F1 of OR and OP; its card in
/// `models/README.md`).
pub const OBJECT_THRESHOLD: f32 = 0.9;

/// IoU above which a detection overlapping a better one is dropped (1: off).
pub const NMS_IOU: f32 = 0.5;

/// Keeps queries with P(object) ≥ `threshold` (at most [`MAX_OBJECTS`], best
/// first), drops any whose box overlaps a better one by IoU > `nms_iou`
/// (1 keeps all: a well-trained set predictor has no duplicates, a young one
/// does), and extracts their boxes (pixels of a `width`×`height` image) and
/// their `N_V × N_V` adjacency.
pub fn decode(
    raw: &RawOutputs,
    c: &Contract,
    threshold: f32,
    nms_iou: f32,
    width: f32,
    height: f32,
) -> Result<Detections> {
    if !(0.0..=1.0).contains(&threshold) {
        return Err(PerceptionError::Config(format!(
            "object threshold {threshold} must be in [0, 1]"
        )));
    }
    if !(0.0..=1.0).contains(&nms_iou) {
        return Err(PerceptionError::Config(format!(
            "NMS IoU {nms_iou} must be in [0, 1] (1 turns it off)"
        )));
    }
    let mut probs = Vec::with_capacity(c.classes);
    let mut cand: Vec<(usize, f32, Vec<f32>)> = Vec::new();
    for q in 0..c.queries {
        softmax(
            &raw.class_logits[q * c.classes..(q + 1) * c.classes],
            &mut probs,
        );
        let p_obj = 1.0 - probs[c.classes - 1];
        if p_obj >= threshold {
            cand.push((q, p_obj, probs.clone()));
        }
    }
    cand.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let pixel_box = |q: usize, p: f32| {
        let b = &raw.boxes[q * 4..q * 4 + 4];
        BoundingBox {
            x_min: ((b[0] - b[2] / 2.0) * width).clamp(0.0, width),
            y_min: ((b[1] - b[3] / 2.0) * height).clamp(0.0, height),
            x_max: ((b[0] + b[2] / 2.0) * width).clamp(0.0, width),
            y_max: ((b[1] + b[3] / 2.0) * height).clamp(0.0, height),
            score: p.clamp(0.0, 1.0),
        }
    };
    let mut boxes: Vec<BoundingBox> = Vec::with_capacity(MAX_OBJECTS);
    cand.retain(|&(q, p, _)| {
        if boxes.len() == MAX_OBJECTS {
            return false;
        }
        let b = pixel_box(q, p);
        if nms_iou < 1.0 && boxes.iter().any(|k| k.iou(&b) > nms_iou) {
            return false;
        }
        boxes.push(b);
        true
    });
    let queries: Vec<usize> = cand.iter().map(|c| c.0).collect();
    let adjacency = Adjacency::from_fn(queries.len(), |i, j| {
        raw.adjacency[queries[i] * c.queries + queries[j]].clamp(0.0, 1.0)
    })?;
    Ok(Detections {
        boxes,
        class_probs: cand.into_iter().map(|c| c.2).collect(),
        adjacency,
        queries,
    })
}
