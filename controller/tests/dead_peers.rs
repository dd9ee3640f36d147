//! Dead peers are noticed. The controller watches the simulator (its state
//! source) and the planner (its command source) through pidfds: a killed
//! simulator ends the controller with code 3 naming it, a killed planner
//! stops the motion under way and the arm holds. The lockstep simulator
//! reports a dead controller and exits with code 3 instead of waiting for
//! ever. And a realtime controller, which sleeps between states, still
//! brakes when a frozen simulator starves it of them.

use std::process::Command;
use std::time::{Duration, Instant};

use duqim_shared::msg::{MotionKind, MotionRequest, MotionState, MotionStatus};
use duqim_shared::panda::READY;
use duqim_shared::services;
use duqim_testkit::{Logged, binary};

fn start(bin: &std::path::Path, args: &[&str]) -> Logged {
    Logged::spawn(Command::new(bin).args(args), &bin.display().to_string())
}

/// `duqim-sim run` of orderly scene 1 under `prefix` (`extra`: its clock),
/// once it is ready.
fn sim(prefix: &str, extra: &[&str]) -> Logged {
    let mut args = duqim_testkit::SIM_TEST_SCENE.to_vec();
    args.extend(["--prefix", prefix]);
    args.extend_from_slice(extra);
    let mut sim = start(&binary("duqim-sim"), &args);
    sim.wait_for("ready", Duration::from_secs(60));
    sim
}

fn controller(prefix: &str) -> Logged {
    start(
        std::path::Path::new(env!("CARGO_BIN_EXE_duqim-controller")),
        &["run", "--robot", "sim", "--lockstep", "--prefix", prefix],
    )
}

/// A long motion (joint 1 by 1 rad at a tenth of the limits) that this test
/// sends as if it were the planner, and its status as the controller reports it.
struct Motion {
    request: MotionRequest,
    requests: iceoryx2::port::publisher::Publisher<services::Ipc, MotionRequest, ()>,
    status: iceoryx2::port::subscriber::Subscriber<services::Ipc, MotionStatus, ()>,
    last: Option<MotionStatus>,
}

impl Motion {
    fn open(node: &iceoryx2::node::Node<services::Ipc>, prefix: &str, id: u64) -> Self {
        let mut target = READY;
        target[0] += 1.0;
        Self {
            request: MotionRequest {
                id,
                kind: MotionKind::JointTarget.code(),
                _pad: 0,
                q_target: target,
                velocity_scale: 0.1,
                acceleration_scale: 0.1,
            },
            requests: services::publisher(node, prefix, &services::MOTION_REQUEST).unwrap(),
            status: services::subscriber(node, prefix, &services::MOTION_STATUS).unwrap(),
            last: None,
        }
    }

    /// Sends the request again: a new one the first time, a heartbeat after.
    fn heartbeat(&self) {
        self.requests.send_copy(self.request).unwrap();
    }

