use super::*;
use crate::probe::{joint_impedance as impedance, top_down};
use duqim_shared::panda::{self, READY};

fn arm_world() -> World {
    let scene = crate::scene::Scene {
        family: "empty".into(),
        seed: 0,
        objects: Vec::new(),
        settle: false,
        cell: duqim_shared::workcell::Workcell::STANDARD,
    };
    let mut w = World::new(&scene).unwrap();
    w.add_arm(&PandaModel::default(), &READY).unwrap();
    w
}

#[test]
fn joint_angles_start_where_they_were_set() {
    let w = arm_world();
    let (q, dq) = w.arm_state().unwrap();
    for i in 0..JOINTS {
        assert!(
            (q[i] - READY[i]).abs() < 1e-5,
            "joint {i}: {} vs {}",
            q[i],
            READY[i]
        );
        assert!(dq[i].abs() < 1e-9);
    }
}

#[test]
fn gravity_compensation_from_the_shared_model_holds_the_arm_still() {
    let mut w = arm_world();
    let model = PandaModel::default();
    for _ in 0..2000 {
        let (q, _) = w.arm_state().unwrap();
        w.set_torques(&model.gravity(&q)).unwrap();
        w.step().unwrap();
    }
    let (q, _) = w.arm_state().unwrap();
    let drift = (0..JOINTS)
        .map(|i| (q[i] - READY[i]).abs())
        .fold(0.0, f64::max);
    assert!(drift < 1e-3, "drift {drift} rad after 2 s");
    // Without compensation it falls.
    w.set_torques(&[0.0; JOINTS]).unwrap();
    for _ in 0..200 {
        w.step().unwrap();
    }
    let (q2, _) = w.arm_state().unwrap();
    assert!(
        (q2[1] - q[1]).abs() > 0.01,
        "the arm must sag without gravity torques"
    );
}

#[test]
fn a_torque_step_gives_the_acceleration_the_model_predicts() {
    let mut w = arm_world();
    let model = PandaModel::default();
    let g = model.gravity(&READY);
    for joint in [0usize, 3, 5] {
        let mut w2 = arm_world();
        let step = if joint < 4 { 2.0 } else { 0.3 };
        let mut tau = g;
        tau[joint] += step;
        w2.set_torques(&tau).unwrap();
        let steps = 5;
        for _ in 0..steps {
            w2.step().unwrap();
        }
        let (_, dq) = w2.arm_state().unwrap();
        let measured = dq[joint] / (steps as f64 * 1e-3);
        // Predicted: (M + armature) q̈ = Δτ, solved by Gaussian elimination.
        let mut m = model.mass_matrix(&READY);
        for i in 0..JOINTS {
            m[i][i] += f64::from(ARMATURE);
        }
        let mut rhs = [0.0; JOINTS];
        rhs[joint] = step;
        let ddq = solve(m, rhs);
        let rel = (measured - ddq[joint]).abs() / ddq[joint].abs();
        // 1 %: the velocity is the solver's, as of this step. (Read from the
        // link bodies it lagged one substep: 5 % low over 5 steps at 4 substeps.)
        assert!(
            rel < 0.01,
            "joint {joint}: measured {measured}, predicted {}",
            ddq[joint]
        );
    }
    w.step().unwrap();
    let _ = panda::READY;
}

