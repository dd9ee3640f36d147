//! Lists the settled objects of generated scenes (family, size, tilt, height):
//! `cargo run --release -p duqim-sim --example scene_inventory -- random 100 109 [RUN]`.

use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let family: Family = args.get(1).map_or("random", String::as_str).parse()?;
    let first: u64 = args.get(2).map_or(Ok(100), |s| s.parse())?;
    let last: u64 = args.get(3).map_or(Ok(first), |s| s.parse())?;
    let run: u64 = args.get(4).map_or(Ok(0), |s| s.parse())?;
    println!("seed\tid\tfamily\tshape\thalf_extents\ttilt_deg\tz\tfragile\tsupports");
    for seed in first..=last {
        let scene = generate(family, seed, &default_catalogue(), family.default_counts())?;
        let mut world = World::new(&scene.rebuilt(run))?;
        let gt = world.ground_truth();
        for (i, o) in gt.objects[..gt.n_objects as usize].iter().enumerate() {
            let up = glam::DQuat::from_array(o.pose.orientation) * glam::DVec3::Z;
            let tilt = up.z.abs().clamp(-1.0, 1.0).acos().to_degrees();
            let supports = (0..gt.n_objects as usize)
                .filter(|&j| gt.support[j][i] != 0)
                .count();
            let spec = &world.objects()[i].spec;
            println!(
                "{seed}\t{}\t{}\t{:?}\t{:.3},{:.3},{:.3}\t{tilt:.0}\t{:.3}\t{}\t{supports}",
                o.id,
                spec.family,
                spec.shape,
                o.half_extents[0],
                o.half_extents[1],
                o.half_extents[2],
                o.pose.position[2],
                spec.fragile
            );
        }
    }
    Ok(())
}
