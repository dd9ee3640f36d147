use super::*;
use crate::scene::{BIN, DROP_OFF, Family, default_catalogue, generate};

use crate::testing::stack_world;

#[test]
fn a_hand_built_stack_yields_exactly_its_support_graph() {
    let mut world = stack_world();
    let g = world.support_graph();
    let mut expected = [[0u8; MAX_OBJECTS]; MAX_OBJECTS];
    expected[1][0] = 1; // box on board
    expected[2][1] = 1; // can on box
    assert_eq!(g, expected);
    let gt = world.ground_truth();
    assert!(gt.supports_any(0) && gt.supports_any(1) && !gt.supports_any(2) && !gt.supports_any(3));
    for o in gt.objects() {
        assert!(o.flags & object_flags::IN_BIN != 0, "{o:?}");
    }
    assert!(gt.validate().is_ok());
}

#[test]
fn removing_a_support_makes_the_object_on_top_fall() {
    let mut world = stack_world();
    let before = world.object_position(2).unwrap().z;
    world.remove_object(1);
    world.settle(2.0).unwrap();
    let after = world.object_position(2).unwrap().z;
    // The can drops by the box's height (0.04 m), onto the board.
    assert!((before - after - 0.04).abs() < 0.01, "{before} -> {after}");
    let g = world.support_graph();
    assert_eq!(g[2][0], 1, "the can now rests on the board");
    let gt = world.ground_truth();
    assert!(gt.objects[1].flags & object_flags::CLEARED != 0);
}

#[test]
fn random_piles_settle_in_the_bin_and_are_deterministic() {
    let cat = default_catalogue();
    let scene = generate(Family::Random, 5, &cat, Family::Random.default_counts()).unwrap();
    let mut a = World::new(&scene).unwrap();
    let mut b = World::new(&scene).unwrap();
    let (ga, gb) = (a.ground_truth(), b.ground_truth());
    assert_eq!(ga, gb, "same scene, same bytes");
    let in_bin = ga
        .objects()
        .iter()
        .filter(|o| o.flags & object_flags::IN_BIN != 0)
        .count();
    assert_eq!(in_bin, scene.objects.len(), "everything lands in the bin");
    // A pile has stacking.
    let edges: usize = ga.support.iter().flatten().map(|&v| usize::from(v)).sum();
    assert!(edges >= 2, "{edges} support edges");
}

/// The world is built from the scene's cell, not a constant: a pile dropped
/// into a bin 10 cm further out lands in that bin, and its walls hold it.
#[test]
fn a_pile_in_another_cell_settles_in_that_cells_bin() {
    use duqim_shared::workcell::Workcell;
    let mut cell = Workcell::STANDARD;
    cell.bin.centre.x += 0.10;
    cell.bin.half_inner = [0.14, 0.18];
    let cat = default_catalogue();
    let scene = crate::scene::generate_in(&cell, Family::Random, 5, &cat, (8, 8)).unwrap();
    let mut world = World::new(&scene).unwrap();
    let inner = BinGeometry::of(&cell.bin);
    let gt = world.ground_truth();
    for o in gt.objects() {
        let p = Vec3::from_array(o.pose.position.map(|v| v as f32));
        assert!(o.flags & object_flags::IN_BIN != 0, "{o:?}");
        assert!(inner.contains_xy(p, 0.0), "{p} outside the moved bin");
        assert!(p.x > BIN.centre.x - BIN.half_inner[0] + 0.10 - 1e-3, "{p}");
    }
}

#[test]
fn orderly_scenes_keep_their_stacks() {
    let cat = default_catalogue();
    let mut stacked = 0;
    for seed in 0..6 {
        let scene = generate(Family::Orderly, seed, &cat, (3, 6)).unwrap();
        let mut w = World::new(&scene).unwrap();
        let gt = w.ground_truth();
        assert!(
            gt.objects()
                .iter()
                .all(|o| o.flags & object_flags::IN_BIN != 0),
            "seed {seed}"
        );
        if gt.support.iter().flatten().any(|&v| v != 0) {
            stacked += 1;
        }
    }
    assert!(
        stacked >= 5,
        "{stacked}/6 orderly scenes have a support edge"
    );
}

