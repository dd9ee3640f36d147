//! A dead simulator is noticed: the controller in lockstep, whose states
//! stop when the simulator is killed, holds, says so and exits with code 3
//! (a peer died) instead of spinning forever.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn binary(name: &str) -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(|d| d.parent()).unwrap().join(name);
    assert!(
        bin.exists(),
        "{} is missing: build the workspace first",
        bin.display()
    );
    bin
}

#[test]
fn the_controller_stops_with_code_3_seconds_after_the_simulator_dies() {
    let prefix = format!("test-dead-sim-{}/", std::process::id());
    let mut sim = Command::new(binary("duqim-sim"))
        .args([
            "run",
            "--family",
            "orderly",
            "--seed",
            "1",
            "--camera-period",
            "0",
            "--prefix",
            &prefix,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start duqim-sim");
    let mut err = BufReader::new(sim.stderr.take().unwrap());
    let mut line = String::new();
    let t = Instant::now();
    while !line.contains("ready") {
        line.clear();
        assert!(
            err.read_line(&mut line).unwrap() > 0,
            "duqim-sim ended before it was ready"
        );
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "duqim-sim not ready in 60 s"
        );
    }
    std::thread::spawn(move || while err.read_line(&mut String::new()).unwrap_or(0) > 0 {});
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_duqim-controller"))
        .args(["run", "--robot", "sim", "--lockstep", "--prefix", &prefix])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start duqim-controller");
    let ctl_err = ctl.stderr.take().unwrap();
    let log = std::thread::spawn(move || {
        let mut all = String::new();
        for l in BufReader::new(ctl_err).lines().map_while(|l| l.ok()) {
            all.push_str(&l);
            all.push('\n');
        }
        all
    });
    // Let states and commands flow, then kill the simulator hard.
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        ctl.try_wait().unwrap().is_none(),
        "the controller ended early"
    );
    sim.kill().unwrap();
    let _ = sim.wait();
    let t = Instant::now();
    let status = loop {
        if let Some(s) = ctl.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(15) {
            let _ = ctl.kill();
            panic!("the controller still runs 15 s after the simulator died");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let log = log.join().unwrap();
    assert_eq!(status.code(), Some(3), "{log}");
    assert!(log.contains("no joint state"), "{log}");
}

#[test]
fn the_lockstep_simulator_reports_a_dead_controller_and_exits_with_code_3() {
    let prefix = format!("test-dead-ctl-{}/", std::process::id());
    let mut sim = Command::new(binary("duqim-sim"))
        .args([
            "run",
            "--family",
            "orderly",
            "--seed",
            "1",
            "--camera-period",
            "0",
            "--prefix",
            &prefix,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start duqim-sim");
    let err = sim.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(|l| l.ok()) {
            let _ = tx.send(l);
        }
    });
    let t = Instant::now();
    while !rx
        .recv_timeout(Duration::from_secs(60))
        .expect("duqim-sim reports ready")
        .contains("ready")
    {
        assert!(t.elapsed() < Duration::from_secs(60));
    }
    let mut ctl = Command::new(env!("CARGO_BIN_EXE_duqim-controller"))
        .args(["run", "--robot", "sim", "--lockstep", "--prefix", &prefix])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start duqim-controller");
    std::thread::sleep(Duration::from_secs(2));
    ctl.kill().unwrap();
    let _ = ctl.wait();
    let t = Instant::now();
    let status = loop {
        if let Some(s) = sim.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(20) {
            let _ = sim.kill();
            panic!("the simulator still waits 20 s after the controller died");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let log: Vec<String> = rx.try_iter().collect();
    assert_eq!(status.code(), Some(3), "{log:?}");
    assert!(
        log.iter()
            .any(|l| l.contains("no torque command from duqim-controller")),
        "{log:?}"
    );
}
