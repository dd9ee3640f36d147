//! Adj-Net and grasp network inference with ONNX Runtime on one thread (the
//! committed `models/adjnet.onnx` and `models/grasp.onnx`, 320×240), decoding
//! Adj-Net's outputs, grasps from the network's maps and the depth-based
//! grasp detector on a rendered random pile. Needs the onnxruntime library
//! (`training/setup_venv.sh`; scripts/test.sh sets ORT_DYLIB_PATH).
//!
//! `DUQIM_BENCH_ADJNET_BASELINE=FILE.onnx` also times another Adj-Net (an
//! earlier model) in the same run, so the two figures share the machine's
//! conditions: `git show REV:models/adjnet.onnx > /tmp/old.onnx`.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_perception::adjnet::{AdjNet, decode};

fn perception(c: &mut Criterion) {
    use duqim_benches::Observed;
    use duqim_perception::oracle::OracleConfig;
    use duqim_sim::camera::CameraConfig;
    use duqim_sim::scene::{Family, default_catalogue, generate};
    use duqim_sim::world::World;

    // A rendered random pile seen from the observe pose: an RGB-D model reads
    // its depth too, so both kinds of model are timed on the same frame.
    let scene = generate(
        Family::Random,
        100,
        &default_catalogue(),
        Family::Random.default_counts(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut world = World::new(&scene).unwrap_or_else(|e| panic!("{e}"));
    let cam = CameraConfig::d435_like(320, 240);
    let seen = Observed::new(&mut world, &cam, 3, OracleConfig::default());
    let view = seen.view();

    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/adjnet.onnx");
    let mut model = AdjNet::load(&path, 1).unwrap_or_else(|e| panic!("{e}"));
    let k = model.contract();
    c.bench_function("adjnet inference 320x240 (ort, 1 thread)", |b| {
        b.iter(|| {
            model.infer_frame(&view).unwrap();
        })
    });
    if let Some(other) = std::env::var_os("DUQIM_BENCH_ADJNET_BASELINE") {
        let mut baseline = AdjNet::load(std::path::Path::new(&other), 1)
            .unwrap_or_else(|e| panic!("DUQIM_BENCH_ADJNET_BASELINE: {e}"));
        c.bench_function(
            "adjnet inference 320x240, baseline model (ort, 1 thread)",
            |b| {
                b.iter(|| {
                    baseline.infer_frame(&view).unwrap();
                })
            },
        );
    }
    let raw = model.infer_frame(&view).unwrap().clone();
    c.bench_function("adjnet decode (threshold 0.5, NMS 0.7)", |b| {
        b.iter(|| decode(&raw, &k, 0.5, 0.7, k.width as f32, k.height as f32).unwrap())
    });
    grasp_detector(c, &seen);
}

/// Heightmap grasps for every object of a random pile seen from the observe pose.
fn grasp_detector(c: &mut Criterion, seen: &duqim_benches::Observed) {
    use duqim_perception::grasp::{GraspConfig, HeightMap, grasps};
    use duqim_perception::grasp_net::{GraspNet, MapGraspConfig, grasps_from_maps};

    let (view, boxes) = (seen.view(), &seen.oracle.boxes[..]);
    let cfg = GraspConfig::default();
    c.bench_function("height map 320x240", |b| {
        b.iter(|| HeightMap::from_frame(&view, cfg.cell))
    });
    c.bench_function(
        &format!("grasps, random pile ({} boxes)", boxes.len()),
        |b| b.iter(|| grasps(&view, boxes, &cfg)),
    );
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/grasp.onnx");
    let mut net = GraspNet::load(&path, 1).unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("grasp network inference 320x240 (ort, 1 thread)", |b| {
        b.iter(|| {
            net.infer(&view).unwrap();
        })
    });
    let maps = net.infer(&view).unwrap_or_else(|e| panic!("{e}")).to_vec();
    let map = HeightMap::from_frame(&view, cfg.cell).unwrap_or_else(|| panic!("no depth"));
    let mcfg = MapGraspConfig::default();
    c.bench_function(
        &format!(
            "grasps from the network's maps, random pile ({} boxes)",
            boxes.len()
        ),
        |b| b.iter(|| grasps_from_maps(&view, &map, &maps, boxes, &cfg, &mcfg)),
    );
}

criterion_group!(benches, perception);
criterion_main!(benches);
