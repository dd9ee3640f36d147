//! Lists the settled objects of generated scenes (family, size, tilt, position,
//! how far settling moved it from where it spawned, what it supports):
//! `cargo run --release -p duqim-sim --example scene_inventory -- random 100 109 [RUN]`.

use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let family: Family = args.get(1).map_or("random", String::as_str).parse()?;
    let first: u64 = args.get(2).map_or(Ok(100), |s| s.parse())?;
    let last: u64 = args.get(3).map_or(Ok(first), |s| s.parse())?;
    let run: u64 = args.get(4).map_or(Ok(0), |s| s.parse())?;
    println!(
        "seed\tid\tfamily\tshape\thalf_extents\ttilt_deg\tx\ty\tz\tmoved_mm\tfragile\tsupports"
    );
    for seed in first..=last {
        let scene = generate(family, seed, &default_catalogue(), family.default_counts())?;
        let scene = scene.rebuilt(run);
        let mut world = World::new(&scene)?;
        let gt = world.ground_truth();
        for (i, o) in gt.objects[..gt.n_objects as usize].iter().enumerate() {
            let up = glam::DQuat::from_array(o.pose.orientation) * glam::DVec3::Z;
            let tilt = up.z.abs().clamp(-1.0, 1.0).acos().to_degrees();
            let supports = (0..gt.n_objects as usize)
                .filter(|&j| gt.support[j][i] != 0)
                .count();
            let spec = &world.objects()[i].spec;
            let spawn = scene.objects[i].position.as_dvec3();
            let moved = 1000.0 * spawn.distance(glam::DVec3::from_array(o.pose.position));
            println!(
                "{seed}\t{}\t{}\t{:?}\t{:.3},{:.3},{:.3}\t{tilt:.0}\t{:.3}\t{:.3}\t{:.3}\t{moved:.0}\t{}\t{supports}",
                o.id,
                spec.family,
                spec.shape,
                o.half_extents[0],
                o.half_extents[1],
                o.half_extents[2],
                o.pose.position[0],
                o.pose.position[1],
                o.pose.position[2],
                spec.fragile
            );
        }
    }
    Ok(())
}
