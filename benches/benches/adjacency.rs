//! Adjacency algebra on the planner's hot path: eq. (3) + eq. (7), and eq. (4)
//! fusion, at N = 5 and 32 (bounded types) and on a raw q = 300 matrix.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use duqim_shared::adjacency::{self, Adjacency, Association, MatrixRef, Posterior};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn random(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n * n).map(|_| rng.random_range(0.0f32..1.0)).collect()
}

fn bounded(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut group = c.benchmark_group("adjacency");
    for n in [5usize, 32] {
        let a = Adjacency::from_slice(n, &random(n, &mut rng)).unwrap();
        let b = Adjacency::from_slice(n, &random(n, &mut rng)).unwrap();
        group.bench_with_input(BenchmarkId::new("safe_grasp+h_max", n), &a, |bench, a| {
            bench.iter(|| black_box(a).max_entropy())
        });
        let map: Vec<Option<usize>> = (0..n).map(Some).collect();
        let assoc = Association::new(&map, n).unwrap();
        let prior = Posterior::from_view(&a);
        group.bench_with_input(BenchmarkId::new("fuse", n), &b, |bench, b| {
            bench.iter(|| {
                let mut p = prior;
                p.fuse(black_box(b), &assoc).unwrap();
                p
            })
        });
        group.bench_with_input(BenchmarkId::new("support_counts", n), &a, |bench, a| {
            bench.iter(|| black_box(a).support_counts())
        });
    }
    group.finish();
}

fn raw_q300(c: &mut Criterion) {
    let q = 300;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let data = random(q, &mut rng);
    let view = random(q, &mut rng);
    let prev: Vec<f32> = random(q, &mut rng)
        .iter()
        .map(|&p| adjacency::logit(p))
        .collect();
    let assoc: Vec<Option<u16>> = (0..q as u16).map(Some).collect();
    let mut log_out = vec![0.0f32; q];
    let mut fused = vec![0.0f32; q * q];
    let mut group = c.benchmark_group("adjacency");
    group.bench_function("safe_grasp+h_max/q300", |b| {
        b.iter(|| {
            // Validation is part of the cost: raw network output is untrusted.
            let m = MatrixRef::new(black_box(&data), q).unwrap();
            adjacency::max_entropy(m, &mut log_out).unwrap()
        })
    });
    group.bench_function("fuse/q300", |b| {
        b.iter(|| {
            let m = MatrixRef::new(black_box(&view), q).unwrap();
            adjacency::fuse_logits(&prev, q, q, m, &assoc, &mut fused, q).unwrap();
            black_box(fused[1])
        })
    });
    group.finish();
}

criterion_group!(benches, bounded, raw_q300);
criterion_main!(benches);
