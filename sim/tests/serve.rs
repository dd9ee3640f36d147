//! The simulator as a process: a test controller drives it over iceoryx2.

use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use duqim_shared::msg::*;
use duqim_shared::panda::{self, JOINTS, PandaModel, READY};
use duqim_shared::services::{self, Ipc};
use duqim_testkit::Running;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// The processes share 2 cores: never run two simulators at once.
static SERIAL: Mutex<()> = Mutex::new(());

struct Sim(Running);

impl Sim {
    fn start(prefix: &str, extra: &[&str]) -> Self {
        Self::start_logging_to(prefix, extra, Stdio::inherit())
    }

    fn start_logging_to(prefix: &str, extra: &[&str], stderr: Stdio) -> Self {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_duqim-sim"));
        cmd.args(["run", "--prefix", prefix])
            .args(extra)
            .stderr(stderr);
        Self(Running::spawn(&mut cmd, "duqim-sim"))
    }

    /// SIGTERM, then the exit status within the grace time.
    fn stop(self) -> std::process::ExitStatus {
        self.0.stop()
    }
}

/// Valid depth on more than half the frame: the camera sees the bin.
fn assert_sees_the_bin(layout: &duqim_shared::msg::FrameLayout, payload: &[u8]) {
    let valid_depth = (0..layout.height)
        .flat_map(|v| (0..layout.width).map(move |u| (u, v)))
        .filter(|&(u, v)| layout.depth_at(payload, u, v).is_some_and(|d| d > 0.1))
        .count();
    assert!(
        valid_depth > layout.width * layout.height / 2,
        "the camera sees the bin"
    );
}

struct Controller {
    _node: Node<Ipc>,
    state: Subscriber<Ipc, JointState, ()>,
    torque: Publisher<Ipc, TorqueCommand, ()>,
    request: Publisher<Ipc, CameraRequest, ()>,
    camera: Subscriber<Ipc, [u8], CameraFrameHeader>,
    truth: Subscriber<Ipc, GroundTruth, ()>,
    model: PandaModel,
}

impl Controller {
    fn new(prefix: &str) -> Self {
        let node = services::process_node("test-controller", prefix).unwrap();
        Self {
            state: services::subscriber(&node, prefix, &services::PANDA_STATE).unwrap(),
            torque: services::publisher(&node, prefix, &services::TORQUE_COMMAND).unwrap(),
            request: services::publisher(&node, prefix, &services::CAMERA_REQUEST).unwrap(),
            camera: services::slice_subscriber(&node, prefix, &services::CAMERA_FRAME).unwrap(),
            truth: services::subscriber(&node, prefix, &services::GROUND_TRUTH).unwrap(),
            _node: node,
            model: PandaModel::default(),
        }
    }

    /// The next state, waiting up to `timeout`.
    fn next_state(&self, timeout: Duration) -> Option<JointState> {
        let t = Instant::now();
        loop {
            if let Some(s) = self.state.receive().unwrap() {
                return Some(*s.payload());
            }
            if t.elapsed() > timeout {
                return None;
            }
            std::hint::spin_loop();
        }
    }

    fn answer(&self, s: &JointState) {
        let cmd = TorqueCommand {
            seq: s.seq,
            state_seq: s.seq,
            stamp_ns: 0,
            tau: self.model.gravity(&s.q),
        };
        self.torque.send_copy(cmd).unwrap();
    }
}

