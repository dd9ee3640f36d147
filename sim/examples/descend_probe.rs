//! Lowers the open hand top-down into an empty bin at (X, Y) closing at
//! ANGLE (rad from base x), opened WIDTH, to TCP height Z, and prints where
//! the TCP stopped and what it touched:
//! `cargo run --release -p duqim-sim --example descend_probe -- X Y ANGLE Z WIDTH`.

use duqim_shared::msg::{GripperAction, GripperCommand};
use duqim_shared::panda::{self, PandaModel, READY};
use duqim_sim::probe::hold;
use duqim_sim::world::World;
use glam::{DMat3, DVec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let [x, y, angle, z, width] = a[..] else {
        return Err("usage: X Y ANGLE Z WIDTH".into());
    };
    // A small box far from the grasp, so the scene is not empty.
    let text = "[[objects]]\nshape = \"box\"\nhalf_extents = [0.01, 0.01, 0.01]\nposition = [0.4, -0.15, 0.021]\n";
    let mut w = World::from_toml(text, "probe")?;
    let closing = DVec3::new(angle.cos(), angle.sin(), 0.0);
    let pose = |zz: f64| glam::DAffine3 {
        matrix3: DMat3::from_cols(closing.cross(DVec3::NEG_Z), closing, DVec3::NEG_Z),
        translation: DVec3::new(x, y, zz),
    };
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    let pre = panda::solve_ik(&pose(z + 0.12), &READY, &cfg)?.q;
    let low = panda::solve_ik(&pose(z), &pre, &cfg)?.q;
    w.add_arm(&model, &pre)?;
    w.gripper_command(&GripperCommand::new(
        1,
        GripperAction::Move,
        width,
        0.1,
        0.0,
    ))?;
    hold(&mut w, &model, &pre, 800)?;
    // Straight down, as the planner's approach (IK every millimetre).
    let mut seed = pre;
    for k in 1..=1500 {
        let s = k as f64 / 1500.0;
        let qd = panda::solve_ik(&pose(z + 0.12 * (1.0 - s)), &seed, &cfg)?.q;
        seed = qd;
        hold(&mut w, &model, &qd, 1)?;
        if (k % 150 == 0 || (900..1100).contains(&k) && k % 20 == 0)
            && std::env::var_os("PROBE_VERBOSE").is_some()
        {
            let (q, _) = w.arm_state().ok_or("no arm")?;
            let t = panda::tcp_pose(&q).translation;
            let want = panda::tcp_pose(&qd).translation;
            println!(
                "  {k} ms: TCP ({:.3}, {:.3}, {:.3}) set ({:.3}, {:.3}, {:.3})",
                t.x, t.y, t.z, want.x, want.y, want.z
            );
            println!("    fingers {:?}", w.finger_openings());
            for (p, what) in w.robot_contacts() {
                println!("    touches {what} at ({:.3}, {:.3}, {:.3})", p.x, p.y, p.z);
            }
        }
    }
    let _ = low;
    hold(&mut w, &model, &seed, 600)?;
    if std::env::var_os("PROBE_VERBOSE").is_some() {
        let (q, _) = w.arm_state().ok_or("no arm")?;
        for (p, what) in w.robot_contacts() {
            println!(
                "robot touches {what} at ({:.3}, {:.3}, {:.3})",
                p.x, p.y, p.z
            );
        }
        println!("set {seed:.3?}\nnow {q:.3?}");
    }
    let (q, _) = w.arm_state().ok_or("no arm")?;
    let tcp = panda::tcp_pose(&q).translation;
    let width_now = w.gripper_state().map_or(f64::NAN, |s| s.0);
    println!(
        "target z {z:.3}: TCP at ({:.3}, {:.3}, {:.3}), {:.1} mm above; opening {:.1} mm",
        tcp.x,
        tcp.y,
        tcp.z,
        (tcp.z - z) * 1e3,
        width_now * 1e3
    );
    Ok(())
}