#[test]
fn a_hard_drop_breaks_a_fragile_object() {
    let text = r#"
[[objects]]
shape = "cylinder"
half_extents = [0.025, 0.025, 0.06]
position = [0.5, 0.0, 0.071]
fragile = true
"#;
    let mut world = World::from_toml(text, "bottle").unwrap();
    assert_eq!(world.ground_truth().broken_events, 0);
    let body = world.objects[0].body;
    let rb = &mut world.physics.bodies[body];
    let mut pose = *rb.position();
    pose.translation.z += 0.4;
    rb.set_position(pose, true);
    world.settle(2.0).unwrap();
    let gt = world.ground_truth();
    assert_eq!(gt.broken_events, 1);
    assert!(gt.objects[0].flags & object_flags::BROKEN != 0);
}

#[test]
fn an_object_off_the_table_comes_to_rest_below_it_and_counts_as_fallen() {
    let mut world = stack_world();
    let body = world.objects[3].body;
    let rb = &mut world.physics.bodies[body];
    let mut pose = *rb.position();
    pose.translation = Vector::new(3.0, 0.0, 0.5);
    rb.set_position(pose, true);
    // Ten seconds of free fall would exceed the runaway speed; it must not.
    for _ in 0..10_000 {
        world.step().unwrap();
    }
    let z = world.physics.bodies[body].translation().z;
    assert!((-0.6..-0.45).contains(&z), "z = {z}");
    let gt = world.ground_truth();
    assert!(gt.objects[3].flags & object_flags::FELL != 0);
    assert_eq!(gt.fell_events, 1);
}

#[test]
fn divergence_is_reported_not_ignored() {
    let mut world = stack_world();
    let body = world.objects[3].body;
    world.physics.bodies[body].set_linvel(Vector::new(f32::NAN, 0.0, 0.0), true);
    let err = world.step().unwrap_err();
    assert!(matches!(err, SimError::Diverged { .. }), "{err}");
}

#[test]
fn a_substep_count_outside_one_to_sixteen_is_refused_and_says_what_it_takes() {
    let mut world = stack_world();
    for bad in [0, MAX_SUBSTEPS + 1] {
        let err = world.set_substeps(bad).unwrap_err().to_string();
        assert!(err.contains("give 1 to 16"), "{err}");
    }
    world.set_substeps(4).unwrap();
    assert_eq!(
        world.physics.integration_parameters.num_solver_iterations,
        4
    );
    world.step().unwrap();
}

#[test]
fn a_solver_pass_count_outside_one_to_sixteen_is_refused_and_says_what_it_takes() {
    let mut world = stack_world();
    assert_eq!(
        world
            .physics
            .integration_parameters
            .num_internal_pgs_iterations,
        SOLVER_PASSES
    );
    for bad in [0, MAX_SUBSTEPS + 1] {
        let err = world.set_solver_passes(bad).unwrap_err().to_string();
        assert!(err.contains("give 1 to 16"), "{err}");
    }
    world.set_solver_passes(1).unwrap();
    assert_eq!(
        world
            .physics
            .integration_parameters
            .num_internal_pgs_iterations,
        1
    );
    world.step().unwrap();
}

#[test]
fn a_lying_tube_sent_rolling_stops_within_centimetres_and_a_can_rolls_on() {
    let tube = roll_distance("tube", 0.3);
    let can = roll_distance("cylinder", 0.3);
    assert!(tube < 0.03, "the tube went {tube:.3} m");
    assert!(can > 0.1, "the can went only {can:.3} m");
}