#[test]
fn lockstep_serves_states_frames_and_truth_and_stops_cleanly() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("it-{}-lockstep/", std::process::id());
    let sim = Sim::start(
        &prefix,
        &["--family", "orderly", "--seed", "1", "--camera-period", "0"],
    );
    let ctl = Controller::new(&prefix);
    let first = ctl
        .next_state(Duration::from_secs(20))
        .expect("a first state");
    let mut expected = first.seq;
    let mut last = first;
    ctl.answer(&first);
    for _ in 0..2000 {
        let s = ctl
            .next_state(Duration::from_secs(5))
            .expect("lockstep keeps going");
        expected += 1;
        assert_eq!(s.seq, expected, "one state per tick, none skipped");
        assert!(s.validate().is_ok());
        ctl.answer(&s);
        last = s;
    }
    let drift = (0..JOINTS)
        .map(|i| (last.q[i] - READY[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        drift < 1e-3,
        "gravity compensation over IPC drifted {drift} rad"
    );
    assert_eq!(last.robot_mode, RobotMode::Move.code());

    // A frame on request.
    ctl.request.send_copy(CameraRequest { seq: 1 }).unwrap();
    let frame = loop {
        let s = ctl
            .next_state(Duration::from_secs(5))
            .expect("states while rendering");
        ctl.answer(&s);
        if let Some(f) = ctl.camera.receive().unwrap() {
            break f;
        }
    };
    let header = *frame.user_header();
    let layout = header
        .validate(frame.payload().len())
        .expect("a well-formed frame");
    assert_eq!((header.width, header.height), (320, 240));
    let expected_pose = panda::camera_pose(&last.q);
    assert!(
        (header.camera_pose.to_affine().translation - expected_pose.translation).length() < 0.01
    );
    assert_sees_the_bin(&layout, frame.payload());
    drop(frame);

    // Ground truth, for the scorer.
    let mut truth = None;
    while let Some(t) = ctl.truth.receive().unwrap() {
        truth = Some(*t.payload());
    }
    let truth = truth.expect("ground truth published");
    assert!(truth.n_objects >= 3 && truth.validate().is_ok());

    drop(ctl);
    let status = sim.stop();
    assert!(status.success(), "clean exit on SIGTERM: {status:?}");
    // Only this run's files count: another iceoryx2 user may share the machine.
    let left = services::leftovers(&prefix);
    assert!(left.is_empty(), "stale iceoryx2 files: {left:?}");
}

#[test]
fn a_killed_simulator_leaves_files_that_the_peer_who_notices_removes() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("it-{}-killed/", std::process::id());
    let mut sim = Sim::start(
        &prefix,
        &["--family", "orderly", "--seed", "1", "--camera-period", "0"],
    );
    let ctl = Controller::new(&prefix);
    let s = ctl
        .next_state(Duration::from_secs(20))
        .expect("a first state");
    ctl.answer(&s);
    sim.0.0.kill().unwrap(); // SIGKILL: no chance to clean up
    sim.0.0.wait().unwrap();
    // (The test's own node stays open: iceoryx2 also cleans dead nodes up
    // when a node is dropped, which would hide what is checked here.)
    let left = services::leftovers(&prefix);
    let sim_node = |left: &[std::path::PathBuf]| {
        left.iter().any(|f| {
            f.ends_with("iox2_node.details")
                && std::fs::read_to_string(f).is_ok_and(|d| d.contains("duqim-sim@"))
        })
    };
    assert!(
        sim_node(&left)
            && left
                .iter()
                .any(|f| f.to_string_lossy().contains("/services/")),
        "a killed process leaves its node and services behind: {left:?}"
    );
    // A peer asks the registry (as the controller, planner and simulator do
    // when a wait drags on): the simulator is dead, and its files go.
    let seen = services::peers(&prefix, &["duqim-sim"]).unwrap();
    assert_eq!(seen, vec![services::Peer::Dead]);
    let left = services::leftovers(&prefix);
    assert!(!sim_node(&left), "the dead node is still there: {left:?}");
    assert_eq!(
        services::peers(&prefix, &["duqim-sim"]).unwrap(),
        vec![services::Peer::Absent]
    );
    drop(ctl);
    let left = services::leftovers(&prefix);
    assert!(left.is_empty(), "stale after the test's node: {left:?}");
}

