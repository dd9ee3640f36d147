//! Adj-Net through ort against PyTorch, and the contract errors.
//!
//! `scripts/test.sh` prepares `$DUQIM_PARITY_DIR` (default `target/parity`):
//! it trains a tiny Adj-Net for a few steps on generated scenes, exports it
//! (`tiny.onnx`), writes PyTorch's outputs on some images (`reference.json`)
//! and a model with another I/O contract (`other_io.onnx`).

use std::path::PathBuf;

use duqim_perception::PerceptionError;
use duqim_perception::adjnet::{AdjNet, Contract, decode, fill_input};
use duqim_perception::eval::dataset::{read_frame, read_rgb};
use duqim_perception::frame::FrameView;

fn parity_dir() -> PathBuf {
    let dir = std::env::var("DUQIM_PARITY_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/parity"));
    assert!(
        dir.join("reference.json").is_file(),
        "{} has no reference.json: run `bash scripts/test.sh`, which trains and exports the tiny model first",
        dir.display()
    );
    dir
}

/// Largest |ort − PyTorch| over the images of `reference` (a file
/// `adjnet.parity` wrote), each run through `infer`.
fn worst_difference(
    reference: &str,
    mut infer: impl FnMut(&serde_json::Value) -> duqim_perception::adjnet::RawOutputs,
) -> (f32, usize) {
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parity_dir().join(reference)).unwrap())
            .unwrap();
    let images = reference["images"].as_array().unwrap();
    assert!(images.len() >= 2);
    let mut worst = 0.0f32;
    for img in images {
        let raw = infer(img);
        for (name, got) in [
            ("class_logits", &raw.class_logits),
            ("boxes", &raw.boxes),
            ("adjacency", &raw.adjacency),
        ] {
            let want: Vec<f32> = img[name]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect();
            assert_eq!(want.len(), got.len(), "{name} length");
            for (a, b) in want.iter().zip(got.iter()) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    (worst, images.len())
}

#[test]
fn ort_outputs_equal_pytorch_within_1e_4() {
    let mut model = AdjNet::load(&parity_dir().join("tiny.onnx"), 1).unwrap();
    assert_eq!(model.contract().channels, 3);
    let (worst, n) = worst_difference("reference.json", |img| {
        let (w, h, rgb) = read_rgb(std::path::Path::new(img["image"].as_str().unwrap())).unwrap();
        model.infer(&rgb, w, h).unwrap().clone()
    });
    assert!(worst <= 1e-4, "largest |ort − PyTorch| = {worst}");
    eprintln!("largest |ort − PyTorch| over {n} images: {worst:.2e}");
}

/// An RGB-D Adj-Net reads the frame's depth as training read the data set's
/// depth PNG (metres, nothing nearer than the robot's own fingers): the same
/// outputs from the same view.
#[test]
fn an_rgbd_model_reads_depth_from_the_frame_as_training_read_it() {
    let mut model = AdjNet::load(&parity_dir().join("tiny-rgbd.onnx"), 1).unwrap();
    assert_eq!(model.contract().channels, 4);
    let (worst, n) = worst_difference("reference-rgbd.json", |img| {
        assert_eq!(img["channels"], 4);
        let view = read_frame(
            std::path::Path::new(img["root"].as_str().unwrap()),
            img["id"].as_str().unwrap(),
        )
        .unwrap();
        let frame = FrameView::new(view.header, &view.bytes).unwrap();
        model.infer_frame(&frame).unwrap().clone()
    });
    assert!(worst <= 1e-4, "largest |ort − PyTorch| = {worst}");
    eprintln!("RGB-D: largest |ort − PyTorch| over {n} images: {worst:.2e}");
    // RGB bytes alone are refused, with what to call instead.
    let c = model.contract();
    let err = model
        .infer(&vec![0; c.width * c.height * 3], c.width, c.height)
        .unwrap_err();
    assert!(err.to_string().contains("infer_frame"), "{err}");
}

#[test]
fn a_model_with_another_contract_is_refused_with_a_clear_error() {
    let dir = parity_dir();
    let err = AdjNet::load(&dir.join("other_io.onnx"), 1).unwrap_err();
    assert!(
        matches!(err, PerceptionError::ModelContract { .. }),
        "{err}"
    );
    let msg = err.to_string();
    assert!(msg.contains("outputs are [\"features\"]"), "{msg}");
    assert!(msg.contains("models/README.md"), "{msg}");
}

#[test]
fn a_missing_or_corrupt_model_file_is_a_model_error() {
    let err = AdjNet::load(std::path::Path::new("/nonexistent/adjnet.onnx"), 1).unwrap_err();
    assert!(matches!(err, PerceptionError::Model { .. }), "{err}");
    let junk = std::env::temp_dir().join(format!("duqim-junk-{}.onnx", std::process::id()));
    std::fs::write(&junk, b"not a model").unwrap();
    let err = AdjNet::load(&junk, 1).unwrap_err();
    let _ = std::fs::remove_file(&junk);
    assert!(matches!(err, PerceptionError::Model { .. }), "{err}");
}

#[test]
fn a_wrong_shaped_frame_is_refused_and_names_the_size_the_model_takes() {
    let dir = parity_dir();
    let mut model = AdjNet::load(&dir.join("tiny.onnx"), 1).unwrap();
    let c = model.contract();
    let err = model.infer(&vec![0; 640 * 480 * 3], 640, 480).unwrap_err();
    assert!(matches!(err, PerceptionError::Frame(_)), "{err}");
    assert!(
        err.to_string()
            .contains(&format!("{}×{}", c.width, c.height)),
        "{err}"
    );
    // Right size, truncated bytes.
    let err = model.infer(&[0; 100], c.width, c.height).unwrap_err();
    assert!(matches!(err, PerceptionError::Frame(_)), "{err}");
    // The model still works afterwards.
    assert!(
        model
            .infer(&vec![128; c.width * c.height * 3], c.width, c.height)
            .is_ok()
    );
}

#[test]
fn preprocessing_is_planar_rgb_in_0_to_255() {
    let c = Contract {
        channels: 3,
        height: 2,
        width: 2,
        queries: 1,
        classes: 2,
    };
    let rgb = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12];
    let mut input = vec![0.0; 12];
    fill_input(&mut input, &rgb, 2, 2, &c).unwrap();
    assert_eq!(
        input,
        vec![
            1.0, 4.0, 7.0, 10.0, 2.0, 5.0, 8.0, 11.0, 3.0, 6.0, 9.0, 12.0
        ]
    );
}

