//! What the workspace's integration tests share: where the repository and
//! this build's binaries are, a fresh folder per test, whether a process
//! still runs, child processes stopped however a test ends, and the one check
//! every binary's refused options go through.
//!
//! A dev-dependency only: no binary links it.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// The four processes of a system; the workspace test run builds them all.
pub const PROCESSES: [&str; 4] = [
    "duqim-sim",
    "duqim-controller",
    "duqim-perception",
    "duqim-planner",
];

/// `duqim-sim`'s arguments for the scene the process tests drive: orderly
/// scene 1, no camera frames (a test that needs them asks for its own). Add
/// `--prefix` and the clock options.
pub const SIM_TEST_SCENE: [&str; 7] = [
    "run",
    "--family",
    "orderly",
    "--seed",
    "1",
    "--camera-period",
    "0",
];

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from(".."), Path::to_path_buf)
}

/// The folder with this build's binaries: the running test's
/// `target/<profile>/deps/..`; each of [`PROCESSES`] must be there.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("a test runs from target/<profile>/deps")
        .to_path_buf();
    for b in PROCESSES {
        assert!(
            dir.join(b).exists(),
            "{} is missing: run `cargo build --workspace` (scripts/test.sh does)",
            dir.join(b).display()
        );
    }
    dir
}

/// This build's binary `name` (beside the running test's `deps/`); a missing
/// one is a clear failure naming the command that builds it, never a skip.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    let b = exe
        .parent()
        .and_then(Path::parent)
        .expect("a test runs from target/<profile>/deps")
        .join(name);
    assert!(
        b.exists(),
        "{} is missing: run `cargo build --workspace` (scripts/test.sh does)",
        b.display()
    );
    b
}

/// How long a child gets to leave after SIGTERM before it is killed.
pub const STOP_GRACE: Duration = Duration::from_secs(10);

/// A test's child process, stopped however the test ends (a failed assert
/// included): SIGTERM first, so that it removes its iceoryx2 resources as it
/// does in service, then [`STOP_GRACE`] to leave, then SIGKILL.
#[derive(Debug)]
pub struct Running(pub Child);

impl Running {
    /// Starts `cmd`; `what` names it if it cannot start.
    pub fn spawn(cmd: &mut Command, what: &str) -> Self {
        Self(cmd.spawn().unwrap_or_else(|e| panic!("start {what}: {e}")))
    }

    /// The child's PID.
    pub fn id(&self) -> u32 {
        self.0.id()
    }

    /// Sends `signal` (e.g. `libc::SIGSTOP`) to the child.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on our own child's PID, which we have not reaped.
        unsafe { libc::kill(self.0.id() as i32, signal) };
    }

    /// Its exit status once it has left by itself, within `within`;
    /// panics if it still runs then.
    pub fn wait_within(&mut self, within: Duration) -> ExitStatus {
        let t = Instant::now();
        loop {
            if let Some(status) = self.0.try_wait().expect("wait for a child") {
                return status;
            }
            assert!(
                t.elapsed() < within,
                "PID {} still runs {within:?} later",
                self.0.id()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// SIGTERM, then its exit status within [`STOP_GRACE`]; panics if it
    /// ignores SIGTERM.
    pub fn stop(mut self) -> ExitStatus {
        self.signal(libc::SIGTERM);
        self.wait_within(STOP_GRACE)
    }

    /// SIGKILL, and reaped: the child dies as a crashed process does,
    /// without its teardown (what the peers of a dead process must survive).
    pub fn kill(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }

    /// Its exit status if it has left, without waiting.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.0.try_wait().expect("wait for a child")
    }
}

/// A [`Running`] child whose standard error is read line by line as it
/// comes (on a thread of its own, so the child never blocks on a full
/// pipe): a test waits for what the child says, and has its whole log to
/// show when an assertion fails.
#[derive(Debug)]
pub struct Logged {
    child: Running,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Logged {
    /// Starts `cmd` with its standard error piped to the test and its
    /// standard output discarded; `what` names it if it cannot start.
    pub fn spawn(cmd: &mut Command, what: &str) -> Self {
        let mut child = Running::spawn(cmd.stdout(Stdio::null()).stderr(Stdio::piped()), what);
        let err = child.0.stderr.take().expect("standard error is piped");
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// The child's PID.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` to the child.
    pub fn signal(&self, signal: i32) {
        self.child.signal(signal);
    }

    /// SIGKILL, and reaped ([`Running::kill`]).
    pub fn kill(&mut self) {
        self.child.kill();
    }

    /// Its exit status if it has left, without waiting.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.exited()
    }

    /// The first line it logged containing `text`, waiting up to `within`
    /// for it; panics with the log so far if none comes (or the child
    /// closes its standard error first).
    pub fn wait_for(&mut self, text: &str, within: Duration) -> String {
        let t = Instant::now();
        loop {
            if let Some(l) = self.seen.iter().find(|l| l.contains(text)) {
                return l.clone();
            }
            let left = within.saturating_sub(t.elapsed());
            match self.lines.recv_timeout(left.max(Duration::from_millis(1))) {
                Ok(l) => self.seen.push(l),
                Err(RecvTimeoutError::Timeout) => {
                    panic!("no '{text}' in {within:?}: {:#?}", self.seen)
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("it closed its log before '{text}': {:#?}", self.seen)
                }
            }
        }
    }

    /// Its exit code once it has left by itself within `within` (panics
    /// with its log if it still runs then), after every line it wrote is in
    /// [`Logged::log`]. `None` if a signal ended it.
    pub fn exit_code(&mut self, within: Duration) -> Option<i32> {
        let t = Instant::now();
        let status = loop {
            if let Some(s) = self.child.exited() {
                break s;
            }
            if t.elapsed() > within {
                panic!("still running {within:?} later: {:#?}", self.log());
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        // The reader ends when the pipe closes; a grandchild holding it open
        // must not hang the test, hence the bound.
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(2) {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(l) => self.seen.push(l),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        status.code()
    }

    /// Every line it logged so far.
    pub fn log(&mut self) -> &[String] {
        self.seen.extend(self.lines.try_iter());
        &self.seen
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_some() {
            return;
        }
        self.signal(libc::SIGTERM);
        let t = Instant::now();
        while self.0.try_wait().ok().flatten().is_none() && t.elapsed() < STOP_GRACE {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// An empty folder under the temporary directory for test `name` of this
/// test process (`<tag>-<name>-<pid>`), emptied if it was left by a
/// process with the same PID.
pub fn out_dir(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("{tag}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// True while process `pid` runs (a zombie does not).
pub fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| s.contains(") Z "))
}

/// Runs `exe args` and checks that it refused them as bad usage: exit code
/// 2, the error logged through `tracing` (a level and a target, not a bare
/// `eprintln!`), no panic, and the message naming `names` (by default the
/// option `args[1]`, without a `=value`). Returns the error output.
pub fn assert_usage_error(exe: &str, args: &[&str], names: Option<&str>) -> String {
    let out = Command::new(exe)
        .args(args)
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(" ERROR ") && err.contains(": "),
        "{args:?}: not logged through tracing: {err}"
    );
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    let option = names.unwrap_or_else(|| {
        let a = args.get(1).copied().unwrap_or("");
        a.split('=').next().unwrap_or(a)
    });
    assert!(
        err.contains(option),
        "{args:?} does not name {option}: {err}"
    );
    err
}