#[test]
fn realtime_brakes_when_commands_stop_and_moves_again_when_they_return() {
    // Behaviour only, counted in the simulator's ticks: how closely it keeps
    // 1 kHz on this machine is the latency tools' figure (README), not a test's.
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("it-{}-realtime/", std::process::id());
    let log = std::env::temp_dir().join(format!("duqim-sim-reflex-{}.log", std::process::id()));
    let sim = Sim::start_logging_to(
        &prefix,
        &["--realtime", "--family", "random", "--seed", "2"],
        std::fs::File::create(&log).unwrap().into(),
    );
    let ctl = Controller::new(&prefix);
    // Answer every state seen until the robot reports Move (answered in time).
    let answer_until_moving = |what: &str| -> JointState {
        let t = Instant::now();
        loop {
            let s = ctl
                .next_state(Duration::from_secs(20))
                .expect("states keep coming");
            ctl.answer(&s);
            if s.robot_mode == RobotMode::Move.code() {
                return s;
            }
            assert!(t.elapsed() < Duration::from_secs(20), "{what}: never Move");
        }
    };
    let first = answer_until_moving("at the start");
    let t = Instant::now();
    let mut last = first;
    while t.elapsed() < Duration::from_millis(300) {
        if let Some(s) = ctl.next_state(Duration::from_millis(100)) {
            ctl.answer(&s);
            last = s;
        }
    }
    assert!(last.seq > first.seq, "the clock runs in realtime");
    // Stop answering: more than max_missed (20) ticks later the robot brakes.
    // Counted by state sequence numbers: this test may not see every state.
    let mut reflex_at = None;
    for _ in 0..2000 {
        let s = ctl
            .next_state(Duration::from_millis(100))
            .expect("states keep coming");
        if s.robot_mode == RobotMode::Reflex.code() {
            reflex_at = Some(s.seq);
            break;
        }
    }
    let at = reflex_at.expect("the robot brakes without commands");
    // After max_missed (20) ticks without an on-time command: counted from the
    // last answer that came in time, which may be before `last` when this
    // test was descheduled, so only "after the last answer, soon" is certain.
    assert!(
        at > last.seq && at < last.seq + 200,
        "braked at {at}, last answered {}",
        last.seq
    );
    // Commands again: the robot leaves the reflex and follows them.
    let back = answer_until_moving("after the reflex");
    let status = sim.stop();
    let text = std::fs::read_to_string(&log).unwrap();
    let _ = std::fs::remove_file(&log);
    assert!(status.success(), "{status:?}: {text}");
    // The simulator said so as it happened, with the tick: the reflex began
    // before the first braking state this test saw, and ended before the
    // first state that moved again.
    let tick_after = |what: &str| -> u64 {
        let line = text
            .lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no '{what}' in the simulator's log: {text}"));
        let rest = line.split(what).nth(1).unwrap();
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().unwrap()
    };
    let began = tick_after("no torque command for 21 ticks in a row at tick ");
    let ended = tick_after("commands back at tick ");
    // Not necessarily after `last`: when this test was descheduled its last
    // answers came late, and the simulator counts from the last on-time one
    // (a loaded host failed `began > last.seq`).
    assert!(
        began < at && at - began < 200,
        "reflex logged at {began}, seen at {at} (last answered {})",
        last.seq
    );
    assert!(
        ended >= at && ended < back.seq,
        "reflex over at {ended}, moving at {}",
        back.seq
    );
}

