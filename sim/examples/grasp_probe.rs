//! Grasps one object alone in the bin with joint impedance (no processes):
//! closes at a range of fingertip depths below its top, lifts 15 cm, swings
//! joint 1 as the carry does, and prints whether it is still held.
//!
//! `cargo run --release -p duqim-sim --example grasp_probe -- SHAPE R HALF_LEN POSE [FORCE] [OFFSET]`
//! with SHAPE `cylinder` or `tube`, POSE `lying` or `upright`, OFFSET (m) the
//! grasp's distance from the centre along the object's axis.

use duqim_shared::msg::{GripperAction, GripperCommand};
use duqim_shared::panda::{self, Joints, PandaModel, READY};
use duqim_sim::probe::{hold, top_down};
use duqim_sim::world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let shape = a.get(1).map_or("cylinder", String::as_str).to_string();
    let r: f64 = a.get(2).map_or(Ok(0.023), |s| s.parse())?;
    let hl: f64 = a.get(3).map_or(Ok(0.06), |s| s.parse())?;
    let lying = a.get(4).is_none_or(|s| s == "lying");
    let force: f64 = a.get(5).map_or(Ok(40.0), |s| s.parse())?;
    let offset: f64 = a.get(6).map_or(Ok(0.0), |s| s.parse())?;
    let (x0, y0, floor) = (0.5, 0.0, 0.01);
    // Lying: axis along base x, so the y-closing fingers cross its diameter.
    let (zc, rpy, top) = if lying {
        (
            floor + r + 0.001,
            [0.0, std::f64::consts::FRAC_PI_2, 0.0],
            r,
        )
    } else {
        (floor + hl + 0.001, [0.0, 0.0, 0.0], hl)
    };
    let text = format!(
        "[[objects]]\nshape = \"{shape}\"\nhalf_extents = [{r}, {r}, {hl}]\nposition = [{x0}, {y0}, {zc}]\nrpy = [{}, {}, {}]\nmass = {}\n",
        rpy[0],
        rpy[1],
        rpy[2],
        700.0 * std::f64::consts::PI * r * r * 2.0 * hl
    );
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    println!("depth_mm\tgrasped\twidth_mm\tlift_dz_mm\tswing_dz_mm\theld");
    for depth_mm in [4.0, 7.0, 10.0, 14.0, 18.0, 24.0, 32.0, 40.0] {
        let mut w = World::from_toml(&text, "probe")?;
        let p0 = w.object_position(0).ok_or("no object")?.as_dvec3();
        let top_z = p0.z + top;
        let tcp_z = (top_z - depth_mm * 1e-3 + panda::limits::FINGERTIP_BELOW_TCP)
            .max(floor + panda::limits::FINGERTIP_BELOW_TCP + 0.002);
        let (gx, gy) = (p0.x + offset, p0.y);
        let pre = panda::solve_ik(&top_down(gx, gy, tcp_z + 0.12), &READY, &cfg)?.q;
        let grasp = panda::solve_ik(&top_down(gx, gy, tcp_z), &pre, &cfg)?.q;
        let lifted = panda::solve_ik(&top_down(gx, gy, tcp_z + 0.15), &grasp, &cfg)?.q;
        w.add_arm(&model, &pre)?;
        let mut open = GripperCommand::new(1, GripperAction::Move, 2.0 * r + 0.02, 0.1, 0.0);
        open.epsilon_inner = 0.005;
        w.gripper_command(&open)?;
        hold(&mut w, &model, &pre, 500)?;
        for k in 1..=1000 {
            let s = k as f64 / 1000.0;
            let qd: Joints = core::array::from_fn(|i| pre[i] + s * (grasp[i] - pre[i]));
            hold(&mut w, &model, &qd, 1)?;
        }
        hold(&mut w, &model, &grasp, 300)?;
        let target = (2.0 * r + 0.012 - 0.012).max(0.0);
        let mut cmd = GripperCommand::new(2, GripperAction::Grasp, target, 0.05, force);
        cmd.epsilon_inner = target;
        cmd.epsilon_outer = 0.02;
        w.gripper_command(&cmd)?;
        hold(&mut w, &model, &grasp, 1000)?;
        let (width, grasped, _) = w.gripper_state().ok_or("no hand")?;
        let z_closed = w.object_position(0).ok_or("lost")?.z as f64;
        for k in 1..=1000 {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / 1000.0).cos();
            let qd: Joints = core::array::from_fn(|i| grasp[i] + s * (lifted[i] - grasp[i]));
            hold(&mut w, &model, &qd, 1)?;
        }
        hold(&mut w, &model, &lifted, 200)?;
        let z_lift = w.object_position(0).ok_or("lost")?.z as f64;
        // Joint 1 by 1 rad in 1.2 s, smooth (about the carry's 0.4 speed).
        let swing_ms: usize = std::env::var("SWING_MS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1200);
        for k in 1..=swing_ms {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / swing_ms as f64).cos();
            let mut qd = lifted;
            qd[0] += s;
            hold(&mut w, &model, &qd, 1)?;
        }
        let mut qd = lifted;
        qd[0] += 1.0;
        hold(&mut w, &model, &qd, 500)?;
        let (q, _) = w.arm_state().ok_or("no arm")?;
        let tcp = panda::tcp_pose(&q).translation;
        let p = w.object_position(0).ok_or("lost")?.as_dvec3();
        let held = (p - tcp).length() < 0.08 && w.gripper_state().is_some_and(|s| s.1);
        println!(
            "{depth_mm}\t{grasped}\t{:.1}\t{:.0}\t{:.0}\t{held}",
            width * 1e3,
            (z_lift - z_closed) * 1e3,
            (p.z - z_closed) * 1e3,
        );
    }
    Ok(())
}
