//! Steps the physics bench's world (the Panda at ready over 20 objects of
//! random seed 11) a given number of times, for an instruction count that a
//! shared, noisy host cannot blur: run it under cachegrind at two step counts
//! and take the difference, with the joint limits gated (1) or all solved (0):
//!
//! ```sh
//! cargo build --release -p duqim-sim --example step_instructions
//! for g in 1 0; do for n in 2000 7000; do
//!   valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file=/dev/null \
//!     target/release/examples/step_instructions $g $n 2>&1 | grep 'I *refs'
//! done; done
//! ```

use duqim_shared::panda::{PandaModel, READY};
use duqim_sim::scene::{Family, default_catalogue, generate};
use duqim_sim::world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: step_instructions GATING(0|1) STEPS";
    let gating = match args.get(1).map(String::as_str) {
        Some("1") => true,
        Some("0") => false,
        _ => return Err(usage.into()),
    };
    let steps: usize = args.get(2).ok_or(usage)?.parse()?;
    let scene = generate(Family::Random, 11, &default_catalogue(), (20, 20))?;
    let mut world = World::new(&scene)?;
    world.set_limit_gating(gating);
    let model = PandaModel::default();
    world.add_arm(&model, &READY)?;
    world.set_torques(&model.gravity(&READY))?;
    for _ in 0..steps {
        world.step()?;
    }
    Ok(())
}
