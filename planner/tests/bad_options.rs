//! Absurd option values end with a clear message and exit code 2 (bad
//! usage), never a panic, and before any process is started or waited on.

use std::process::Command;

#[test]
fn absurd_options_are_refused_with_exit_code_2() {
    let cases: &[&[&str]] = &[
        &["run", "--timeout", "1e20"],
        &["latency", "--timeout", "1e20"],
        &["run", "--timeout", "NaN"],
    ];
    for args in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_duqim-planner"))
            .args(*args)
            .output()
            .expect("the binary runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        // One logging style: the error goes through `tracing` (level and target), not a bare eprintln.
        assert!(
            err.contains(" ERROR ") && err.contains(": "),
            "{args:?}: not logged through tracing: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        let option = args[1].split('=').next().unwrap_or(args[1]);
        assert!(
            err.contains(option),
            "{args:?} does not name {option}: {err}"
        );
    }
}
