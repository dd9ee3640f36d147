//! Pushes a bottle that leans into the bin's corner (its upper end on the
//! rim) as the planner's push skill does, with joint impedance and no
//! processes: closed fingertips pressed `PRESS` mm into its top, moved off
//! the corner until the pads clear the walls, dragged 7 cm away from the
//! corner, descending `DESCENT` mm per mm of the drag (0: level, as the
//! skill drags), lifted; prints how the bottle lies afterwards.
//!
//! `cargo run --release -p duqim-sim --example lean_push_probe -- [PRESS_MM] [DESCENT] [TILT_DEG]`
//! (TILT_DEG: the tilt it is dropped from towards the corner, 35 by default).

use duqim_shared::msg::{GripperAction, GripperCommand};
use duqim_shared::panda::{self, Joints, PandaModel, READY, limits::FINGERTIP_BELOW_TCP};
use duqim_shared::workcell::BIN;
use duqim_sim::probe::hold;
use duqim_sim::world::World;
use glam::{DAffine3, DMat3, DQuat, DVec2, DVec3};

/// The TCP at `p` pointing down, fingers closing along the horizontal `c`.
fn pose(p: DVec3, c: DVec2) -> DAffine3 {
    let y = c.extend(0.0);
    let z = DVec3::NEG_Z;
    DAffine3 {
        matrix3: DMat3::from_cols(y.cross(z), y, z),
        translation: p,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let press: f64 = a.get(1).map_or(Ok(5.0), |s| s.parse())? * 1e-3;
    let descent: f64 = a.get(2).map_or(Ok(0.0), |s| s.parse())?;
    let tilt: f64 = a
        .get(3)
        .map_or(Ok(35.0), |s| s.parse::<f64>())?
        .to_radians();
    let (r, hl) = (0.025, 0.069);
    // Dropped towards the corner (0.33, 0.22) from 15 cm away.
    let corner = DVec3::new(0.33, 0.22, 0.01);
    let dir = DVec3::new(-1.0, 1.0, 0.0).normalize();
    let foot = corner - dir * 0.15;
    let axis = DVec3::new(dir.x * tilt.sin(), dir.y * tilt.sin(), tilt.cos());
    let c = foot + axis * hl + dir * (r * tilt.cos()) + DVec3::Z * (r * tilt.sin() + 0.002);
    let text = format!(
        "[[objects]]\nname = \"bottle\"\nshape = \"cylinder\"\nhalf_extents = [{r}, {r}, {hl}]\nposition = [{}, {}, {}]\nrpy = [0.0, {}, {}]\nmass = 0.3\n",
        c.x,
        c.y,
        c.z,
        -tilt,
        -std::f64::consts::FRAC_PI_4
    );
    let mut w = World::from_toml(&text, "lean")?;
    w.settle(3.0)?;
    let lie = |w: &mut World| -> (DVec3, DVec3, f64) {
        let o = w.ground_truth().objects[0];
        let u = DQuat::from_array(o.pose.orientation) * DVec3::Z;
        let u = if u.z < 0.0 { -u } else { u };
        let p = DVec3::from_array(o.pose.position);
        // The highest point: the upper end's rim, on the side facing up.
        let up = (DVec3::Z - u * u.z).normalize_or_zero();
        (
            p,
            p + u * hl + up * r,
            u.z.clamp(-1.0, 1.0).acos().to_degrees(),
        )
    };
    let (p0, top, t0) = lie(&mut w);
    let away = -dir.truncate();
    let closing = away.perp();
    let mut start = top.truncate() - away * 0.01;
    while !BIN.pads_inside(start, closing, 0.0) {
        start += away * 0.001;
    }
    let tcp_z = top.z - press + FINGERTIP_BELOW_TCP;
    let floor_tcp = BIN.centre.z + FINGERTIP_BELOW_TCP + 0.003;
    let high = BIN.rim_z() + 0.08;
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    let ik = |p: DVec2, z: f64, seed: &Joints| -> Result<Joints, Box<dyn std::error::Error>> {
        Ok(panda::solve_ik(&pose(p.extend(z), closing), seed, &cfg)?.q)
    };
    let pre = ik(start, high, &READY)?;
    w.add_arm(&model, &pre)?;
    w.gripper_command(&GripperCommand::new(1, GripperAction::Move, 0.0, 0.1, 0.0))?;
    hold(&mut w, &model, &pre, 800)?;
    let mut q = pre;
    let steps = ((high - tcp_z) * 1e3) as usize;
    for k in 1..=steps {
        q = ik(start, high - k as f64 * 1e-3, &q)?;
        hold(&mut w, &model, &q, 20)?;
    }
    q = ik(start, tcp_z, &q)?;
    hold(&mut w, &model, &q, 300)?;
    let mut z = tcp_z;
    for k in 1..=70 {
        z = (z - descent * 1e-3).max(floor_tcp);
        q = ik(start + away * (k as f64 * 1e-3), z, &q)?;
        hold(&mut w, &model, &q, 10)?;
    }
    hold(&mut w, &model, &q, 300)?;
    let end = start + away * 0.07;
    for k in 1..=((high - z) * 1e3) as usize {
        q = ik(end, z + k as f64 * 1e-3, &q)?;
        hold(&mut w, &model, &q, 5)?;
    }
    hold(&mut w, &model, &q, 1500)?;
    let (p1, top1, t1) = lie(&mut w);
    let gap = |p: DVec3| {
        let d = p.truncate() - BIN.centre.truncate();
        (BIN.half_inner[0] - d.x.abs()).min(BIN.half_inner[1] - d.y.abs())
    };
    println!(
        "before: tilt {t0:.0}°, centre ({:.3}, {:.3}, {:.3}), top z {:.3}; press {:.0} mm, descent {descent}, fingertips from ({:.3}, {:.3}, {:.3}) to z {:.3}\nafter:  tilt {t1:.0}°, centre ({:.3}, {:.3}, {:.3}) {:.0} mm from the nearest wall, top z {:.3}: moved {:.0} mm",
        p0.x,
        p0.y,
        p0.z,
        top.z,
        press * 1e3,
        start.x,
        start.y,
        tcp_z - FINGERTIP_BELOW_TCP,
        z - FINGERTIP_BELOW_TCP,
        p1.x,
        p1.y,
        p1.z,
        gap(p1) * 1e3,
        top1.z,
        (p1 - p0).length() * 1e3
    );
    Ok(())
}
