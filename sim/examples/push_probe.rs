//! Pushes one lying can away from the bin's near wall as the planner's push
//! skill does (closed fingertips pressed `PRESS` mm into its top, `BEHIND` mm
//! on the wall side of its top, dragged 7 cm along +x, lifted), with joint
//! impedance and no processes, and prints where the can ends.
//!
//! `cargo run --release -p duqim-sim --example push_probe -- [R] [HALF_LEN] [PRESS_MM] [BEHIND_MM] [SHAPE]`
//! (SHAPE `cylinder` or `box`; a box is a package lying against the wall).
//! `TRACE=1` prints the TCP and the object every 10 mm of the slide;
//! `STROKES=N`, `STROKE_MM`, `ADVANCE_MM`: N shorter drags, each starting
//! further on (see below).
//! `RAMP=MM` raises the fingertips by that much over the slide's second half;
//! `GAP=MM` leaves that much between the can and the wall (0.5 unless set).

use duqim_shared::msg::{GripperAction, GripperCommand};
use duqim_shared::panda::{self, Joints, PandaModel, READY, limits::FINGERTIP_BELOW_TCP};
use duqim_shared::workcell::BIN;
use duqim_sim::probe::{hold, top_down};
use duqim_sim::world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let r: f64 = a.get(1).map_or(Ok(0.022), |s| s.parse())?;
    let hl: f64 = a.get(2).map_or(Ok(0.045), |s| s.parse())?;
    let press: f64 = a.get(3).map_or(Ok(5.0), |s| s.parse())? * 1e-3;
    let behind: f64 = a.get(4).map_or(Ok(10.0), |s| s.parse())? * 1e-3;
    let shape = a.get(5).map_or("cylinder", String::as_str).to_string();
    let floor = BIN.centre.z;
    // Settings from the environment (a number, or `d` where unset or not one).
    let env = |k: &str, d: f64| -> f64 {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    // WALL=y: the same against the right-hand wall (y min), the can lying
    // along x at x = 0.57, pushed along +y with the hand turned a quarter.
    // Below, "x" is the coordinate along the push either way.
    let along_y = std::env::var("WALL").is_ok_and(|w| w == "y");
    let wall_x = if along_y {
        BIN.centre.y - BIN.half_inner[1]
    } else {
        BIN.centre.x - BIN.half_inner[0]
    };
    let u = |p: glam::Vec3| f64::from(if along_y { p.y } else { p.x });
    // Lying along base y, touching the near wall (x min) with 0.5 mm to spare
    // unless GAP says otherwise.
    let gap = env("GAP", 0.5) * 1e-3;
    let (x0, y0) = (wall_x + r + gap, if along_y { 0.57 } else { 0.05 });
    let (rpy, he) = match (shape == "box", along_y) {
        (true, false) => ([0.0, 0.0, 0.0], [r, hl, r]),
        (true, true) => ([0.0, 0.0, 0.0], [hl, r, r]),
        (false, false) => ([std::f64::consts::FRAC_PI_2, 0.0, 0.0], [r, r, hl]),
        (false, true) => ([0.0, std::f64::consts::FRAC_PI_2, 0.0], [r, r, hl]),
    };
    let (px, py) = if along_y { (y0, x0) } else { (x0, y0) };
    // MASS (kg): 0.15 unless set.
    let mass = env("MASS", 0.15);
    let text = format!(
        "[[objects]]\nshape = \"{shape}\"\nhalf_extents = [{}, {}, {}]\nposition = [{px}, {py}, {}]\nrpy = [{}, {}, {}]\nmass = {mass}\n",
        he[0],
        he[1],
        he[2],
        floor + r + 0.001,
        rpy[0],
        rpy[1],
        rpy[2],
    );
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    let mut w = World::from_toml(&text, "probe")?;
    let p0 = w.object_position(0).ok_or("no object")?.as_dvec3();
    let top = floor + 2.0 * r;
    let p0x = u(p0.as_vec3());
    let sx = p0x - behind;
    let tcp_z = top - press + FINGERTIP_BELOW_TCP;
    let high = BIN.rim_z() + 0.08;
    let ik = |x: f64, z: f64, seed: &Joints| -> Result<Joints, Box<dyn std::error::Error>> {
        let pose = if along_y {
            // Fingers closing along x.
            glam::DAffine3 {
                matrix3: glam::DMat3::from_cols(glam::DVec3::Y, glam::DVec3::X, glam::DVec3::NEG_Z),
                translation: glam::DVec3::new(y0, x, z),
            }
        } else {
            top_down(x, y0, z)
        };
        Ok(panda::solve_ik(&pose, seed, &cfg)?.q)
    };
    let pre = ik(sx, high, &READY)?;
    w.add_arm(&model, &pre)?;
    w.gripper_command(&GripperCommand::new(1, GripperAction::Move, 0.0, 0.1, 0.0))?;
    // SETTLE_MS: how long the arm waits above before it goes down (800 ms
    // unless set; long enough and the can is asleep, as in a pile left still).
    let settle = env("SETTLE_MS", 800.0) as usize;
    hold(&mut w, &model, &pre, settle)?;
    // Down, then along +x, then up: each a straight line of IK points 1 mm
    // apart, 20 ms per mm down (5 cm/s), 10 ms per mm along (10 cm/s).
    // STROKES=N repeats that N times, each STROKE_MM long (70 unless set),
    // each starting ADVANCE_MM (half the stroke unless set) further on: the
    // distance a rolling can's top gives way to fingertips dragged over it.
    let trace = std::env::var("TRACE").is_ok();
    let strokes = env("STROKES", 1.0) as usize;
    let stroke_mm = env("STROKE_MM", 70.0) as usize;
    let advance = env("ADVANCE_MM", 0.5 * stroke_mm as f64) * 1e-3;
    // RAMP: over the last half of the slide the fingertips rise this far (mm).
    let ramp = env("RAMP", 0.0) * 1e-3;
    let where_now = |w: &World, what: &str| -> Result<(), Box<dyn std::error::Error>> {
        if trace {
            let (qa, _) = w.arm_state().ok_or("no arm")?;
            let t = panda::tcp_pose(&qa).translation;
            let c = w.object_position(0).ok_or("lost")?;
            eprintln!(
                "{what}: tcp x {:.4}, tip z {:.4} (commanded {:.4}); can x {:.4} z {:.4}",
                u(t.as_vec3()),
                t.z - FINGERTIP_BELOW_TCP,
                tcp_z - FINGERTIP_BELOW_TCP,
                u(c),
                c.z
            );
        }
        Ok(())
    };
    let mut q = pre;
    let steps = ((high - tcp_z) * 1e3) as usize;
    for n in 0..strokes {
        let x0 = sx + n as f64 * advance;
        q = ik(x0, high, &q)?;
        hold(&mut w, &model, &q, 300)?;
        for k in 1..=steps {
            q = ik(x0, high - k as f64 * 1e-3, &q)?;
            hold(&mut w, &model, &q, 20)?;
        }
        q = ik(x0, tcp_z, &q)?;
        hold(&mut w, &model, &q, 300)?;
        where_now(&w, &format!("stroke {n} pressed"))?;
        let half = 0.5 * stroke_mm as f64;
        for k in 1..=stroke_mm {
            let rise = ramp * ((k as f64 - half) / half).max(0.0);
            q = ik(x0 + k as f64 * 1e-3, tcp_z + rise, &q)?;
            hold(&mut w, &model, &q, 10)?;
            if k % 10 == 0 {
                where_now(&w, &format!("drag {k} mm"))?;
            }
        }
        hold(&mut w, &model, &q, 300)?;
        where_now(&w, "held")?;
        let x1 = x0 + stroke_mm as f64 * 1e-3;
        for k in 1..=steps {
            q = ik(x1, tcp_z + ramp + k as f64 * 1e-3, &q)?;
            hold(&mut w, &model, &q, 5)?;
            if k % 10 == 0 {
                where_now(&w, &format!("up {k} mm"))?;
            }
        }
    }
    for k in 0..5 {
        hold(&mut w, &model, &q, 200)?;
        where_now(&w, &format!("after {} ms", 200 * (k + 1)))?;
    }
    let p = w.object_position(0).ok_or("lost")?.as_dvec3();
    println!(
        "start x {:.3} (wall gap {:.1} mm), fingertip x {:.3} z {:.3}; end x {:.3} y {:.3} z {:.3}: moved {:.1} mm away from the wall",
        p0x,
        (p0x - r - wall_x) * 1e3,
        sx,
        tcp_z - FINGERTIP_BELOW_TCP,
        u(p.as_vec3()),
        p.y,
        p.z,
        (u(p.as_vec3()) - p0x) * 1e3
    );
    Ok(())
}