fn solve(mut a: [[f64; JOINTS]; JOINTS], mut b: [f64; JOINTS]) -> [f64; JOINTS] {
    for c in 0..JOINTS {
        let p = (c..JOINTS)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..JOINTS {
            let f = a[r][c] / a[c][c];
            for k in c..JOINTS {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; JOINTS];
    for r in (0..JOINTS).rev() {
        let s: f64 = (r + 1..JOINTS).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

#[test]
fn nan_torques_are_rejected() {
    let mut w = arm_world();
    let mut tau = [0.0; JOINTS];
    tau[2] = f64::NAN;
    assert!(w.set_torques(&tau).is_err());
    let mut bad = READY;
    bad[3] = 0.5;
    let scene = crate::scene::Scene {
        family: "empty".into(),
        seed: 0,
        objects: Vec::new(),
        settle: false,
        cell: duqim_shared::workcell::Workcell::STANDARD,
    };
    let mut w2 = World::new(&scene).unwrap();
    assert!(w2.add_arm(&PandaModel::default(), &bad).is_err());
}

/// A 5 × 4 × 4 cm box on the table at x = 0.5 m.
const BOX_ON_TABLE: &str = r#"
[[objects]]
shape = "box"
half_extents = [0.025, 0.02, 0.02]
position = [0.5, 0.0, 0.0305]
"#;

/// The world with [`BOX_ON_TABLE`], the box's height, and the top-down
/// grasp on it with the pose `lift` above it (IK from ready).
fn box_grasp(lift: f64) -> (World, f64, Joints, Joints) {
    let w = World::from_toml(BOX_ON_TABLE, "box").unwrap();
    let cfg = panda::IkConfig::default();
    let z0 = w.object_position(0).unwrap().z as f64;
    let grasp = panda::solve_ik(&top_down(0.5, 0.0, z0), &READY, &cfg)
        .unwrap()
        .q;
    let lifted = panda::solve_ik(&top_down(0.5, 0.0, z0 + lift), &grasp, &cfg)
        .unwrap()
        .q;
    (w, z0, grasp, lifted)
}

#[test]
fn a_parallel_grasp_lifts_a_box_and_holds_it_while_the_arm_moves() {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    let (mut w, z0, grasp, lifted) = box_grasp(0.15);
    let model = PandaModel::default();
    w.add_arm(&model, &grasp).unwrap();
    let run = |w: &mut World, qd: &Joints, ms: usize| hold_at(w, &model, qd, ms);
    run(&mut w, &grasp, 200);
    assert!(
        (w.object_position(0).unwrap().z as f64 - z0).abs() < 0.003,
        "the open hand leaves the box alone"
    );
    let mut cmd = GripperCommand::new(1, GripperAction::Grasp, 0.04, 0.05, 20.0);
    cmd.epsilon_inner = 0.005;
    w.gripper_command(&cmd).unwrap();
    run(&mut w, &grasp, 1500);
    let (width, grasped, busy) = w.gripper_state().unwrap();
    assert!(
        !busy && grasped,
        "width {width}, grasped {grasped}, busy {busy}"
    );
    assert!((width - 0.04).abs() < 0.005, "{width}");
    // Lift 15 cm in 1 s, then swing joint 1 by 0.3 rad in 1 s, then hold 1 s.
    for k in 1..=1000 {
        let a = k as f64 / 1000.0;
        let qd: Joints = core::array::from_fn(|i| grasp[i] + a * (lifted[i] - grasp[i]));
        run(&mut w, &qd, 1);
    }
    for k in 1..=1000 {
        let mut qd = lifted;
        qd[0] += 0.3 * k as f64 / 1000.0;
        run(&mut w, &qd, 1);
    }
    let mut qd = lifted;
    qd[0] += 0.3;
    run(&mut w, &qd, 1000);
    let p = w.object_position(0).unwrap();
    let (q, _) = w.arm_state().unwrap();
    let tcp = panda::tcp_pose(&q).translation;
    assert!(p.z as f64 > z0 + 0.12, "box at {p}");
    assert!((p.as_dvec3() - tcp).length() < 0.02, "box {p} vs tcp {tcp}");
    assert!(w.gripper_state().unwrap().1, "still grasped");
}

#[test]
fn gripper_moves_to_a_width_and_rejects_bad_commands() {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    let mut w = arm_world();
    let model = PandaModel::default();
    w.gripper_command(&GripperCommand::new(1, GripperAction::Move, 0.03, 0.1, 0.0))
        .unwrap();
    for _ in 0..1500 {
        let (q, dq) = w.arm_state().unwrap();
        w.set_torques(&impedance(&model, &q, &dq, &READY)).unwrap();
        w.step().unwrap();
    }
    let (width, grasped, busy) = w.gripper_state().unwrap();
    assert!(
        (width - 0.03).abs() < 0.002 && !busy && !grasped,
        "{width} {busy} {grasped}"
    );
    let bad = GripperCommand::new(2, GripperAction::Move, 0.2, 0.1, 0.0);
    assert!(w.gripper_command(&bad).is_err());
}

/// Holds the arm at `qd` for `ms` steps under joint impedance.
fn hold_at(w: &mut World, model: &PandaModel, qd: &Joints, ms: usize) {
    for _ in 0..ms {
        let (q, dq) = w.arm_state().unwrap();
        w.set_torques(&impedance(model, &q, &dq, qd)).unwrap();
        w.step().unwrap();
    }
}

/// A smooth (cosine) joint-space move from `from` to `to` in `ms` steps, as
/// the trajectory generator's.
fn glide(w: &mut World, model: &PandaModel, from: &Joints, to: &Joints, ms: usize) {
    for k in 1..=ms {
        let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ms as f64).cos();
        let qd: Joints = core::array::from_fn(|i| from[i] + s * (to[i] - from[i]));
        hold_at(w, model, &qd, 1);
    }
}

/// Closes on a lying bottle (46 mm across, axis along x) with the fingertips
/// `depth` below its top, lifts 15 cm and swings joint 1 by a radian as the
/// carry does; whether it is still between the fingers.
fn lying_bottle_held_after_carry(depth: f64) -> bool {
    lying_bottle_after_carry(depth, 0.0, 40.0).is_some()
}

/// As [`lying_bottle_held_after_carry`], closing `offset` (m) along the
/// bottle's axis from its middle with `force` (N): `None` when it was lost,
/// else how far its axis then is from level (degrees).
fn lying_bottle_after_carry(depth: f64, offset: f64, force: f64) -> Option<f64> {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    let (r, axis_z) = (0.023, 0.034);
    let text = format!(
        "[[objects]]\nshape = \"cylinder\"\nhalf_extents = [{r}, {r}, 0.06]\nposition = [0.5, 0.0, {axis_z}]\nrpy = [0.0, 1.5708, 0.0]\nmass = 0.14\n"
    );
    let mut w = World::from_toml(&text, "bottle").unwrap();
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    let top = w.object_position(0).unwrap().z as f64 + r;
    let z = top - depth + panda::limits::FINGERTIP_BELOW_TCP;
    let x = 0.5 + offset;
    let pre = panda::solve_ik(&top_down(x, 0.0, z + 0.12), &READY, &cfg)
        .unwrap()
        .q;
    let grasp = panda::solve_ik(&top_down(x, 0.0, z), &pre, &cfg).unwrap().q;
    let lifted = panda::solve_ik(&top_down(x, 0.0, z + 0.15), &grasp, &cfg)
        .unwrap()
        .q;
    w.add_arm(&model, &pre).unwrap();
    w.gripper_command(&GripperCommand::new(
        1,
        GripperAction::Move,
        0.066,
        0.1,
        0.0,
    ))
    .unwrap();
    let run = |w: &mut World, qd: &Joints, ms: usize| hold_at(w, &model, qd, ms);
    let go = |w: &mut World, from: &Joints, to: &Joints, ms: usize| glide(w, &model, from, to, ms);
    run(&mut w, &pre, 400);
    go(&mut w, &pre, &grasp, 800);
    run(&mut w, &grasp, 200);
    let mut cmd = GripperCommand::new(2, GripperAction::Grasp, 0.034, 0.05, force);
    cmd.epsilon_inner = 0.034;
    cmd.epsilon_outer = 0.02;
    w.gripper_command(&cmd).unwrap();
    run(&mut w, &grasp, 800);
    go(&mut w, &grasp, &lifted, 1000);
    let mut swung = lifted;
    swung[0] += 1.0;
    go(&mut w, &lifted, &swung, 1200);
    run(&mut w, &swung, 300);
    let (q, _) = w.arm_state().unwrap();
    let tcp = panda::tcp_pose(&q).translation;
    let p = w.object_position(0).unwrap().as_dvec3();
    // Its middle is `offset` from the fingers when it is held level.
    if (p - tcp).length() > offset.abs() + 0.06 || !w.gripper_state().unwrap().1 {
        return None;
    }
    let q = glam::DQuat::from_array(w.ground_truth().objects[0].pose.orientation);
    let axis = q * glam::DVec3::Z;
    Some(axis.z.abs().min(1.0).asin().to_degrees())
}

#[test]
fn a_lying_bottle_holds_closed_at_its_widest_section_and_slips_from_its_shoulder() {
    // Fingertips 1 mm below the axis: the pads press on vertical surface.
    assert!(lying_bottle_held_after_carry(0.024), "closed at the axis");
    // 9 mm above it the pads' edges meet the surface 23° off vertical:
    // friction (0.9) holds what the squeeze wedges down (tan 23° = 0.42).
    assert!(
        lying_bottle_held_after_carry(0.014),
        "closed 9 mm above the axis"
    );
    // 19 mm above it, 56° off vertical (tan 56° = 1.47 > 0.9), the pads press
    // down on the shoulder and squeeze the bottle out (perception's
    // `grasp::contact` keeps the fingertips within 2 mm of the widest section).
    // Coulomb puts the edge at 15 mm (42°); the solver lets go 11–13 mm above
    // the axis at 4 substeps of one pass, 13–15 mm at 2 of two, so the test
    // stays clear of it on both sides.
    assert!(
        !lying_bottle_held_after_carry(0.004),
        "closed on the shoulder"
    );
}

#[test]
fn a_lying_bottle_held_off_its_middle_stays_level_until_friction_gives_way() {
    // Held 4 cm off its middle it does not pivot about the closing axis: the
    // pads' friction resists spin (`world::twist`), as a real pad's does.
    let level = lying_bottle_after_carry(0.024, 0.04, 40.0).expect("held at 40 N");
    assert!(level < 10.0, "turned {level:.0}° in the fingers at 40 N");
    // At 5 N the same grasp holds the bottle up (friction 2 × 0.9 × 5 N
    // against its 1.4 N weight) but not level: the spin it resists is
    // bounded by the force pressing it, nothing else holds it. The pads'
    // torsional limit (0.05 N·m) falls short of the 0.056 N·m its weight
    // turns it with; the line contacts' own friction holds a little more,
    // so it settles part-way: 10.7° against 4.6° at 40 N (2026-12-18).
    let loose = lying_bottle_after_carry(0.024, 0.04, 5.0);
    assert!(
        loose.is_none_or(|t| t > 2.0 * level),
        "at 5 N it stayed within {loose:?}° of level, at 40 N {level:.1}°"
    );
}

/// Closes as the planner does (opened to 76 mm, a grasp towards 54 mm at
/// 40 N) on a 39 × 46 × 36 mm box of 26 g (the catalogue's small box),
/// turned `yaw` about the vertical from the closing direction, the
/// fingertips 16 mm below its top; lifts 15 cm and swings joint 1 by a
/// radian as the carry does. `None` when it was lost, else how far (m) its
/// centre moved relative to the hand from the closed grasp to the end, and
/// how far (degrees) it turned relative to the hand.
fn small_box_after_carry(yaw_deg: f64) -> Option<(f64, f64)> {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    let h = [0.0197, 0.023, 0.0179];
    let text = format!(
        "[[objects]]\nshape = \"box\"\nhalf_extents = [{}, {}, {}]\nposition = [0.5, 0.0, {}]\nrpy = [0.0, 0.0, {}]\nmass = 0.026\n",
        h[0],
        h[1],
        h[2],
        0.011 + h[2],
        yaw_deg.to_radians()
    );
    let mut w = World::from_toml(&text, "box").unwrap();
    let model = PandaModel::default();
    let cfg = panda::IkConfig::default();
    let top = w.object_position(0).unwrap().z as f64 + h[2];
    let z = top - 0.016 + panda::limits::FINGERTIP_BELOW_TCP;
    let pre = panda::solve_ik(&top_down(0.5, 0.0, z + 0.12), &READY, &cfg)
        .unwrap()
        .q;
    let grasp = panda::solve_ik(&top_down(0.5, 0.0, z), &pre, &cfg)
        .unwrap()
        .q;
    let lifted = panda::solve_ik(&top_down(0.5, 0.0, z + 0.15), &grasp, &cfg)
        .unwrap()
        .q;
    w.add_arm(&model, &pre).unwrap();
    w.gripper_command(&GripperCommand::new(
        1,
        GripperAction::Move,
        0.076,
        0.1,
        0.0,
    ))
    .unwrap();
    let run = |w: &mut World, qd: &Joints, ms: usize| hold_at(w, &model, qd, ms);
    let go = |w: &mut World, from: &Joints, to: &Joints, ms: usize| glide(w, &model, from, to, ms);
    // Where the box is in the hand's frame, and how it is turned.
    let in_hand = |w: &mut World| {
        let (q, _) = w.arm_state().unwrap();
        let tcp = panda::tcp_pose(&q);
        let o = &w.ground_truth().objects[0].pose;
        let turn =
            glam::DQuat::from_mat3(&tcp.matrix3).inverse() * glam::DQuat::from_array(o.orientation);
        (
            tcp.matrix3.transpose() * (glam::DVec3::from_array(o.position) - tcp.translation),
            turn,
        )
    };
    run(&mut w, &pre, 400);
    go(&mut w, &pre, &grasp, 800);
    run(&mut w, &grasp, 200);
    let mut cmd = GripperCommand::new(2, GripperAction::Grasp, 0.054, 0.05, 40.0);
    cmd.epsilon_inner = 0.054;
    cmd.epsilon_outer = 0.019;
    w.gripper_command(&cmd).unwrap();
    run(&mut w, &grasp, 800);
    let (p0, r0) = in_hand(&mut w);
    go(&mut w, &grasp, &lifted, 1000);
    let mut swung = lifted;
    swung[0] += 1.0;
    go(&mut w, &lifted, &swung, 1200);
    run(&mut w, &swung, 300);
    let (p1, r1) = in_hand(&mut w);
    if p1.length() > 0.06 || !w.gripper_state().unwrap().1 {
        return None;
    }
    Some((p1.distance(p0), r1.angle_between(r0).to_degrees()))
}

#[test]
fn a_small_box_held_square_or_across_its_corners_stays_put_in_the_fingers() {
    // Square to its faces and at 60° to them (the pads on two opposite
    // vertical edges, 56 mm apart): friction at 40 N holds its 0.26 N weight
    // many times over, and the pads' torsional friction keeps it from
    // turning about the closing axis (`world::twist`): 1.4 mm and 3.7°, 1.9 mm
    // and 5.9° (2026-12-24). With the whole of the last step's torque kept,
    // the first turned 246° in the lift and fell in the swing.
    for yaw in [90.0, 60.0] {
        let (moved, turned) =
            small_box_after_carry(yaw).unwrap_or_else(|| panic!("lost, closed at {yaw}°"));
        assert!(
            moved < 0.005 && turned < 10.0,
            "closed at {yaw}°: moved {:.1} mm and turned {turned:.1}° in the fingers",
            moved * 1e3
        );
    }
}

/// Whether the solver gets the limit of arm joint `i` (0-based) this step.
fn arm_limit_enabled(w: &World, i: usize) -> bool {
    let body = w.arm.as_ref().unwrap().bodies()[i + 1];
    let id = *w.physics.multibody_joints.rigid_body_link(body).unwrap();
    let mb = w
        .physics
        .multibody_joints
        .get_multibody(id.multibody)
        .unwrap();
    let link = mb.link(id.id).unwrap();
    link.joint.data.limit_axes.contains(JointAxis::AngX.into())
}

#[test]
fn limits_handed_to_the_solver_only_near_them_give_the_same_motion() {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    let model = PandaModel::default();
    // Joint 4 driven 0.27 rad past its upper limit and joint 1 past its
    // lower one while the fingers close onto their stop, then back to ready
    // while they open onto the other stop: every limit is met once.
    let mut past = READY;
    past[3] = panda::limits::Q_MAX[3] + 0.2;
    past[0] = panda::limits::Q_MIN[0] - 0.2;
    let mut worlds = [arm_world(), arm_world()];
    worlds[1].set_limit_gating(false);
    let close = GripperCommand::new(1, GripperAction::Move, 0.0, 0.1, 0.0);
    let open = GripperCommand::new(2, GripperAction::Move, 0.08, 0.1, 0.0);
    let mut worst = 0.0f64;
    let (mut highest_q4, mut lowest_q1) = (f64::MIN, f64::MAX);
    let mut gated_at_ready = false;
    for (phase, target, cmd) in [(0, past, close), (1, READY, open)] {
        for w in &mut worlds {
            w.gripper_command(&cmd).unwrap();
        }
        for ms in 0..1500 {
            for w in &mut worlds {
                hold_at(w, &model, &target, 1);
            }
            let (qa, _) = worlds[0].arm_state().unwrap();
            let (qb, _) = worlds[1].arm_state().unwrap();
            let (fa, fb) = (
                worlds[0].finger_openings().unwrap(),
                worlds[1].finger_openings().unwrap(),
            );
            for i in 0..JOINTS {
                worst = worst.max((qa[i] - qb[i]).abs());
            }
            for k in 0..2 {
                worst = worst.max(f64::from((fa[k] - fb[k]).abs()));
            }
            highest_q4 = highest_q4.max(qa[3]);
            lowest_q1 = lowest_q1.min(qa[0]);
            if phase == 1 && ms == 1499 {
                // Back at ready, far from every arm limit: none is solved.
                gated_at_ready = (0..JOINTS).all(|i| !arm_limit_enabled(&worlds[0], i))
                    && (0..JOINTS).all(|i| arm_limit_enabled(&worlds[1], i));
            }
        }
    }
    // The limits acted: the joints stopped at them, not at their targets.
    assert!(
        (highest_q4 - panda::limits::Q_MAX[3]).abs() < 0.02,
        "joint 4 reached {highest_q4}, its limit is {}",
        panda::limits::Q_MAX[3]
    );
    assert!(
        (lowest_q1 - panda::limits::Q_MIN[0]).abs() < 0.02,
        "joint 1 reached {lowest_q1}, its limit is {}",
        panda::limits::Q_MIN[0]
    );
    assert!(gated_at_ready, "at ready the arm's limits must be left out");
    // Bit for bit: a limit the joint is inside of has impulse bounds [0, 0]
    // in rapier's solver, so leaving it out changes no other constraint.
    assert!(
        worst == 0.0,
        "gated and ungated limits moved the arm apart by {worst}"
    );
}

#[test]
fn limits_handed_to_the_solver_only_near_them_hold_and_lift_a_box_the_same() {
    use duqim_shared::msg::{GripperAction, GripperCommand};
    // Contacts between the fingers and a box, the fingers starting at their
    // opening stop and leaving it: the box's path is the same bit for bit.
    let model = PandaModel::default();
    let mut paths = Vec::new();
    for gating in [true, false] {
        let (mut w, z0, grasp, lifted) = box_grasp(0.1);
        w.set_limit_gating(gating);
        w.add_arm(&model, &grasp).unwrap();
        hold_at(&mut w, &model, &grasp, 100);
        let cmd = GripperCommand::new(1, GripperAction::Grasp, 0.04, 0.05, 20.0);
        w.gripper_command(&cmd).unwrap();
        hold_at(&mut w, &model, &grasp, 1000);
        let mut path = Vec::new();
        for k in 1..=800 {
            let a = k as f64 / 800.0;
            let qd: Joints = core::array::from_fn(|i| grasp[i] + a * (lifted[i] - grasp[i]));
            hold_at(&mut w, &model, &qd, 1);
            path.push(w.object_position(0).unwrap());
        }
        assert!(
            path.last().unwrap().z as f64 > z0 + 0.08,
            "the box must be lifted"
        );
        paths.push(path);
    }
    assert!(
        paths[0] == paths[1],
        "the box moved differently with gated limits"
    );
}