/// A paste tube lying along x on a flat box on the table, settled; the
/// world and the box's and the tube's bodies.
fn tube_on_a_box() -> (World, RigidBodyHandle, RigidBodyHandle) {
    let text = "[[objects]]\nshape = \"box\"\nhalf_extents = [0.05, 0.05, 0.02]\nposition = [0.5, 0.0, 0.032]\nmass = 0.2\n\n[[objects]]\nshape = \"tube\"\nhalf_extents = [0.015, 0.015, 0.06]\nposition = [0.5, 0.0, 0.068]\nrpy = [0.0, 1.5707963, 0.0]\nmass = 0.06\n";
    let mut w = World::from_toml(text, "tube on a box").expect("a tube on a box");
    w.settle(1.0).expect("settles");
    // Awake, with this step's contacts in the narrow phase.
    let (b, t) = (w.objects[0].body, w.objects[1].body);
    w.physics.bodies[b].wake_up(true);
    w.physics.bodies[t].wake_up(true);
    w.step().expect("steps");
    (w, b, t)
}

/// One step of rolling resistance alone, with the tube and the box given
/// spins `tube` and `under` (rad/s) about the tube's axis; their spins after.
fn resisted(tube: f32, under: f32) -> (f32, f32) {
    let (mut w, b, t) = tube_on_a_box();
    let axis = w.physics.bodies[t].rotation() * Vec3::Z;
    assert!(axis.x.abs() > 0.99, "the tube lies along x: {axis}");
    w.physics.bodies[b].set_angvel(axis * under, true);
    w.physics.bodies[t].set_angvel(axis * tube, true);
    w.roll.apply(&mut w.physics, &w.objects, DT);
    let spin = |h: RigidBodyHandle| w.physics.bodies[h].angvel().dot(axis);
    (spin(t), spin(b))
}

/// Rolling resistance stops the spin between a tube and what it lies on,
/// not the tube's own. Before it did, a tube lying on a turning object
/// braked itself and pushed the object on every step, the contacts carried
/// it along again, and in the drop-off box's heap a tube spun up to
/// 700 rad/s until the simulator stopped (random scenes 100 and 105).
#[test]
fn a_tube_turning_with_what_it_lies_on_is_not_braked_and_does_not_push_it() {
    // Within 0.01 rad/s: what is left is the small torque that held the tube
    // still while it settled (the absolute spin's brake took 1.36 rad/s).
    let (tube, under) = resisted(3.0, 3.0);
    assert!(
        (tube - 3.0).abs() < 0.01,
        "the tube was braked to {tube} rad/s"
    );
    assert!(
        (under - 3.0).abs() < 0.01,
        "the box was pushed to {under} rad/s"
    );
    // Spinning on a box at rest, the tube is braked and the box takes the
    // reaction: the spin between them falls, and does not change sign.
    let (tube, under) = resisted(3.0, 0.0);
    assert!(tube < 3.0 - 0.1, "the tube kept {tube} rad/s");
    assert!(under > 0.0, "the box took no reaction: {under} rad/s");
    assert!(
        tube - under > 0.0,
        "the spin between them reversed: {tube} against {under}"
    );
}

/// A torque a lying tube no longer needs dies away: started from the
/// largest torque its weight allows, the tube's spin on the table is gone
/// within a few hundred steps, not kept turning back and forth.
#[test]
fn a_rolling_torque_left_over_dies_away() {
    let mut w = lying_on_the_table("tube");
    w.settle(1.0).expect("settles");
    let body = w.objects[0].body;
    w.physics.bodies[body].wake_up(true);
    // The weight's torque limit: 1.0 × r × m g.
    let tau = roll::ROLLING_RESISTANCE * 0.015 * 0.06 * 9.81;
    w.roll.torques.set_last(vec![(body, tau)]);
    let axis = w.physics.bodies[body].rotation() * Vec3::Z;
    let mut late = 0.0f32;
    for step in 0..600 {
        w.step().expect("steps");
        if step >= 400 {
            late = late.max(w.physics.bodies[body].angvel().dot(axis).abs());
        }
    }
    assert!(
        late < 0.05,
        "the tube still spins at {late} rad/s after 0.4 s"
    );
}

