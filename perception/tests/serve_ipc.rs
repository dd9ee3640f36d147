//! `duqim-perception run` against `duqim-sim` over iceoryx2: three processes.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use duqim_shared::msg::{GraspPlane, PerceptionBackend, SceneEstimate};
use duqim_shared::panda::{READY, camera_pose};
use duqim_shared::services;
use duqim_testkit::Running;

static SERIAL: Mutex<()> = Mutex::new(());

fn start_sim(prefix: &str) -> Running {
    start_sim_with(prefix, &[])
}

fn start_sim_with(prefix: &str, extra: &[&str]) -> Running {
    Running::spawn(
        Command::new(duqim_testkit::binary("duqim-sim"))
            .args([
                "run",
                "--family",
                "orderly",
                "--seed",
                "3",
                "--realtime",
                "--camera-period",
                "150",
            ])
            .args(["--max-ticks", "20000", "--prefix", prefix])
            .args(extra),
        "duqim-sim",
    )
}

fn start_perception(prefix: &str, extra: &[&str]) -> Running {
    Running::spawn(
        Command::new(env!("CARGO_BIN_EXE_duqim-perception"))
            .args([
                "run",
                "--prefix",
                prefix,
                "--max-frames",
                "4",
                "--idle-timeout",
                "15",
            ])
            .args(extra),
        "duqim-perception",
    )
}

fn collect(prefix: &str, n: usize) -> Vec<SceneEstimate> {
    let node = services::node("test-scene").unwrap();
    let sub = services::subscriber(&node, prefix, &services::SCENE).unwrap();
    let mut out = Vec::new();
    let t = Instant::now();
    while out.len() < n && t.elapsed() < Duration::from_secs(40) {
        while let Some(s) = sub.receive().unwrap() {
            out.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    out
}

#[test]
fn the_oracle_serves_labelled_estimates_with_the_frames_camera_pose() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("test-perc-oracle-{}/", std::process::id());
    let grasp_model = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/grasp.onnx");
    let _perception = start_perception(
        &prefix,
        &[
            "--backend",
            "oracle",
            "--grasps",
            "network",
            "--grasp-model",
            grasp_model.to_str().unwrap(),
        ],
    );
    let node = services::node("test-grasp-maps").unwrap();
    let maps = services::slice_subscriber(&node, &prefix, &services::GRASP_MAPS).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let _sim = start_sim(&prefix);
    let got = collect(&prefix, 3);
    // The network's maps went out zero-copy for the frames the estimates came from.
    let mut map_frames = Vec::new();
    while let Some(m) = maps.receive().unwrap() {
        let h = *m.user_header();
        h.validate(m.payload().len()).unwrap();
        let q = h.plane(m.payload(), GraspPlane::Quality);
        assert!(q.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(
            q.iter().any(|&v| v > 0.1),
            "some grasp quality on the scene"
        );
        map_frames.push(h.source_frame_seq);
    }
    assert!(!map_frames.is_empty(), "no grasp maps");
    assert!(
        map_frames
            .iter()
            .any(|f| got.iter().any(|s| s.source_frame_seq == *f)),
        "maps {map_frames:?} match no estimate's frame"
    );
    assert!(got.len() >= 3, "only {} estimates", got.len());
    let want = camera_pose(&READY);
    for s in &got {
        s.validate().unwrap();
        assert_eq!(s.backend, PerceptionBackend::Oracle.code());
        assert!(s.source_frame_seq > 0);
        assert!(s.n_objects >= 1, "no object seen from the ready pose");
        assert!(s.n_grasps >= 1);
        let p = s.camera_pose.to_affine();
        assert!(
            (p.translation - want.translation).length() < 0.01,
            "camera pose {:?}",
            p.translation
        );
        for g in s.grasps() {
            // The grasp centre lies in (or at the edge of) its object's box.
            let b = s.boxes[g.object as usize];
            assert!(
                g.u > b.x_min - 3.0
                    && g.u < b.x_max + 3.0
                    && g.v > b.y_min - 3.0
                    && g.v < b.y_max + 3.0
            );
        }
    }
    assert!(
        got.windows(2)
            .all(|w| w[1].source_frame_seq > w[0].source_frame_seq)
    );
}

fn tiny_model() -> PathBuf {
    let dir = std::env::var("DUQIM_PARITY_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/parity"));
    let model = dir.join("tiny.onnx");
    assert!(
        model.is_file(),
        "{} is missing: run `bash scripts/test.sh`",
        model.display()
    );
    model
}

#[test]
fn a_frame_the_model_cannot_take_is_refused_to_the_planner_with_the_reason() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let model = tiny_model();
    let prefix = format!("test-perc-refusal-{}/", std::process::id());
    let node = services::node("test-refusal").unwrap();
    let refusals = services::subscriber(&node, &prefix, &services::FRAME_REFUSAL).unwrap();
    let scenes = services::subscriber(&node, &prefix, &services::SCENE).unwrap();
    let _perception = start_perception(
        &prefix,
        &[
            "--backend",
            "adjnet",
            "--model",
            model.to_str().unwrap(),
            "--grasps",
            "analytic",
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    // The model takes 320×240; this camera sends 640×480.
    let _sim = start_sim_with(&prefix, &["--width", "640", "--height", "480"]);
    let mut got = Vec::new();
    let t = Instant::now();
    while got.len() < 2 && t.elapsed() < Duration::from_secs(40) {
        while let Some(r) = refusals.receive().unwrap() {
            got.push(*r.payload());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(got.len() >= 2, "only {} refusals in 40 s", got.len());
    assert!(got[0].frame_seq < got[1].frame_seq && got[0].frame_stamp_ns > 0);
    let why = got[0].reason();
    assert!(why.contains("640") && why.contains("320"), "{why}");
    assert!(
        scenes.receive().unwrap().is_none(),
        "a refused frame gave an estimate"
    );
}

#[test]
fn adjnet_serves_estimates_from_sim_frames() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let model = tiny_model();
    let prefix = format!("test-perc-adjnet-{}/", std::process::id());
    let _perception = start_perception(
        &prefix,
        &[
            "--backend",
            "adjnet",
            "--model",
            model.to_str().unwrap(),
            "--threshold",
            "0.0",
            "--nms",
            "1.0",
            "--grasps",
            "analytic",
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    let _sim = start_sim(&prefix);
    let got = collect(&prefix, 3);
    assert!(got.len() >= 3, "only {} estimates", got.len());
    for s in &got {
        s.validate().unwrap();
        assert_eq!(s.backend, PerceptionBackend::AdjNet.code());
        // Threshold 0 without NMS keeps every query, capped at 32.
        assert_eq!(s.n_objects, 32);
        assert_eq!(s.n_classes, 2);
    }
}
