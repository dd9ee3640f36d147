//! A guard abort and the recovery after it, with the simulator and the
//! controller as processes in lockstep: the arm is driven into the bin floor,
//! the controller's tracking guard stops it, and `skills::recover` brings it
//! back to the observation pose, as the episode loop does after any aborted
//! grasp, push or view. And a peer killed under the planner: named within
//! seconds, not at the reply timeout.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use duqim_planner::PlannerError;
use duqim_planner::robot::Robot;
use duqim_planner::skills::recover;
use duqim_planner::workcell::{Poses, Workcell, solve_tcp, top_down};
use glam::DVec3;

/// One pair of processes at a time: in lockstep, simulated time runs while the
/// planner is descheduled, and two pairs on two cores starve each other.
static SERIAL: Mutex<()> = Mutex::new(());

fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let b = dir.join(name);
    assert!(
        b.exists(),
        "{} is missing: run `cargo build --workspace` (scripts/test.sh does)",
        b.display()
    );
    b
}

/// A child that is stopped (SIGTERM, then waited for) however the test ends.
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let t = Instant::now();
        while self.0.try_wait().ok().flatten().is_none() && t.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start(name: &str, args: &[&str], prefix: &str, log: &std::path::Path) -> Process {
    let child = Command::new(bin(name))
        .args(args)
        .args(["--prefix", prefix])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap();
    let p = Process(child);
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
    let _sim = start(
        "duqim-sim",
        &[
            "run",
            "--scene",
            scene.to_str().unwrap(),
            "--camera-period",
            "0",
        ],
        &prefix,
        &dir.join("sim.log"),
    );
    let _controller = start(
        "duqim-controller",
        &["run", "--robot", "sim", "--lockstep"],
        &prefix,
        &dir.join("controller.log"),
    );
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
    let PlannerError::Motion { reason, .. } = &err else {
        panic!("expected an aborted motion, got {err}");
    };
    assert!(reason.to_lowercase().contains("tracking"), "{reason}");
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
        &[
            "run",
            "--family",
            "orderly",
            "--seed",
            "1",
            "--camera-period",
            "0",
        ],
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
    let _ = Command::new("kill")
        .args(["-KILL", &controller.0.id().to_string()])
        .status();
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