/// A contact being pushed apart does not make a tube's rolling torque
/// follow it: the torque stays within what 20 times the tube's weight
/// allows. When it followed the contacts, two tubes lying across each other
/// in the drop-off heap fed each other through 500–900 N impulses until one
/// spun at 580 rad/s and the simulator stopped (random scene 100 run 0).
#[test]
fn a_contact_spike_does_not_raise_a_tubes_rolling_torque_past_its_load() {
    let (mut w, b, t) = tube_on_a_box();
    // The box knocked up into the tube: one step of a hard contact.
    w.physics.bodies[b].set_linvel(Vector::new(0.0, 0.0, 3.0), true);
    w.step().expect("steps");
    let axis = w.physics.bodies[t].rotation() * Vec3::Z;
    w.physics.bodies[t].set_angvel(axis * 300.0, true);
    w.roll.apply(&mut w.physics, &w.objects, DT);
    let tau = w.roll.torques.last(t).expect("the tube was resisted");
    let cap = roll::MAX_LOAD * 0.015 * 0.06 * 9.81;
    assert!(
        tau.abs() <= cap * 1.0001,
        "a torque of {tau} N·m, more than the {cap} N·m its load allows"
    );
    // The cap binds: a 300 rad/s spin asks for more than it.
    assert!(tau.abs() > 0.99 * cap, "only {tau} N·m against 300 rad/s");
}

#[test]
fn the_largest_flat_object_usually_supports_another() {
    // What a grasp-quality-only policy is drawn to (the widest flat top) should
    // often be a support: that is what makes the scenes test hierarchy.
    let cat = default_catalogue();
    let (mut scenes, mut supporting) = (0, 0);
    for seed in 0..20 {
        let scene = generate(Family::Orderly, seed, &cat, (3, 6)).unwrap();
        let mut w = World::new(&scene).unwrap();
        let gt = w.ground_truth();
        let widest = (0..scene.objects.len())
            .max_by(|&a, &b| {
                let area = |i: usize| {
                    let h = scene.objects[i].spec.half_extents;
                    h.x * h.y
                };
                area(a).total_cmp(&area(b))
            })
            .unwrap();
        scenes += 1;
        if gt.supports_any(widest) {
            supporting += 1;
        }
    }
    assert!(
        supporting * 2 >= scenes,
        "{supporting}/{scenes} widest objects support another"
    );
}

#[test]
fn a_scene_text_that_is_not_a_scene_is_refused_with_its_name() {
    let Err(e) = World::from_toml("objects = 3", "typo.toml") else {
        panic!("a scene of no objects was accepted");
    };
    assert!(matches!(e, SimError::SceneFormat { .. }), "{e}");
    assert!(e.to_string().contains("typo.toml"), "{e}");
}

#[test]
fn hand_placed_objects_inside_one_another_are_refused_and_touching_ones_accepted() {
    let scene = |z: f32| {
        format!(
            "[[objects]]\nname = \"a\"\nshape = \"box\"\nhalf_extents = [0.03, 0.03, 0.02]\nposition = [0.5, 0.0, 0.031]\n\
             [[objects]]\nname = \"b\"\nshape = \"box\"\nhalf_extents = [0.03, 0.03, 0.02]\nposition = [0.51, 0.0, {z}]\n"
        )
    };
    // 1 cm deep inside the first box.
    let Err(e) = World::from_toml(&scene(0.061), "overlap.toml") else {
        panic!("overlapping objects were accepted");
    };
    let msg = e.to_string();
    assert!(msg.contains("objects 0 (a) and 1 (b) overlap by"), "{msg}");
    assert!(msg.contains("move them apart"), "{msg}");
    // Resting on it (0.5 mm apart): a stack, accepted.
    assert!(World::from_toml(&scene(0.0715), "stack.toml").is_ok());
}