#[test]
fn realtime_frames_render_on_the_camera_thread_and_their_truth_follows() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("it-{}-rtframe/", std::process::id());
    let sim = Sim::start(
        &prefix,
        &[
            "--realtime",
            "--family",
            "orderly",
            "--seed",
            "1",
            "--camera-period",
            "0",
        ],
    );
    let ctl = Controller::new(&prefix);
    let first = ctl
        .next_state(Duration::from_secs(20))
        .expect("a first state");
    ctl.answer(&first);
    ctl.request.send_copy(CameraRequest { seq: 1 }).unwrap();
    let t = Instant::now();
    let mut last = first;
    let frame = loop {
        if let Some(s) = ctl.next_state(Duration::from_millis(100)) {
            ctl.answer(&s);
            last = s;
        }
        if let Some(f) = ctl.camera.receive().unwrap() {
            break f;
        }
        assert!(t.elapsed() < Duration::from_secs(20), "no frame in 20 s");
    };
    let header = *frame.user_header();
    let layout = header
        .validate(frame.payload().len())
        .expect("a well-formed frame");
    assert_sees_the_bin(&layout, frame.payload());
    drop(frame);
    // The clock ran on while the frame rendered, and the frame's ground
    // truth (its visible fractions) comes after it, stamped with its number.
    let t = Instant::now();
    let truth = loop {
        if let Some(s) = ctl.next_state(Duration::from_millis(100)) {
            ctl.answer(&s);
        }
        if let Some(t) = ctl.truth.receive().unwrap()
            && t.payload().frame_seq == header.seq
        {
            break *t.payload();
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "no truth for frame {}",
            header.seq
        );
    };
    assert!(last.seq > first.seq, "the clock ran on");
    assert!(
        truth.objects[..truth.n_objects as usize]
            .iter()
            .any(|o| o.visible_fraction > 0.0),
        "the frame's visible fractions: {truth:?}"
    );
    drop(ctl);
    let status = sim.stop();
    assert!(status.success(), "{status:?}");
    let left = services::leftovers(&prefix);
    assert!(
        left.is_empty(),
        "stale iceoryx2 files (the camera thread's node too): {left:?}"
    );
}

#[test]
fn a_malformed_scene_file_is_refused_with_exit_code_2() {
    let dir = std::env::temp_dir().join(format!("duqim-sim-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, "family = \"orderly\"\nsede = 3\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_duqim-sim"))
        .args(["run", "--scene", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("sede"), "{err}");
}

#[test]
fn with_the_planner_clock_it_runs_only_granted_ticks_and_holds_for_a_frame() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("it-{}-held/", std::process::id());
    let sim = Sim::start(
        &prefix,
        &[
            "--family",
            "orderly",
            "--seed",
            "1",
            "--camera-period",
            "0",
            "--planner-clock",
        ],
    );
    let ctl = Controller::new(&prefix);
    let node = services::node("test-planner").unwrap();
    let grant: Publisher<Ipc, ClockGrant, ()> =
        services::publisher(&node, &prefix, &services::CLOCK_GRANT).unwrap();
    let held: Subscriber<Ipc, ClockHeld, ()> =
        services::subscriber(&node, &prefix, &services::CLOCK_HELD).unwrap();
    let wait_held = |at: u64| {
        let t = Instant::now();
        loop {
            if let Some(h) = held.receive().unwrap()
                && h.next_seq == at
            {
                return;
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "the simulator never said it holds before state {at}"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    // Nothing granted: it holds before the first state, and publishes none.
    wait_held(0);
    assert!(ctl.next_state(Duration::from_millis(300)).is_none());
    // Granted 25: exactly states 0..25, each answered, then it holds.
    grant.send_copy(ClockGrant { until_seq: 25 }).unwrap();
    for want in 0..25 {
        let s = ctl
            .next_state(Duration::from_secs(20))
            .expect("a granted state");
        assert_eq!(s.seq, want);
        ctl.answer(&s);
    }
    wait_held(25);
    assert!(
        ctl.next_state(Duration::from_millis(300)).is_none(),
        "a state beyond the grant"
    );
    // A frame asked for while it holds is taken in the next granted tick,
    // and nothing runs on while it is looked at.
    ctl.request.send_copy(CameraRequest { seq: 1 }).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        ctl.camera.receive().unwrap().is_none(),
        "rendered while held"
    );
    grant.send_copy(ClockGrant { until_seq: 26 }).unwrap();
    let s = ctl.next_state(Duration::from_secs(20)).expect("state 25");
    assert_eq!(s.seq, 25);
    ctl.answer(&s);
    wait_held(26);
    let frame = ctl.camera.receive().unwrap().expect("the frame of tick 25");
    assert_eq!(frame.user_header().joint_state_seq, 26);
    assert!(ctl.next_state(Duration::from_millis(300)).is_none());
    // A signal ends a held simulator cleanly.
    assert!(sim.stop().success());
}
