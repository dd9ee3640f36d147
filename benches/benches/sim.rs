//! Simulator hot paths: one physics step with a settled pile, and one RGB-D render.

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_shared::panda::{PandaModel, READY};
use duqim_sim::camera::{CameraConfig, look_at, render};
use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;
use glam::DVec3;
use std::hint::black_box;

fn pile(n: usize) -> World {
    let scene = generate(Family::Random, 11, &default_catalogue(), (n, n)).unwrap();
    World::new(&scene).unwrap()
}

fn physics(c: &mut Criterion) {
    // The Panda (7 links + 2 fingers) over 20 objects settled in the bin,
    // under gravity compensation from the shared model; at the simulator's
    // solver settings (`duqim_sim::world::{SUBSTEPS, SOLVER_PASSES}`, joint
    // limits solved only near them) and, beside them in the same run, with
    // every joint limit solved in every substep as rapier builds them (the
    // simulator before), at rapier's default 4 substeps of one pass, and at 2
    // of one, which changed how grasps hold.
    let (s, p) = (duqim_sim::world::SUBSTEPS, duqim_sim::world::SOLVER_PASSES);
    for (substeps, passes, gating, suffix) in [
        (s, p, true, ""),
        (s, p, false, "_every_limit"),
        (4, 1, false, "_4_substeps_1_pass"),
        (2, 1, false, "_2_substeps_1_pass"),
    ] {
        let mut world = pile(20);
        world.set_substeps(substeps).unwrap();
        world.set_solver_passes(passes).unwrap();
        world.set_limit_gating(gating);
        let model = PandaModel::default();
        world.add_arm(&model, &READY).unwrap();
        world.set_torques(&model.gravity(&READY)).unwrap();
        c.bench_function(&format!("sim/step_arm_20_objects_asleep{suffix}"), |b| {
            b.iter(|| world.step().unwrap())
        });
        // Worst case: every object awake and in contact, as when the arm disturbs the pile.
        c.bench_function(&format!("sim/step_arm_20_objects_awake{suffix}"), |b| {
            b.iter(|| {
                world.wake_all();
                world.step().unwrap()
            })
        });
    }
}

fn camera(c: &mut Criterion) {
    let world = pile(15);
    let cfg = CameraConfig::d435_like(320, 240);
    let pose = look_at(DVec3::new(0.2, -0.25, 0.45), DVec3::new(0.5, 0.0, 0.04));
    let mut seed = 0;
    c.bench_function("sim/render_rgbd_320x240_15_objects", |b| {
        b.iter(|| {
            seed += 1;
            black_box(render(&world.snapshot(), &pose, &cfg, seed))
        })
    });
}

criterion_group!(benches, physics, camera);
criterion_main!(benches);