/// Whether an instance of catalogue family `name` (its smallest size),
/// lying on the bin floor, breaks when dropped from `height` (m) above it.
fn breaks_when_dropped(name: &str, height: f32) -> bool {
    let f = default_catalogue()
        .into_iter()
        .find(|f| f.name == name)
        .unwrap();
    let h = Vec3::from_array(f.half_min);
    let spec = ObjectSpec {
        family: f.name.clone(),
        shape: f.shape,
        half_extents: h,
        mass: f.density * crate::scene::volume(f.shape, h),
        friction: f.friction,
        colour: [0.5; 3],
        texture: crate::scene::Texture::Plain,
        fragile: f.fragile,
        max_impact_speed: f.max_impact_speed,
    };
    // Lying: its axis along x, resting on the floor.
    let scene = Scene {
        family: "explicit".into(),
        seed: 0,
        objects: vec![crate::scene::PlacedObject {
            position: Vec3::new(0.5, 0.0, BIN.centre.z + h.x + 0.001),
            rotation: glam::Quat::from_rotation_y(core::f32::consts::FRAC_PI_2),
            spec,
        }],
        settle: false,
        cell: duqim_shared::workcell::Workcell::STANDARD,
    };
    let mut world = World::new(&scene).unwrap();
    let body = world.objects[0].body;
    let rb = &mut world.physics.bodies[body];
    let mut pose = *rb.position();
    pose.translation.z += height;
    rb.set_position(pose, true);
    world.settle(2.0).unwrap();
    world.ground_truth().broken_events > 0
}

#[test]
fn a_drop_from_the_carry_height_breaks_a_glass_bottle_and_nothing_else() {
    // The carry passes CARRY_ABOVE_WALLS over the drop-off rim: an object let go
    // there falls that and the wall height to the box floor.
    let carry = DROP_OFF.wall_height + duqim_shared::workcell::CARRY_ABOVE_WALLS as f32;
    assert!(
        breaks_when_dropped("bottle", carry),
        "a bottle from {carry} m"
    );
    // The set-down leaves an object at most 1.2 cm above what is under it.
    assert!(!breaks_when_dropped("bottle", 0.012), "a bottle set down");
    assert!(!breaks_when_dropped("bottle", 0.05), "a bottle from 5 cm");
    // A paste tube dents; a can or a box survives the carry height too.
    for name in ["tube", "can", "box"] {
        assert!(!breaks_when_dropped(name, carry), "a {name} from {carry} m");
    }
}

/// A lying tube or cylinder given `speed` (m/s) across its axis on the
/// table, and how far it travels in 2 s (m).
fn roll_distance(shape: &str, speed: f32) -> f32 {
    let mut w = lying_on_the_table(shape);
    let start = w.object_position(0).expect("placed");
    let body = w.objects[0].body;
    // Rolling without sliding along y: v = ω × r, ω about the axis (x).
    let rb = &mut w.physics.bodies[body];
    rb.set_linvel(Vector::new(0.0, speed, 0.0), true);
    rb.set_angvel(Vector::new(-speed / 0.015, 0.0, 0.0), true);
    for _ in 0..2000 {
        w.step().expect("steps");
    }
    let end = w.object_position(0).expect("still there");
    (end - start).truncate().length()
}

/// A 60 g `shape` (tube or cylinder) of radius 1.5 cm and length 12 cm,
/// lying along x on the table.
fn lying_on_the_table(shape: &str) -> World {
    let text = format!(
        "[[objects]]\nshape = \"{shape}\"\nhalf_extents = [0.015, 0.015, 0.06]\nposition = [0.5, 0.0, 0.026]\nrpy = [0.0, 1.5707963, 0.0]\nmass = 0.06\n"
    );
    World::from_toml(&text, "a lying object").expect("a lying object")
}

#[test]
fn a_hand_opening_outside_the_stroke_is_refused_and_a_given_one_is_kept() {
    let q = duqim_shared::panda::READY;
    for bad in [-0.001, 0.081, f64::NAN, f64::INFINITY] {
        let mut world = stack_world();
        let err = world
            .add_arm_opened(&PandaModel::default(), &q, bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains("give 0 to 0.08 m"), "{bad}: {err}");
    }
    for opening in [0.0, 0.03] {
        let mut world = stack_world();
        world
            .add_arm_opened(&PandaModel::default(), &q, opening)
            .unwrap();
        let [a, b] = world.finger_openings().unwrap();
        assert!(
            (f64::from(a + b) - opening).abs() < 1e-4,
            "{opening}: fingers at {a} and {b}"
        );
    }
}
