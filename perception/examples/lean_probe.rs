//! Lets one bottle fall against the bin's corner (or its near wall), renders
//! it from the observe pose and prints the analytic detector's grasps on it.
//!
//! `cargo run --release -p duqim-perception --example lean_probe -- [D] [corner|far|wall] [HALF_LEN] [R] [TILT_DEG]`
//! with D (m) the distance of the bottle's foot from the corner or wall.

use duqim_perception::grasp::{GraspConfig, HeightMap, candidates_in_box};
use duqim_sim::world::World;
use glam::{DQuat, DVec3};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let d: f64 = a.get(1).map_or(Ok(0.09), |s| s.parse())?;
    let place = a.get(2).map_or("corner", String::as_str);
    let corner = place != "wall";
    let hl: f64 = a.get(3).map_or(Ok(0.069), |s| s.parse())?;
    let r: f64 = a.get(4).map_or(Ok(0.025), |s| s.parse())?;
    // `corner`: the one nearest the robot on its left; `far`: the opposite one.
    let far = place == "far";
    let (wx, wy) = if far { (0.67, -0.22) } else { (0.33, 0.22) };
    // Falls towards the corner (or the x wall) from TILT (35° by default).
    let (dir, yaw) = match (corner, far) {
        (true, false) => (
            DVec3::new(-1.0, 1.0, 0.0).normalize(),
            -std::f64::consts::FRAC_PI_4,
        ),
        (true, true) => (
            DVec3::new(1.0, -1.0, 0.0).normalize(),
            3.0 * std::f64::consts::FRAC_PI_4,
        ),
        _ => (DVec3::NEG_X, 0.0),
    };
    let tilt = a
        .get(5)
        .map_or(Ok(35.0), |s| s.parse::<f64>())?
        .to_radians();
    let foot = if corner {
        DVec3::new(wx, wy, 0.01) - dir * d
    } else {
        DVec3::new(wx + d, 0.05, 0.01)
    };
    let axis = DVec3::new(dir.x * tilt.sin(), dir.y * tilt.sin(), tilt.cos());
    let c = foot + axis * hl + dir * (r * tilt.cos()) + DVec3::Z * (r * tilt.sin() + 0.002);
    let text = format!(
        "[[objects]]\nname = \"bottle\"\nshape = \"cylinder\"\nhalf_extents = [{r}, {r}, {hl}]\nposition = [{}, {}, {}]\nrpy = [0.0, {}, {yaw}]\nmass = 0.3\nfragile = true\n",
        c.x, c.y, c.z, -tilt
    );
    let mut world = World::from_toml(&text, "lean")?;
    world.settle(3.0)?;
    let gt = world.ground_truth();
    let o = gt.objects[0];
    let q = DQuat::from_array(o.pose.orientation);
    let up = q * DVec3::Z;
    let p = DVec3::from_array(o.pose.position);
    let top = p + up * hl * up.z.signum();
    println!(
        "settled: centre ({:.3}, {:.3}, {:.3}), tilt {:.0}°, upper end ({:.3}, {:.3}, {:.3})",
        p.x,
        p.y,
        p.z,
        up.z.abs().acos().to_degrees(),
        top.x,
        top.y,
        top.z
    );
    let observed = common::Observed::new(&mut world)?;
    let view = observed.view()?;
    let seen = &observed.seen;
    let gcfg = GraspConfig::default();
    let map = HeightMap::from_frame(&view, gcfg.cell).ok_or("no height map")?;
    for (k, b) in seen.boxes.iter().enumerate() {
        let g = candidates_in_box(&view, &map, b, k as i32, &gcfg);
        println!("object {k}: {} grasp(s)", g.len());
        for g in g {
            let t = g.pose.to_affine();
            let at = t.translation;
            let cl = t.matrix3.y_axis;
            println!(
                "  at ({:.3}, {:.3}, {:.3}) closing ({:.2}, {:.2}) width {:.3} quality {:.3}",
                at.x, at.y, at.z, cl.x, cl.y, g.width, g.quality
            );
        }
    }
    Ok(())
}
