//! Panda model on the controller's and planner's hot paths.

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_shared::panda::{self, IkConfig, JOINTS, Joints, PandaModel, READY, limits};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn random_q(rng: &mut ChaCha8Rng) -> Joints {
    core::array::from_fn(|i| rng.random_range(limits::Q_MIN[i]..limits::Q_MAX[i]))
}

fn kinematics(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let q = random_q(&mut rng);
    let model = PandaModel::default();
    let mut group = c.benchmark_group("panda");
    group.bench_function("fk", |b| b.iter(|| panda::forward(black_box(&q))));
    group.bench_function("jacobian", |b| b.iter(|| panda::jacobian(black_box(&q))));
    group.bench_function("gravity", |b| b.iter(|| model.gravity(black_box(&q))));
    let dq = [0.3; JOINTS];
    group.bench_function("inverse_dynamics", |b| {
        b.iter(|| model.inverse_dynamics(black_box(&q), &dq, &dq, panda::GRAVITY))
    });
    group.finish();
}

fn inverse_kinematics(c: &mut Criterion) {
    // Targets like the planner's: top-down grasps over the bin, seeded at ready.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let ready = panda::tcp_pose(&READY);
    let targets: Vec<_> = (0..64)
        .map(|_| {
            let mut t = ready;
            t.translation += DVec3::new(
                rng.random_range(0.0..0.25),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.35..-0.05),
            );
            t
        })
        .collect();
    let cfg = IkConfig::default();
    let mut i = 0;
    c.bench_function("panda/ik_top_down_grasp", |b| {
        b.iter(|| {
            i = (i + 1) % targets.len();
            panda::solve_ik(black_box(&targets[i]), &READY, &cfg)
        })
    });
}

criterion_group!(benches, kinematics, inverse_kinematics);
criterion_main!(benches);
