//! What the workspace's integration tests share: where the repository and
//! this build's binaries are, a fresh folder per test, whether a process
//! still runs, and the one check every binary's refused options go through.
//!
//! A dev-dependency only: no binary links it.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The four processes of a system; the workspace test run builds them all.
pub const PROCESSES: [&str; 4] = [
    "duqim-sim",
    "duqim-controller",
    "duqim-perception",
    "duqim-planner",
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