    /// Waits until the motion's status is `want` (heartbeating it meanwhile
    /// when `heartbeat`); the status then.
    fn until(&mut self, want: MotionState, within: Duration, heartbeat: bool) -> MotionStatus {
        let t = Instant::now();
        while t.elapsed() < within {
            if heartbeat {
                self.heartbeat();
            }
            while let Some(s) = self.status.receive().unwrap() {
                self.last = Some(*s.payload());
            }
            if let Some(s) = self.last.filter(|s| s.request_id == self.request.id)
                && s.decode().unwrap().0 == want
            {
                return s;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("no {want:?} in {within:?}; last status {:?}", self.last);
    }
}

#[test]
fn the_controller_brakes_and_stops_with_code_3_naming_the_simulator_that_died() {
    let prefix = format!("test-dead-sim-{}/", std::process::id());
    let mut sim = sim(&prefix, &[]);
    let mut ctl = controller(&prefix);
    let pid = sim.id();
    ctl.wait_for(
        &format!("watching duqim-sim@{prefix} (pid {pid})"),
        Duration::from_secs(30),
    );
    // Let states and commands flow, then kill the simulator hard.
    std::thread::sleep(Duration::from_millis(500));
    assert!(ctl.exited().is_none(), "the controller ended early");
    sim.kill();
    let code = ctl.exit_code(Duration::from_secs(15));
    let log = ctl.log().join("\n");
    assert_eq!(code, Some(3), "{log}");
    assert!(
        log.contains(&format!("peer: duqim-sim (pid {pid}) is gone at monotonic"))
            && log.contains("the state source with it"),
        "{log}"
    );
    assert!(log.contains("the arm was braked"), "{log}");
}

#[test]
fn a_killed_planner_stops_the_motion_under_way_and_the_arm_holds() {
    let prefix = format!("test-dead-planner-{}/", std::process::id());
    let _sim = sim(&prefix, &[]);
    let mut ctl = controller(&prefix);
    ctl.wait_for("ready", Duration::from_secs(30));
    // A process named duqim-planner: the latency tool waits for frames that
    // never come (no perception runs), which is all the watch needs.
    let mut planner = start(
        &binary("duqim-planner"),
        &[
            "latency",
            "--prefix",
            &prefix,
            "--frames",
            "1",
            "--timeout",
            "60",
        ],
    );
    let pid = planner.id();
    ctl.wait_for(
        &format!("watching duqim-planner@{prefix} (pid {pid})"),
        Duration::from_secs(30),
    );

    // This test sends the motion, a long one, and keeps it alive with
    // heartbeats; the controller cannot tell who sent it, only that its
    // command source, the planner, goes.
    let node = services::node(&format!("test-dead-planner-{}", std::process::id())).unwrap();
    let mut motion = Motion::open(&node, &prefix, 41);
    let states = services::subscriber(&node, &prefix, &services::PANDA_STATE).unwrap();
    motion.until(MotionState::Running, Duration::from_secs(20), true);
    // Under way: joint 1 has moved 0.01 rad (at whatever pace this machine
    // gives the lockstep pair).
    let t = Instant::now();
    let mut moved = 0.0;
    while moved < 0.01 {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "joint 1 moved {moved} rad in 20 s"
        );
        motion.heartbeat();
        while let Some(s) = states.receive().unwrap() {
            moved = s.payload().q[0] - READY[0];
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    planner.kill();
    // No more heartbeats from here: only the planner's death can stop it
    // before its heartbeat timeout, and the log says which did.
    let aborted = motion.until(MotionState::Aborted, Duration::from_secs(10), false);
    assert_eq!(
        aborted.decode().unwrap().1,
        duqim_shared::msg::MotionError::Watchdog
    );
    let gone = ctl.wait_for(
        &format!("peer: duqim-planner (pid {pid}) is gone"),
        Duration::from_secs(10),
    );
    assert!(
        gone.contains("the command source with it")
            && gone.contains("the motion under way stopped and the arm held"),
        "{gone}"
    );
    let guard = ctl.wait_for("guard: Watchdog", Duration::from_secs(5));
    assert!(
        guard.contains("request 41") && guard.contains("the command source is gone"),
        "{guard}"
    );
    // The arm comes to rest where it was stopped, and stays there: half a
    // second of simulated time later (however long that takes here).
    let mut newest = None;
    let t = Instant::now();
    let mut from = None;
    loop {
        while let Some(s) = states.receive().unwrap() {
            newest = Some(*s.payload());
        }
        if let Some(s) = newest {
            let first = *from.get_or_insert(s.seq);
            if s.seq >= first + 500 {
                break;
            }
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "the simulator ran {:?} ticks in 60 s",
            newest.map(|s| s.seq)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let s = newest.expect("states still flow");
    let speed = s.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(speed < 0.01, "still moving at {speed} rad/s: {s:?}");
    assert!(
        (s.q[0] - READY[0]) > 0.01 && (s.q[0] - READY[0]) < 0.99,
        "held short of the target: q0 {} from READY",
        s.q[0] - READY[0]
    );
    assert_eq!(ctl.exited(), None, "the controller holds on");
}

#[test]
fn the_lockstep_simulator_reports_a_dead_controller_and_exits_with_code_3() {
    let prefix = format!("test-dead-ctl-{}/", std::process::id());
    let mut sim = sim(&prefix, &[]);
    let mut ctl = controller(&prefix);
    ctl.wait_for("ready", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    ctl.kill();
    let code = sim.exit_code(Duration::from_secs(20));
    let log = sim.log().join("\n");
    assert_eq!(code, Some(3), "{log}");
    assert!(
        log.contains("no torque command from duqim-controller"),
        "{log}"
    );
}

#[test]
fn a_sleeping_realtime_controller_starved_of_states_by_a_frozen_simulator_brakes() {
    let prefix = format!("test-starved-{}/", std::process::id());
    let sim = sim(&prefix, &["--realtime"]);
    // Realtime, and no --spin: it sleeps until each state's event.
    let mut ctl = start(
        std::path::Path::new(env!("CARGO_BIN_EXE_duqim-controller")),
        &["run", "--robot", "sim", "--prefix", &prefix],
    );
    ctl.wait_for("ready", Duration::from_secs(30));
    let node = services::node(&format!("test-starved-{}", std::process::id())).unwrap();
    let mut motion = Motion::open(&node, &prefix, 9);
    motion.until(MotionState::Running, Duration::from_secs(20), true);
    // Frozen for 0.3 s: ten times the states the watchdog waits for.
    sim.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    sim.signal(libc::SIGCONT);
    let aborted = motion.until(MotionState::Aborted, Duration::from_secs(10), true);
    assert_eq!(
        aborted.decode().unwrap().1,
        duqim_shared::msg::MotionError::Watchdog
    );
    let guard = ctl.wait_for("guard: Watchdog", Duration::from_secs(5));
    assert!(
        guard.contains("request 9") && !guard.contains("is gone"),
        "a stale state, not a lost peer: {guard}"
    );
    assert_eq!(ctl.exited(), None, "it holds on");
}
