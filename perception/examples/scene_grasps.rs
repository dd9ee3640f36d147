//! Renders a generated scene from the observe pose, as an episode's first
//! view sees it, and prints the grasps perception offers on each object
//! (the grasp network's, then the analytic fill-in), with the ground-truth
//! object under each grasp centre for reading them:
//! `cargo run --release -p duqim-perception --example scene_grasps -- FAMILY SEED [RUN] [MODEL.onnx]`.

use std::path::Path;

use duqim_perception::frame::FrameView;
use duqim_perception::grasp::{GraspConfig, HeightMap, fill_in};
use duqim_perception::grasp_net::{GraspNet, MapGraspConfig, grasps_from_maps};
use duqim_perception::oracle::{Oracle, OracleConfig};
use duqim_sim::camera::{CameraConfig, frame_header, look_at, render};
use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;
use glam::DVec3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let family: Family = a.get(1).map_or("hierarchy", String::as_str).parse()?;
    let seed: u64 = a.get(2).map_or(Ok(100), |s| s.parse())?;
    let run: u64 = a.get(3).map_or(Ok(0), |s| s.parse())?;
    let model = a.get(4).map_or("models/grasp_object.onnx", String::as_str);
    let scene = generate(family, seed, &default_catalogue(), family.default_counts())?.rebuilt(run);
    let mut world = World::new(&scene)?;
    let gt = world.ground_truth();
    let cfg = CameraConfig::d435_like(320, 240);
    let pose = look_at(DVec3::new(0.45, 0.0, 0.53), DVec3::new(0.5, 0.0, 0.01));
    let f = render(&world.snapshot(), &pose, &cfg, 3);
    let bytes = f.rgbd_bytes();
    let header = frame_header(&cfg, 1, 0, 0, &pose);
    let truth = f.seen(gt, 1);
    let view = FrameView::new(header, &bytes)?;
    let seen = Oracle::new(OracleConfig::default())?.estimate(&truth, &header)?;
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
    for (i, o) in gt.objects[..gt.n_objects as usize].iter().enumerate() {
        let p = o.pose.position;
        println!(
            "truth {i}: ({:.3}, {:.3}, {:.3}) half extents ({:.3}, {:.3}, {:.3})",
            p[0], p[1], p[2], o.half_extents[0], o.half_extents[1], o.half_extents[2]
        );
    }
    for c in &g {
        let t = c.pose.to_affine();
        let at = t.translation;
        let cl = t.matrix3.y_axis;
        println!(
            "object {}: TCP ({:.3}, {:.3}, {:.3}) closing ({:.2}, {:.2}) width {:.3} quality {:.3}",
            c.object, at.x, at.y, at.z, cl.x, cl.y, c.width, c.quality
        );
    }
    Ok(())
}
