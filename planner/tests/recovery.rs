//! A guard abort and the recovery after it, with the simulator and the
//! controller as processes in lockstep: the arm is driven into the bin floor,
//! the controller's tracking guard stops it, and `skills::recover` brings it
//! back to the observation pose, as the episode loop does after any aborted
//! grasp, push or view. And a peer killed under the planner: named within
//! seconds, not at the reply timeout.

use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use duqim_planner::PlannerError;
use duqim_planner::robot::Robot;
use duqim_planner::skills::recover;
use duqim_planner::workcell::{Poses, Workcell, solve_tcp, top_down};
use duqim_testkit::Running;
use glam::DVec3;

/// One pair of processes at a time: in lockstep, simulated time runs while the
/// planner is descheduled, and two pairs on two cores starve each other.
static SERIAL: Mutex<()> = Mutex::new(());

fn start(name: &str, args: &[&str], prefix: &str, log: &std::path::Path) -> Running {
    let mut cmd = Command::new(duqim_testkit::binary(name));
    cmd.args(args)
        .args(["--prefix", prefix])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap());
    let p = Running::spawn(&mut cmd, name);
    let t = Instant::now();
    while !std::fs::read_to_string(log)
        .unwrap_or_default()
        .contains("ready")
    {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "{name} never became ready: {}",
            std::fs::read_to_string(log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    p
}

/// duqim-sim serving `scene` (no camera) and duqim-controller on it in
/// lockstep, under `prefix`, logging into `dir`; both stop when dropped.
fn sim_and_controller(
    scene: &std::path::Path,
    prefix: &str,
    dir: &std::path::Path,
) -> [Running; 2] {
    let sim = start(
        "duqim-sim",
        &[
            "run",
            "--scene",
            scene.to_str().unwrap(),
            "--camera-period",
            "0",
        ],
        prefix,
        &dir.join("sim.log"),
    );
    let controller = start(
        "duqim-controller",
        &["run", "--robot", "sim", "--lockstep"],
        prefix,
        &dir.join("controller.log"),
    );
    // Dropped in order: the controller stops before the simulator it drives.
    [controller, sim]
}

#[test]
fn after_a_tracking_abort_against_the_bin_floor_the_arm_returns_to_observe() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("test-recovery-{}/", std::process::id());
    let dir = std::env::temp_dir().join(format!("duqim-recovery-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // One box in a corner: nothing but the floor under the fingers at the centre.
    let scene = dir.join("corner.toml");
    std::fs::write(
        &scene,
        "[[objects]]\nshape = \"box\"\nhalf_extents = [0.02, 0.02, 0.02]\nposition = [0.62, 0.17, 0.031]\n",
    )
    .unwrap();
    let _processes = sim_and_controller(&scene, &prefix, &dir);
    let mut robot = Robot::open(&prefix).unwrap();
    robot.timeout = Duration::from_secs(60);
    let cell = Workcell::default();
    let poses = Poses::new(&cell).unwrap();
    robot.move_to(&poses.observe, 0.6).unwrap();
    // The TCP 12 cm below the floor: the fingertips meet the floor long before.
    let below = cell.bin.centre + DVec3::new(0.0, 0.0, -0.12);
    let q = solve_tcp(&top_down(below, DVec3::Y), &poses.observe).unwrap();
    let err = robot
        .move_to(&q, 0.3)
        .expect_err("the floor stops the arm and the guard aborts the motion");
    let PlannerError::Motion {
        reason, contact, ..
    } = &err
    else {
        panic!("expected an aborted motion, got {err}");
    };
    assert!(reason.to_lowercase().contains("tracking"), "{reason}");
    assert!(*contact, "a tracking abort is a contact: {err}");
    // Counted for the episode file: one tracking abort, nothing else.
    let guards = robot.guards().unwrap();
    assert_eq!(guards.tracking_error, 1, "{guards:?}");
    assert_eq!(
        (
            guards.watchdog,
            guards.limit_guard,
            guards.other,
            guards.reflexes
        ),
        (0, 0, 0, 0),
        "{guards:?}"
    );
    let stopped = robot.state().unwrap().q;
    let tcp_z = duqim_shared::panda::tcp_pose(&stopped).translation.z;
    assert!(
        tcp_z > below.z + 0.05,
        "the arm stopped at the floor, TCP z {tcp_z:.3}"
    );
    recover(&mut robot, &poses, 0.6, &err).expect("recovery reaches the observation pose");
    let q = robot.state().unwrap().q;
    let off = q
        .iter()
        .zip(&poses.observe)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(off < 0.01, "{off:.4} rad from the observation pose: {q:?}");
    let log = std::fs::read_to_string(dir.join("controller.log")).unwrap();
    assert!(
        log.contains("guard"),
        "the controller logs the guard: {log}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_controller_is_named_within_seconds_not_at_the_timeout() {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("test-peer-{}/", std::process::id());
    let dir = std::env::temp_dir().join(format!("duqim-peer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let _sim = start(
        "duqim-sim",
        &duqim_testkit::SIM_TEST_SCENE,
        &prefix,
        &dir.join("sim.log"),
    );
    let mut controller = start(
        "duqim-controller",
        &["run", "--robot", "sim", "--lockstep"],
        &prefix,
        &dir.join("controller.log"),
    );
    let mut robot = Robot::open(&prefix).unwrap();
    robot.timeout = Duration::from_secs(60);
    let poses = Poses::new(&Workcell::default()).unwrap();
    robot.move_to(&poses.observe, 0.6).unwrap();
    let _ = controller.0.kill(); // SIGKILL: it has no chance to say goodbye
    let _ = controller.0.wait();
    let t = Instant::now();
    let err = robot
        .move_to(&poses.drop, 0.6)
        .expect_err("no controller answers");
    assert!(
        matches!(
            err,
            PlannerError::PeerGone {
                process: "duqim-controller",
                how: "died"
            }
        ),
        "{err}"
    );
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "named after {:?}",
        t.elapsed()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Where object 0 is now, from the simulator's ground truth.
fn object_position(
    truth: &iceoryx2::port::subscriber::Subscriber<
        duqim_shared::services::Ipc,
        duqim_shared::msg::GroundTruth,
        (),
    >,
) -> DVec3 {
    let t = Instant::now();
    let mut latest = None;
    while latest.is_none() || t.elapsed() < Duration::from_millis(200) {
        while let Some(s) = truth.receive().unwrap() {
            latest = Some(DVec3::from_array(s.payload().objects[0].pose.position));
        }
        assert!(t.elapsed() < Duration::from_secs(10), "no ground truth");
        std::thread::sleep(Duration::from_millis(5));
    }
    latest.unwrap()
}

#[test]
fn a_push_beside_a_wall_keeps_the_pads_off_the_wall_and_slides_the_tube_away() {
    use duqim_planner::skills::execute_push;
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("test-push-{}/", std::process::id());
    let dir = std::env::temp_dir().join(format!("duqim-push-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A paste tube (a capsule 26 mm across) lying along the bin's -x wall, 7 mm
    // from it: no pad fits between, so it has no grasp and is pushed.
    let cell = Workcell::default();
    let x = cell.bin.centre.x - cell.bin.half_inner[0] + 0.02;
    let scene = dir.join("tube.toml");
    std::fs::write(
        &scene,
        format!(
            "[[objects]]\nshape = \"tube\"\nhalf_extents = [0.013, 0.013, 0.06]\nposition = [{x}, 0.0, 0.024]\nrpy = [1.5708, 0.0, 0.0]\n"
        ),
    )
    .unwrap();
    let _processes = sim_and_controller(&scene, &prefix, &dir);
    let node = duqim_shared::services::node("duqim-push-test").unwrap();
    let truth =
        duqim_shared::services::subscriber(&node, &prefix, &duqim_shared::services::GROUND_TRUTH)
            .unwrap();
    let mut robot = Robot::open(&prefix).unwrap();
    robot.timeout = Duration::from_secs(60);
    let poses = Poses::new(&cell).unwrap();
    robot.move_to(&poses.observe, 0.6).unwrap();
    let before = object_position(&truth);
    // Its top, as perception reports an object's position.
    let top = before + DVec3::new(0.0, 0.0, 0.013);
    let skipped = execute_push(&mut robot, &cell, &poses, top, DVec3::X, 0.6)
        .expect("the push runs to the end, not aborted on the wall");
    assert_eq!(skipped, None);
    let after = object_position(&truth);
    assert!(
        after.x - before.x > 0.02,
        "the tube moved {:.3} m from the wall",
        after.x - before.x
    );
    let _ = std::fs::remove_dir_all(&dir);
}
