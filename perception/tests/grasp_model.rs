//! The grasp network through ort against PyTorch, its input from a frame, and contract errors.
//!
//! `scripts/test.sh` prepares `$DUQIM_PARITY_DIR/grasp` (default
//! `target/parity/grasp`): a tiny grasp network trained for a few steps on
//! generated views (`tiny.onnx`), PyTorch's inputs and maps on some views
//! (`reference.json` + raw f32 files) and a model with another I/O contract.

use std::path::{Path, PathBuf};

use duqim_perception::PerceptionError;
use duqim_perception::eval::dataset::read_frame;
use duqim_perception::frame::FrameView;
use duqim_perception::grasp_net::{GraspNet, fill_input};
use duqim_shared::msg::{CameraFrameHeader, FrameLayout, Intrinsics, Pose};

fn grasp_dir() -> PathBuf {
    let dir = std::env::var("DUQIM_PARITY_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/parity"))
        .join("grasp");
    assert!(
        dir.join("reference.json").is_file(),
        "{} has no reference.json: run `bash scripts/test.sh`, which trains and exports the tiny grasp network first",
        dir.display()
    );
    dir
}

fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

#[test]
fn ort_maps_equal_pytorch_and_the_frame_input_equals_the_training_input() {
    let dir = grasp_dir();
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reference.json")).unwrap())
            .unwrap();
    let mut model = GraspNet::load(&dir.join("tiny.onnx"), 1).unwrap();
    let (w, h) = model.size();
    let views = reference["views"].as_array().unwrap();
    assert!(!views.is_empty());
    let mut worst = 0.0f32;
    for v in views {
        let input = read_f32(&dir.join(v["rgbd"].as_str().unwrap()));
        let want = read_f32(&dir.join(v["maps"].as_str().unwrap()));
        // What duqim-perception builds from a camera frame is what training saw
        // (depth below the self range is dropped: none in these views).
        let view = read_frame(
            Path::new(v["data"].as_str().unwrap()),
            v["id"].as_str().unwrap(),
        )
        .unwrap();
        let frame = FrameView::new(view.header, &view.bytes).unwrap();
        let mut mine = vec![0.0f32; 4 * w * h];
        fill_input(&mut mine, &frame, w, h).unwrap();
        let input_diff = mine
            .iter()
            .zip(&input)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            input_diff < 1e-6,
            "frame input differs from training input by {input_diff}"
        );
        let got = model.infer(&frame).unwrap();
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(&want) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst <= 1e-4, "largest |ort − PyTorch| = {worst}");
    eprintln!(
        "largest |ort − PyTorch| over {} views: {worst:.2e}",
        views.len()
    );
}

#[test]
fn a_model_with_another_contract_or_a_wrong_frame_is_refused() {
    let dir = grasp_dir();
    let err = GraspNet::load(&dir.join("other_io.onnx"), 1).unwrap_err();
    assert!(
        matches!(err, PerceptionError::ModelContract { .. }),
        "{err}"
    );
    let msg = err.to_string();
    assert!(msg.contains("outputs are [\"features\"]"), "{msg}");
    assert!(msg.contains("grasp network"), "{msg}");
    // Adj-Net is not a grasp network.
    let adjnet = dir.join("../tiny.onnx");
    if adjnet.is_file() {
        assert!(matches!(
            GraspNet::load(&adjnet, 1).unwrap_err(),
            PerceptionError::ModelContract { .. }
        ));
    }
    let mut model = GraspNet::load(&dir.join("tiny.onnx"), 1).unwrap();
    let err = model.infer_input(&[0.0; 10]).unwrap_err();
    assert!(matches!(err, PerceptionError::Frame(_)), "{err}");
    let (w, h) = (160usize, 120usize);
    let layout = FrameLayout::rgbd(w, h);
    let bytes = vec![0u8; layout.len()];
    let (w, h) = (w as u32, h as u32);
    let header = CameraFrameHeader::rgbd(w, h, Intrinsics::d435_like(w, h), Pose::IDENTITY);
    let frame = FrameView::new(header, &bytes).unwrap();
    let err = model.infer(&frame).unwrap_err();
    assert!(err.to_string().contains("320×240"), "{err}");
}
