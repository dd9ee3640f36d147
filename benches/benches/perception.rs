//! Adj-Net inference with ONNX Runtime on one thread (the committed
//! `models/adjnet.onnx`, 320×240), and decoding its outputs. Needs the
//! onnxruntime library (`training/setup_venv.sh`; scripts/test.sh sets
//! ORT_DYLIB_PATH).

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_perception::adjnet::{AdjNet, decode};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn perception(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/adjnet.onnx");
    let mut model = AdjNet::load(&path, 1).unwrap_or_else(|e| panic!("{e}"));
    let k = model.contract();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rgb: Vec<u8> = (0..k.width * k.height * 3).map(|_| rng.random()).collect();
    c.bench_function("adjnet inference 320x240 (ort, 1 thread)", |b| {
        b.iter(|| {
            model.infer(&rgb, k.width, k.height).unwrap();
        })
    });
    let raw = model.infer(&rgb, k.width, k.height).unwrap().clone();
    c.bench_function("adjnet decode (threshold 0.5, NMS 0.7)", |b| {
        b.iter(|| decode(&raw, &k, 0.5, 0.7, k.width as f32, k.height as f32).unwrap())
    });
}

criterion_group!(benches, perception);
criterion_main!(benches);