#[test]
fn duplicate_suppression_keeps_the_better_of_two_overlapping_boxes() {
    use duqim_perception::adjnet::RawOutputs;
    let c = Contract {
        channels: 3,
        height: 100,
        width: 100,
        queries: 3,
        classes: 2,
    };
    // Queries 0 and 1 are the same box (1 more confident); 2 is elsewhere.
    let raw = RawOutputs {
        class_logits: vec![2.0, 0.0, 3.0, 0.0, 2.5, 0.0],
        boxes: vec![0.3, 0.3, 0.2, 0.2, 0.31, 0.3, 0.2, 0.2, 0.8, 0.8, 0.1, 0.1],
        adjacency: vec![0.0; 9],
    };
    let all = decode(&raw, &c, 0.5, 1.0, 100.0, 100.0).unwrap();
    assert_eq!(all.queries, vec![1, 2, 0]);
    let kept = decode(&raw, &c, 0.5, 0.7, 100.0, 100.0).unwrap();
    assert_eq!(kept.queries, vec![1, 2]);
    assert_eq!(kept.adjacency.len(), 2);
}

#[test]
fn decoding_keeps_confident_queries_best_first_with_their_submatrix() {
    use duqim_perception::adjnet::RawOutputs;
    let c = Contract {
        channels: 3,
        height: 100,
        width: 200,
        queries: 3,
        classes: 2,
    };
    // Query 0: P(object) ≈ 0.88, query 1: ≈ 0.12, query 2: ≈ 0.98.
    let raw = RawOutputs {
        class_logits: vec![2.0, 0.0, 0.0, 2.0, 4.0, 0.0],
        boxes: vec![0.5, 0.5, 0.2, 0.4, 0.1, 0.1, 0.1, 0.1, 0.25, 0.5, 0.5, 1.0],
        adjacency: vec![0.0, 0.3, 0.9, 0.2, 0.0, 0.4, 0.1, 0.6, 0.0],
    };
    let d = decode(&raw, &c, 0.5, 1.0, 200.0, 100.0).unwrap();
    assert_eq!(d.queries, vec![2, 0]);
    assert!((d.boxes[0].x_min - 0.0).abs() < 1e-4 && (d.boxes[0].x_max - 100.0).abs() < 1e-4);
    assert!((d.boxes[1].x_min - 80.0).abs() < 1e-4 && (d.boxes[1].y_max - 70.0).abs() < 1e-4);
    // Rows/columns follow the kept order: [q2, q0].
    assert_eq!(d.adjacency.len(), 2);
    assert!((d.adjacency.row(0)[1] - 0.1).abs() < 1e-6);
    assert!((d.adjacency.row(1)[0] - 0.9).abs() < 1e-6);
    assert!(decode(&raw, &c, 1.5, 1.0, 200.0, 100.0).is_err());
    assert!(decode(&raw, &c, 0.5, f32::NAN, 200.0, 100.0).is_err());
}
