//! Signals: a stopped and continued perception process carries on (SIGCONT
//! interrupts its sleep, which is not a request to stop); SIGTERM ends it
//! cleanly with exit code 0.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on the child this test started.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0);
}

#[test]
fn sigstop_then_sigcont_does_not_end_perception_and_sigterm_does() {
    let prefix = format!("test-signals-{}/", std::process::id());
    let mut child = Command::new(env!("CARGO_BIN_EXE_duqim-perception"))
        .args([
            "run",
            "--backend",
            "oracle",
            "--grasps",
            "analytic",
            "--prefix",
            &prefix,
        ])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("duqim-perception starts");
    let pid = child.id();
    // Ready once its ports are open (it waits for frames from then on).
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let t = Instant::now();
    while !line.contains("ready") {
        line.clear();
        assert!(
            err.read_line(&mut line).unwrap() > 0,
            "perception ended before it was ready"
        );
        assert!(t.elapsed() < Duration::from_secs(30), "not ready in 30 s");
    }
    // Drain the rest of its log so it never blocks on a full pipe.
    let log = std::thread::spawn(move || {
        let mut rest = String::new();
        while err.read_line(&mut rest).unwrap_or(0) > 0 {}
        rest
    });
    for _ in 0..8 {
        signal(pid, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(50));
        signal(pid, libc::SIGCONT);
        std::thread::sleep(Duration::from_millis(50));
        assert!(
            child.try_wait().unwrap().is_none(),
            "perception ended after SIGSTOP/SIGCONT"
        );
    }
    signal(pid, libc::SIGTERM);
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("perception still running 10 s after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let log = log.join().unwrap();
    assert_eq!(status.code(), Some(0), "{log}");
}
