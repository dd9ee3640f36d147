//! How each stage's cost grows with the number of objects in the bin: the
//! physics step (arm and hand over a settled pile, asleep and all awake), the
//! RGB-D render, both networks, the height map, the grasp search (from the
//! network's maps and the analytic detector), the objects' positions, and the
//! planner's decision (Algorithm 1's switch and the choice of the next view).
//! Random piles of N = 5, 10, 20 and 32 objects (32 = `MAX_OBJECTS`, the
//! contract's capacity and Adj-Net's number of queries: a scene of 40 is
//! refused). Needs the onnxruntime library, as `--bench perception` does.
//!
//! `cargo bench -p duqim-benches --bench scale`; the table in
//! `results/latency.md` ("How cost grows") is made from its output.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use duqim_benches::{Observed, observation_pose};
use duqim_perception::adjnet::AdjNet;
use duqim_perception::grasp::{GraspConfig, HeightMap, grasps};
use duqim_perception::grasp_net::{GraspNet, MapGraspConfig, grasps_from_maps};
use duqim_perception::oracle::OracleConfig;
use duqim_perception::position::object_position;
use duqim_planner::decision::{DecisionConfig, Policy, decide};
use duqim_planner::views::{best_view, candidate_views};
use duqim_planner::workcell::Workcell;
use duqim_shared::panda::{PandaModel, READY};
use duqim_sim::camera::{CameraConfig, render};
use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;

/// Object counts measured.
const COUNTS: [usize; 4] = [5, 10, 20, 32];

/// A settled random pile of `n` objects (seed 11, as `--bench sim`).
fn pile(n: usize) -> World {
    let scene = generate(Family::Random, 11, &default_catalogue(), (n, n))
        .unwrap_or_else(|e| panic!("{n} objects: {e}"));
    World::new(&scene).unwrap_or_else(|e| panic!("{n} objects: {e}"))
}

fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn scale(c: &mut Criterion) {
    let model = PandaModel::default();
    let cam = CameraConfig::d435_like(320, 240);
    let pose = observation_pose();
    let mut adjnet =
        AdjNet::load(&models().join("adjnet.onnx"), 1).unwrap_or_else(|e| panic!("{e}"));
    let mut net = GraspNet::load(&models().join("grasp.onnx"), 1).unwrap_or_else(|e| panic!("{e}"));
    let gcfg = GraspConfig::default();
    let mcfg = MapGraspConfig::default();
    let views = candidate_views(&Workcell::STANDARD);
    let dcfg = DecisionConfig::default();

    let mut g = c.benchmark_group("scale");
    g.sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for n in COUNTS {
        let mut world = pile(n);
        world
            .add_arm(&model, &READY)
            .unwrap_or_else(|e| panic!("{e}"));
        world
            .set_torques(&model.gravity(&READY))
            .unwrap_or_else(|e| panic!("{e}"));
        let id = |what: &str| BenchmarkId::new(what, n);
        g.bench_function(id("sim step, asleep"), |b| b.iter(|| world.step().unwrap()));
        g.bench_function(id("sim step, all awake"), |b| {
            b.iter(|| {
                world.wake_all();
                world.step().unwrap()
            })
        });
        // The perception stages see a fresh pile, not the one the step
        // benches shook for as long as criterion chose: the same frame in
        // every run, whatever benches the filter selects.
        let mut world = pile(n);
        let mut seed = 0;
        g.bench_function(id("render 320x240"), |b| {
            b.iter(|| {
                seed += 1;
                black_box(render(&world.snapshot(), &pose, &cam, seed))
            })
        });
        // What perception sees of the pile: the frame and the oracle's boxes
        // with blurred relations, a matrix uncertain enough to ask for a view.
        let seen = Observed::new(
            &mut world,
            &cam,
            1,
            OracleConfig {
                blur: 0.3,
                ..OracleConfig::default()
            },
        );
        let view = seen.view();
        g.bench_function(id("adjnet inference"), |b| {
            b.iter(|| {
                adjnet.infer_frame(&view).unwrap();
            })
        });
        g.bench_function(id("grasp network inference"), |b| {
            b.iter(|| {
                net.infer(&view).unwrap();
            })
        });
        let (header, boxes) = (seen.header, &seen.oracle.boxes[..]);
        g.bench_function(id("height map"), |b| {
            b.iter(|| HeightMap::from_frame(&view, gcfg.cell))
        });
        let maps = net.infer(&view).unwrap_or_else(|e| panic!("{e}")).to_vec();
        let map = HeightMap::from_frame(&view, gcfg.cell).unwrap_or_else(|| panic!("no depth"));
        g.bench_function(id("grasps from the network's maps"), |b| {
            b.iter(|| grasps_from_maps(&view, &map, &maps, boxes, &gcfg, &mcfg))
        });
        g.bench_function(id("analytic grasps"), |b| {
            b.iter(|| grasps(&view, boxes, &gcfg))
        });
        g.bench_function(id("object positions"), |b| {
            b.iter(|| {
                boxes
                    .iter()
                    .map(|bx| object_position(&view, bx, &gcfg.bin))
                    .collect::<Vec<_>>()
            })
        });
        let candidates = grasps_from_maps(&view, &map, &maps, boxes, &gcfg, &mcfg);
        let positions: Vec<_> = boxes
            .iter()
            .map(|bx| object_position(&view, bx, &gcfg.bin))
            .collect();
        let a = &seen.oracle.adjacency;
        let eye = [pose.translation];
        g.bench_function(id("planner decision and next view"), |b| {
            b.iter(|| {
                let d = decide(Policy::Duqim, a, &candidates, 0, &dcfg);
                let v = best_view(
                    &views,
                    &[],
                    a,
                    &positions,
                    &eye,
                    &header.intrinsics,
                    (header.width, header.height),
                );
                black_box((d, v))
            })
        });
        eprintln!(
            "scale: {n} objects: {} boxes seen, {} grasp candidates",
            boxes.len(),
            candidates.len()
        );
    }
    g.finish();
}

criterion_group!(benches, scale);
criterion_main!(benches);
