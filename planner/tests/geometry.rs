//! The planner's geometry against the simulator: the cell, reachable views,
//! association of rendered views, and fusion after association.

use duqim_perception::frame::FrameView;
use duqim_perception::oracle::{Oracle, OracleConfig, OracleView};
use duqim_perception::position::object_position;
use duqim_planner::association::associate;
use duqim_planner::views::candidate_views;
use duqim_planner::workcell::Workcell;
use duqim_shared::adjacency::{Adjacency, Association, Posterior};
use duqim_shared::msg::look_at;
use duqim_shared::panda::{self, limits};
use duqim_sim::camera::{CameraConfig, frame_header, render};
use duqim_sim::scene::{BIN, DROP_OFF, Family, default_catalogue, generate};
use duqim_sim::world::World;
use glam::{DAffine3, DVec3};

#[test]
fn the_planners_cell_is_the_simulators() {
    let cell = Workcell::default();
    for (ours, sim) in [(cell.bin, BIN), (cell.drop_off, DROP_OFF)] {
        assert!((ours.centre - sim.centre.as_dvec3()).length() < 1e-6);
        assert!((ours.half_inner[0] - f64::from(sim.half_inner[0])).abs() < 1e-6);
        assert!((ours.half_inner[1] - f64::from(sim.half_inner[1])).abs() < 1e-6);
        assert!((ours.wall_height - f64::from(sim.wall_height)).abs() < 1e-6);
    }
}

#[test]
fn every_candidate_view_is_reachable_and_puts_the_camera_where_intended() {
    let views = candidate_views(&Workcell::default());
    assert!(views.len() >= 10, "only {} reachable views", views.len());
    for v in &views {
        for i in 0..panda::JOINTS {
            assert!(v.q[i] > limits::Q_MIN[i] && v.q[i] < limits::Q_MAX[i]);
        }
        let got = panda::camera_pose(&v.q);
        assert!((got.translation - v.camera.translation).length() < 2e-3);
        let z = got.matrix3.z_axis.dot(v.camera.matrix3.z_axis);
        assert!(z > 0.999, "optical axis off by {:.3} rad", z.acos());
        // It looks into the bin.
        let c = Workcell::default().bin.centre;
        let to_bin = (c - got.translation).normalize();
        assert!(got.matrix3.z_axis.dot(to_bin) > 0.99);
    }
}

struct Seen {
    view: OracleView,
    positions: Vec<Option<DVec3>>,
}

fn look(world: &World, truth_world: &mut World, pose: DAffine3, seed: u64) -> Seen {
    let cfg = CameraConfig::d435_like(320, 240);
    let f = render(&world.snapshot(), &pose, &cfg, seed);
    let bytes = f.rgbd_bytes();
    let header = frame_header(&cfg, seed, 0, 0, &pose);
    let truth = f.seen(truth_world.ground_truth(), 0);
    let view = Oracle::new(OracleConfig {
        min_visible: 0.3,
        ..OracleConfig::default()
    })
    .unwrap()
    .estimate(&truth, &header)
    .unwrap();
    let frame = FrameView::new(header, &bytes).unwrap();
    let positions = view
        .boxes
        .iter()
        .map(|b| object_position(&frame, b, &duqim_shared::workcell::BIN))
        .collect();
    Seen { view, positions }
}

#[test]
fn association_of_two_rendered_views_agrees_with_ground_truth() {
    let target = BIN.centre.as_dvec3() + DVec3::new(0.0, 0.0, 0.03);
    let (mut right, mut total) = (0usize, 0usize);
    for seed in 0..6u64 {
        let family = if seed % 2 == 0 {
            Family::Orderly
        } else {
            Family::Random
        };
        let scene = generate(
            family,
            700 + seed,
            &default_catalogue(),
            family.default_counts(),
        )
        .unwrap();
        let mut world = World::new(&scene).unwrap();
        let mut truth_world = World::new(&scene).unwrap();
        let a = look(
            &world,
            &mut truth_world,
            look_at(target + DVec3::new(-0.1, 0.0, 0.5), target),
            1,
        );
        let b = look(
            &world,
            &mut truth_world,
            look_at(target + DVec3::new(0.15, 0.25, 0.35), target),
            2,
        );
        let _ = &mut world;
        let map = associate(&a.positions, &b.positions, 0.06);
        for (k, m) in map.iter().enumerate() {
            // The right answer: the previous detection of the same truth object, if any.
            let want = a
                .view
                .truth_index
                .iter()
                .position(|&t| t == b.view.truth_index[k]);
            total += 1;
            right += usize::from(*m == want);
        }
    }
    let accuracy = right as f64 / total as f64;
    assert!(total > 20, "only {total} associations");
    assert!(
        accuracy >= 0.9,
        "association accuracy {accuracy:.3} over {total}"
    );
    eprintln!("association accuracy {accuracy:.3} over {total} objects");
}

