//! Renders sample camera images of generated scenes to PNG:
//! `cargo run --release -p duqim-sim --example render_samples -- OUT_DIR`.

use duqim_sim::camera::{CameraConfig, look_at, render, write_png};
use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;
use glam::DVec3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "results/renders".into()),
    );
    std::fs::create_dir_all(&out)?;
    let cat = default_catalogue();
    let cfg = CameraConfig::d435_like(320, 240);
    let views = [
        (
            "above",
            look_at(DVec3::new(0.45, 0.0, 0.62), DVec3::new(0.5, 0.0, 0.0)),
        ),
        (
            "oblique",
            look_at(DVec3::new(0.2, -0.25, 0.45), DVec3::new(0.5, 0.0, 0.04)),
        ),
    ];
    for (family, seed) in [(Family::Orderly, 3), (Family::Random, 4)] {
        let scene = generate(family, seed, &cat, family.default_counts())?;
        let world = World::new(&scene)?;
        for (name, pose) in &views {
            let frame = render(&world.snapshot(), pose, &cfg, seed);
            let path = out.join(format!("{}_{seed}_{name}.png", family.name()));
            write_png(&frame, &path)?;
            println!("{} ({} objects)", path.display(), scene.objects.len());
        }
    }
    Ok(())
}
