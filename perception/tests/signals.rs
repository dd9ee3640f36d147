//! Signals: a stopped and continued perception process carries on (SIGCONT
//! interrupts its sleep, which is not a request to stop); SIGTERM ends it
//! cleanly with exit code 0.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use duqim_testkit::Logged;

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on the child this test started.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0);
}

/// `duqim-perception run` (oracle, analytic grasps) under `prefix`, started
/// and waited on until it says it is ready (its ports are open: it waits for
/// frames from then on).
fn ready(prefix: &str) -> Logged {
    let mut perception = Logged::spawn(
        Command::new(env!("CARGO_BIN_EXE_duqim-perception")).args([
            "run",
            "--backend",
            "oracle",
            "--grasps",
            "analytic",
            "--prefix",
            prefix,
        ]),
        "duqim-perception",
    );
    perception.wait_for("ready", Duration::from_secs(30));
    perception
}

#[test]
fn sigstop_then_sigcont_does_not_end_perception_and_sigterm_does() {
    let prefix = format!("test-signals-{}/", std::process::id());
    let mut perception = ready(&prefix);
    let pid = perception.id();
    for _ in 0..8 {
        signal(pid, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(50));
        signal(pid, libc::SIGCONT);
        std::thread::sleep(Duration::from_millis(50));
        assert!(
            perception.exited().is_none(),
            "perception ended after SIGSTOP/SIGCONT"
        );
    }
    signal(pid, libc::SIGTERM);
    let code = perception.exit_code(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{:#?}", perception.log());
}

#[test]
fn a_process_under_a_killed_supervisor_stops_instead_of_running_orphaned() {
    let prefix = format!("test-orphan-{}/", std::process::id());
    let log = std::env::temp_dir().join(format!("duqim-orphan-{}.log", std::process::id()));
    // A supervisor shell as the launcher is: it names itself in
    // DUQIM_PARENT_PID, starts perception, prints its PID and waits.
    let script = format!(
        "export DUQIM_PARENT_PID=$$; {} run --backend oracle --grasps analytic --prefix {prefix} 2>{} & echo $!; wait",
        env!("CARGO_BIN_EXE_duqim-perception"),
        log.display()
    );
    let mut shell = Command::new("bash")
        .args(["-c", &script])
        .stdout(Stdio::piped())
        .spawn()
        .expect("bash starts");
    let mut out = BufReader::new(shell.stdout.take().unwrap());
    let mut pid = String::new();
    out.read_line(&mut pid).unwrap();
    let pid: i32 = pid
        .trim()
        .parse()
        .expect("the shell printed perception's PID");
    let t = Instant::now();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("ready")
    {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "perception not ready in 30 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(shell.id(), libc::SIGKILL);
    let _ = shell.wait();
    let gone = |pid: i32| {
        // SAFETY: kill(2) with signal 0 only checks that the process exists.
        let exists = unsafe { libc::kill(pid, 0) } == 0;
        let zombie =
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| s.contains(") Z "));
        !exists || zombie
    };
    let t = Instant::now();
    while !gone(pid) {
        if t.elapsed() > Duration::from_secs(5) {
            // SAFETY: as above; the test cleans up the process it started.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            panic!("perception still running 5 s after its supervisor was killed");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = std::fs::remove_file(&log);
}

#[test]
fn a_sigterm_pending_beside_a_sigcont_stops_perception() {
    // Stopped, then sent SIGTERM and SIGCONT: both are pending when it runs
    // again. (The race that lost a SIGTERM, iceoryx2 clearing its one-signal
    // slot while it works, cannot be timed from here; scripts/faults.py
    // showed it, and checks every process's teardown.)
    let prefix = format!("test-termcont-{}/", std::process::id());
    let mut perception = ready(&prefix);
    let pid = perception.id();
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(50));
    signal(pid, libc::SIGTERM);
    signal(pid, libc::SIGCONT);
    // Still running 5 s later: the SIGTERM was lost.
    let code = perception.exit_code(Duration::from_secs(5));
    assert_eq!(code, Some(0), "{:#?}", perception.log());
}