#[test]
fn fusing_two_uncertain_but_right_views_after_association_gives_a_certain_posterior() {
    // Truth: 0 rests on 1, 1 on 2. View A sees them in order 0,1,2; view B as 2,0,1.
    let pos = [
        DVec3::new(0.45, 0.0, 0.1),
        DVec3::new(0.46, 0.0, 0.06),
        DVec3::new(0.47, 0.0, 0.02),
    ];
    let truth = |i: usize, j: usize| j == i + 1;
    let view = |order: &[usize]| {
        Adjacency::from_fn(3, |i, j| if truth(order[i], order[j]) { 0.8 } else { 0.2 }).unwrap()
    };
    let a_order = [0, 1, 2];
    let b_order = [2, 0, 1];
    let a_pos: Vec<Option<DVec3>> = a_order.iter().map(|&k| Some(pos[k])).collect();
    let b_pos: Vec<Option<DVec3>> = b_order
        .iter()
        .map(|&k| Some(pos[k] + DVec3::new(0.004, -0.003, 0.0)))
        .collect();
    let map = associate(&a_pos, &b_pos, 0.04);
    assert_eq!(map, vec![Some(2), Some(0), Some(1)]);
    let mut post = Posterior::from_view(&view(&a_order));
    let single = post.adjacency().max_entropy().unwrap().1;
    post.fuse(&view(&b_order), &Association::new(&map, 3).unwrap())
        .unwrap();
    let fused = post.adjacency();
    // Two 0.8 views agree: 0.8² / (0.8² + 0.2²) = 0.941 in B's order.
    for i in 0..3 {
        for j in 0..3 {
            if i != j {
                let want = if truth(b_order[i], b_order[j]) {
                    0.941
                } else {
                    0.059
                };
                assert!(
                    (fused.get(i, j) - want).abs() < 2e-3,
                    "({i},{j}) {}",
                    fused.get(i, j)
                );
            }
        }
    }
    assert!(fused.max_entropy().unwrap().1 < single);
}

#[test]
fn the_carry_from_the_bin_to_the_drop_pose_stays_on_one_arm_branch() {
    use duqim_planner::workcell::Poses;
    // The carry is one joint-space move from above the bin; a joint that
    // turns by more than a quarter turn on the way (the wrist flipping to
    // the other IK branch) swings a held object out of the fingers.
    let poses = Poses::new(&Workcell::default()).unwrap();
    for (i, (o, d)) in poses.observe.iter().zip(&poses.drop).enumerate() {
        assert!(
            (o - d).abs() < core::f64::consts::FRAC_PI_2,
            "joint {} turns {o:.2} -> {d:.2} rad on the carry",
            i + 1
        );
    }
}

#[test]
fn every_drop_slot_keeps_the_longest_object_inside_the_drop_off_box_and_is_reachable() {
    use duqim_planner::skills::grasp::DROP_SLOTS;
    use duqim_planner::workcell::{Poses, solve_tcp};
    let cell = Workcell::default();
    let box_ = cell.drop_off;
    // The drop pose closes the fingers along y: a long object held across its
    // narrow side lies along x, at most the hand's opening wide along y.
    let longest = default_catalogue()
        .iter()
        .flat_map(|f| f.half_max)
        .fold(0.0f32, f32::max);
    let poses = Poses::new(&cell).unwrap();
    let high = panda::tcp_pose(&poses.drop);
    for (dx, dy) in DROP_SLOTS {
        assert!(
            dx.abs() + f64::from(longest) < box_.half_inner[0],
            "slot ({dx}, {dy}): a {longest} m half-length reaches a wall"
        );
        assert!(dy.abs() + 0.5 * limits::GRIPPER_MAX_WIDTH < box_.half_inner[1]);
        // The housing spans the closing direction (y here): inside the walls,
        // a set-down as low as the floor never lands it on a wall's top.
        assert!(
            dy.abs() + limits::HAND_BODY_HALF_LENGTH <= box_.half_inner[1],
            "slot ({dx}, {dy}): the hand's housing reaches over a wall"
        );
        assert!(dx.abs() + limits::HAND_BODY_HALF_WIDTH < box_.half_inner[0]);
        let mut low = high;
        low.translation += DVec3::new(dx, dy, 0.0);
        low.translation.z = box_.centre.z + 0.03;
        assert!(
            solve_tcp(&low, &poses.drop).is_ok(),
            "slot ({dx}, {dy}) out of reach"
        );
    }
    // No two spots alike: each takes its own object.
    for (i, a) in DROP_SLOTS.iter().enumerate() {
        for b in &DROP_SLOTS[i + 1..] {
            assert!((a.0 - b.0).hypot(a.1 - b.1) > 0.05, "{a:?} and {b:?}");
        }
    }
}
