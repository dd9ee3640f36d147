//! Renders a generated scene from the observe pose, as an episode's first
//! view sees it, and prints the grasps perception offers on each object
//! (the grasp network's, then the analytic fill-in), best first, each with
//! its box's ground-truth object and what that object supports (a grasp on
//! a support is an order error if the policy takes it):
//! `cargo run --release -p duqim-perception --example scene_grasps -- FAMILY SEED [RUN] [MODEL.onnx] [GONE] [NOISE] [OPENING]`
//! (or `-- SCENE.toml - [RUN] …` for a scene file, `config/scenes/corners/` say),
//! GONE a comma-separated list of ground-truth objects taken out first (the
//! rest then settle for up to 2 s), to look at a later view of an episode
//! (`-` for none), NOISE the camera's noise seed (3 unless given), to see how
//! much the grasps move with the depth noise alone, and OPENING the hand's
//! (m; 0, closed, as the planner looks, unless given: 0.08 shows how its open
//! fingers cover the image's corners).
//! Objects left without a grasp are logged with why the hand fitted none.

use std::path::Path;

use duqim_perception::grasp::{GraspConfig, HeightMap, fill_in};
use duqim_perception::grasp_net::{GraspNet, MapGraspConfig, grasps_from_maps};
use duqim_sim::scene::{Family, SceneFile, default_catalogue, generate};
use duqim_sim::world::World;

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    duqim_shared::logging::init();
    let a: Vec<String> = std::env::args().collect();
    let what = a.get(1).map_or("hierarchy", String::as_str);
    let run: u64 = a.get(3).map_or(Ok(0), |s| s.parse())?;
    let model = a.get(4).map_or("models/grasp_object.onnx", String::as_str);
    let scene = if what.ends_with(".toml") {
        SceneFile::load(Path::new(what))?.build()?
    } else {
        let family: Family = what.parse()?;
        let seed: u64 = a.get(2).map_or(Ok(100), |s| s.parse())?;
        generate(family, seed, &default_catalogue(), family.default_counts())?
    }
    .rebuilt(run);
    let mut world = World::new(&scene)?;
    if let Some(gone) = a.get(5).filter(|g| g.as_str() != "-") {
        for i in gone.split(',') {
            world.remove_object(i.trim().parse()?);
        }
        world.settle(2.0)?;
    }
    let gt = world.ground_truth();
    let noise: u64 = a.get(6).map_or(Ok(3), |s| s.parse())?;
    let opening: f64 = a.get(7).map_or(Ok(0.0), |s| s.parse())?;
    let observed = common::Observed::with(&mut world, noise, opening)?;
    let view = observed.view()?;
    let seen = &observed.seen;
    let gcfg = GraspConfig::default();
    let map = HeightMap::from_frame(&view, gcfg.cell).ok_or("no height map")?;
    let mut net = GraspNet::load(Path::new(model), 1)?;
    let maps = net.infer(&view)?.to_vec();
    let mut g = grasps_from_maps(
        &view,
        &map,
        &maps,
        &seen.boxes,
        &gcfg,
        &MapGraspConfig::default(),
    );
    fill_in(&view, &map, &seen.boxes, &gcfg, &mut g);
    let n = gt.n_objects as usize;
    // What truth object `j` carries: the objects resting directly on it.
    let carried = |j: usize| -> Vec<usize> { (0..n).filter(|&i| gt.rests_on(i, j)).collect() };
    for (i, o) in gt.objects[..n].iter().enumerate() {
        let p = o.pose.position;
        println!(
            "truth {i}: ({:.3}, {:.3}, {:.3}) half extents ({:.3}, {:.3}, {:.3}) supports {:?}",
            p[0],
            p[1],
            p[2],
            o.half_extents[0],
            o.half_extents[1],
            o.half_extents[2],
            carried(i)
        );
    }
    for c in &g {
        let t = c.pose.to_affine();
        let at = t.translation;
        let cl = t.matrix3.y_axis;
        let truth = usize::try_from(c.object)
            .ok()
            .and_then(|k| seen.truth_index.get(k).copied());
        let carries = truth.map(carried).unwrap_or_default();
        println!(
            "object {} (truth {}): TCP ({:.3}, {:.3}, {:.3}) closing ({:.2}, {:.2}) width {:.3} quality {:.3}{}",
            c.object,
            truth.map_or("?".to_string(), |t| t.to_string()),
            at.x,
            at.y,
            at.z,
            cl.x,
            cl.y,
            c.width,
            c.quality,
            if carries.is_empty() {
                String::new()
            } else {
                format!(" (supports {carries:?})")
            }
        );
    }
    Ok(())
}
